"""Command line: parses arguments, calls the Python API, prints, maps errors to exit codes.

Command modules are imported inside the command functions (lazy: start-up time) so that
``ligfit --version`` and ``--help`` load no numpy, scipy, pandas, matplotlib, Jinja2 or
openpyxl (checked by tests/test_startup.py).

One module per command (:mod:`ligfit.cli.commands`), the parser in
:mod:`ligfit.cli.parser`, what the commands share in :mod:`ligfit.cli.common`.
"""

from __future__ import annotations

import os
import sys
import warnings
from typing import Any

from ..core.errors import LigfitError
from ..core.neutral import escaped_terminal, terminal_line
from . import common
from .common import EXIT_BAD_INPUT, EXIT_INTERRUPTED, _refuse_out_on_input
from .parser import build_parser

__all__ = ["EXIT_BAD_INPUT", "EXIT_INTERRUPTED", "build_parser", "entry",
           "main"]


def main(argv: list[str] | None = None) -> int:
    """Run ``ligfit`` with ``argv`` (default ``sys.argv[1:]``); returns the exit code.

    Every line printed shows control characters escaped (:mod:`ligfit.core.neutral`).
    """
    with escaped_terminal():
        return _main(argv)


def _say_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                 file: Any = None, line: str | None = None) -> None:
    """A warning that reaches the user during a command: one ``ligfit: warning:`` line."""
    print(f"ligfit: warning: {terminal_line(message)}", file=sys.stderr)


class _QuietStderr:
    """Standard error of a ``--quiet`` run: one line or none.

    An error (``ligfit: error:`` / ``ligfit CMD: error:`` and the lines after it) passes
    through; the warnings are held and said in one line at the end (the first, and how many
    more); notes, progress and the rest are dropped.  A ``--keep-going`` summary (``ligfit:
    kept going: ...``, the specimens excluded because they could not be read or analysed) is
    that one line when there is one, with the count of the warnings held back.
    """

    def __init__(self, real: Any) -> None:
        self.real = real
        self.buf = ""
        self.warnings: list[str] = []
        self.kept_going = ""
        self.failed = False

    def write(self, text: str) -> int:
        self.buf += text
        while "\n" in self.buf:
            line, self.buf = self.buf.split("\n", 1)
            self._line(line)
        return len(text)

    def _line(self, line: str) -> None:
        head = line[:40]
        if self.failed or (line.startswith("ligfit") and "error:" in head):
            self.failed = True
            self.real.write(line + "\n")
        elif line.startswith("ligfit: kept going:"):
            self.kept_going = line
        elif "warning:" in head:
            self.warnings.append(line)

    def flush(self) -> None:
        self.real.flush()

    def isatty(self) -> bool:  # progress bars ask: none in a quiet run
        return False

    def close(self) -> None:
        """Say the held warnings in one line (none after an error)."""
        if self.buf:
            self._line(self.buf)
            self.buf = ""
        if self.kept_going and not self.failed:
            n = len(self.warnings)
            self.real.write(self.kept_going + (f" (and {n} warning{'s' if n > 1 else ''}: run "
                                               "without --quiet to see them)" if n else "")
                            + "\n")
        elif self.warnings and not self.failed:
            more = len(self.warnings) - 1
            self.real.write(self.warnings[0] + (f" (and {more} more warning"
                                                f"{'s' if more > 1 else ''}: run without "
                                                "--quiet to see them)" if more else "") + "\n")


def _main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    a = parser.parse_args(argv)
    a.argv = argv
    if not getattr(a, "quiet", False):
        return _run(a)
    real = sys.stderr
    quiet = _QuietStderr(real)
    sys.stderr = quiet  # type: ignore[assignment]
    try:
        return _run(a)
    finally:
        sys.stderr = real
        quiet.close()


def _run(a: Any) -> int:
    """The command of the parsed arguments ``a``, its errors mapped to exit codes."""
    try:
        common.precheck_manifest_numbers(a)  # a number out of range: before any work
        _refuse_out_on_input(a)
        from ..core.threads import blas_limit_for_command

        # tall thin matrices: a second BLAS thread only costs (see ligfit.core.threads)
        with blas_limit_for_command(), warnings.catch_warnings():
            if not os.environ.get("LIGFIT_DEBUG"):  # library warnings are not for users
                warnings.filterwarnings("ignore", module=r"(matplotlib|numpy|pandas|scipy)\b")
                # ligfit's own (an extrapolated band, ...): in words, not a file and line
                warnings.showwarning = _say_warning
            return int(a.func(a))
    except LigfitError as exc:
        # several specimens' problems (io.study.SpecimenProblemError): one line each
        lines = getattr(exc, "lines", None) or [exc]
        print(f"ligfit: error: {terminal_line(lines[0])}", file=sys.stderr)
        for line in lines[1:]:
            print(f"  {terminal_line(line)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (OSError, UnicodeError) as exc:
        print(f"ligfit: error: {terminal_line(exc)}; check the path and permissions",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("ligfit: interrupted; nothing was written", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # a bug, not bad input: say so in one line
        if os.environ.get("LIGFIT_DEBUG"):
            raise
        print(f"ligfit: internal error ({exc.__class__.__name__}: {terminal_line(exc)}); this "
              "is a bug in ligfit, please report it; rerun with LIGFIT_DEBUG=1 for the traceback",
              file=sys.stderr)
        return 1


def entry() -> None:
    """The ``ligfit`` command (and ``python -m ligfit``): :func:`main`, then the process ends
    at once with its exit code.

    Every output is written, renamed into place and closed, and the helper process ended,
    before :func:`main` returns; what is left is the interpreter's tear-down of each module
    and object, 0.2-0.35 s after a demo run (7 % of it), which changes nothing.  So the
    standard streams are flushed and the process ended (``os._exit``).
    :func:`main` itself, called from Python, returns as usual.
    """
    common.one_command_process = True
    code = main()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (ligfit ... | head): nothing to save
            pass
    os._exit(code)



if __name__ == "__main__":  # pragma: no cover
    entry()

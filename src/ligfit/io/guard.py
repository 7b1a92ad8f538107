"""Bounded reading: what a file is, and how large, before ligfit reads it.

Every input ligfit reads whole (curve exports, specimen sheets, manifests, FIT.json) goes
through :func:`read_bytes` (or :func:`check_path` where a library opens the file itself),
which

* says what the path is when it is not a regular file — a symbolic-link loop, a broken
  link, a named pipe (FIFO: reading it would wait forever), a device such as ``/dev/zero``
  (endless), a socket, a folder — instead of "does not exist";
* refuses a file larger than a stated limit (:class:`Limits`, ``[import] max_file_mb``)
  before reading it, and stops reading when a file grows past the limit while it is read;
* sniffs a bounded prefix (64 KiB) before reading a text file whole, so a sparse or
  zero-filled file is refused after 64 KiB, not after gigabytes.

:func:`check_columns` caps the columns of any one row of a delimited text (one search per
block of bytes), :func:`capped_rows` the rows and columns of a worksheet, and :func:`check_xlsx`
the uncompressed size of a workbook's parts (a zip bomb is refused before it is unpacked).

The limits in force are those of the study being read (:func:`scope`, :func:`configure`);
outside a study, the defaults of :class:`Limits`.
"""

from __future__ import annotations

import contextlib
import errno
import math
import os
import stat
import zipfile
from collections.abc import Iterable, Iterator, Mapping
from contextvars import ContextVar
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ..core.errors import InputFileError

MB = 1024 * 1024
#: bytes read before a text file is read whole, to find a binary one early
SNIFF_BYTES = 65536
#: a prefix more than this fraction NUL bytes is no text (a sparse or zero-filled file);
#: UTF-16 text without a byte-order mark is at most half NUL, and a few stray NULs are
#: the text reader's to judge (it removes them with a note)
NUL_FRACTION = 0.75


@dataclass(frozen=True)
class Limits:
    """What ligfit reads at most (settable in a manifest's ``[import]`` table).

    Attributes
    ----------
    max_file_mb : float
        Largest file read (MiB); for an ``.xlsx`` also the total of its uncompressed parts.
        512 MiB holds ~10⁷ samples of a three-column export.
    max_columns : int
        Most columns in any one row of an export or sheet.
    max_rows : int
        Most rows of a worksheet or specimen sheet (Excel's own limit, 1 048 576).
    """

    max_file_mb: float = 512.0
    max_columns: int = 10_000
    max_rows: int = 1_048_576


#: the manifest keys (``[import]``) of the limits
LIMIT_KEYS = ("max_file_mb", "max_columns", "max_rows")

_LIMITS: ContextVar[Limits] = ContextVar("ligfit_read_limits", default=Limits())  # noqa: B039


def limits() -> Limits:
    """The limits in force (those of the study being read, else the defaults)."""
    return _LIMITS.get()


@contextlib.contextmanager
def scope() -> Iterator[None]:
    """Limits set by :func:`configure` inside the block end with it."""
    token = _LIMITS.set(_LIMITS.get())
    try:
        yield
    finally:
        _LIMITS.reset(token)


def configure(settings: Mapping[str, Any], source: Path | str) -> Limits:
    """Set the limits of the current :func:`scope` from a manifest's ``[import]`` table.

    Raises
    ------
    InputFileError
        A limit that is not a positive number (``max_columns`` and ``max_rows``: a whole
        number), naming ``[import] <key>``.
    """
    new: dict[str, Any] = {}
    for key in LIMIT_KEYS:
        if key not in settings:
            continue
        v = settings[key]
        whole = key != "max_file_mb"
        ok = (isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
              and v > 0 and (not whole or float(v).is_integer()))
        if not ok:
            raise InputFileError(source, f"[import] {key} must be a positive "
                                 f"{'whole ' if whole else ''}number; found {v!r}",
                                 f"write e.g. {key} = {getattr(Limits(), key):g}")
        new[key] = int(v) if whole else float(v)
    lim = replace(_LIMITS.get(), **new)
    _LIMITS.set(lim)
    return lim


def _kind(mode: int) -> str | None:
    """What a non-regular file is, in words (None for a regular file)."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "is a folder, not a file"
    if stat.S_ISFIFO(mode):
        return "is a named pipe (FIFO), not a file: reading it would wait for a writer"
    if stat.S_ISCHR(mode):
        return ("is a character device (such as /dev/zero or a terminal), not a file: it "
                "may never end")
    if stat.S_ISBLK(mode):
        return "is a block device (a disk), not a file"
    if stat.S_ISSOCK(mode):
        return "is a socket, not a file"
    return "is not a regular file"


def _oserror(path: Path, exc: OSError, what: str) -> InputFileError:
    fix = f"give the path of the {what}"
    if exc.errno == errno.ELOOP:
        return InputFileError(path, "is a symbolic link loop (the link leads back to itself)",
                              f"fix the link, or {fix}")
    if exc.errno == errno.ENOENT:
        if os.path.islink(path):
            return InputFileError(path, f"is a broken symbolic link (its target "
                                  f"'{os.readlink(path)}' does not exist)",
                                  f"fix the link, or {fix}")
        return InputFileError(path, "the file does not exist",
                              "check the path (paths in a sheet are relative to the sheet)")
    if exc.errno == errno.ENOTDIR:
        return InputFileError(path, "a part of the path is a file, not a folder",
                              "check the path")
    if exc.errno in (errno.EACCES, errno.EPERM):
        return InputFileError(path, "cannot be read (permission denied)",
                              "make the file readable, or copy it")
    return InputFileError(path, f"cannot be opened ({os.strerror(exc.errno or 0) or exc})",
                          "check the path")


def _limit_bytes(max_mb: float | None) -> tuple[int, float]:
    mb = limits().max_file_mb if max_mb is None else max_mb
    return int(mb * MB), mb


def _too_large(path: Path, size: int, mb: float, what: str, setting: str | None
               ) -> InputFileError:
    fix = (f"if it really is a {what}, raise [import] {setting} in the manifest"
           if setting else f"give a {what} written by ligfit (it is far smaller)")
    return InputFileError(path, f"is {size / MB:.1f} MB, more than the {mb:g} MB limit for a "
                          f"{what}", fix)


def check_path(path: Path | str, what: str = "file", *, max_mb: float | None = None,
               setting: str | None = "max_file_mb") -> os.stat_result:
    """Refuse a path that is not a regular file of at most the size limit.

    Parameters
    ----------
    path : path-like
        The file (symbolic links are followed).
    what : str
        What the file is meant to be, for the message ("curve file", "FIT.json").
    max_mb : float, optional
        Size limit (MiB); default the limits in force (:func:`limits`).
    setting : str or None
        The manifest key that raises the limit, named in the fix (None: not settable).

    Returns
    -------
    os.stat_result
    """
    p = Path(path)
    try:
        st = os.stat(p)
    except OSError as exc:
        raise _oserror(p, exc, what) from None
    kind = _kind(st.st_mode)
    if kind:
        raise InputFileError(p, kind, f"give the path of the {what}")
    limit, mb = _limit_bytes(max_mb)
    if st.st_size > limit:
        raise _too_large(p, st.st_size, mb, what, setting)
    return st


def read_bytes(path: Path | str, what: str = "file", *, max_mb: float | None = None,
               setting: str | None = "max_file_mb", text: bool = False,
               binary_ok: tuple[bytes, ...] = ()) -> bytes:
    """The bytes of a regular file of at most the size limit (see :func:`check_path`).

    The file is opened without blocking and checked on the open descriptor (a path swapped
    for a FIFO between a check and the read is still refused); reading stops one byte past
    the limit (a file that grows while it is read).  With ``text``, the first
    :data:`SNIFF_BYTES` are read first, and a prefix of more than :data:`NUL_FRACTION` NUL
    bytes (not one of the ``binary_ok`` signatures, e.g. a TDMS file) refuses the file as
    binary before the rest is read.
    """
    p = Path(path)
    limit, mb = _limit_bytes(max_mb)
    try:
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
                     | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise _oserror(p, exc, what) from None
    try:
        st = os.fstat(fd)
        kind = _kind(st.st_mode)
        if kind:
            raise InputFileError(p, kind, f"give the path of the {what}")
        if st.st_size > limit:
            raise _too_large(p, st.st_size, mb, what, setting)
        with os.fdopen(os.dup(fd), "rb") as fh:
            head = fh.read(min(SNIFF_BYTES, limit + 1))
            if text and head.count(b"\x00") > NUL_FRACTION * len(head) and not \
                    head.startswith(binary_ok):
                raise InputFileError(p, "is a binary file, not a text export",
                                     "export the curve as CSV or text from the testing "
                                     "software")
            if len(head) < SNIFF_BYTES:
                data = head
            else:  # a regular file: read it whole from the start (no second copy)
                fh.seek(0)
                del head
                data = fh.read(limit + 1)
    finally:
        os.close(fd)
    if len(data) > limit:
        raise _too_large(p, len(data), mb, what, setting)
    return data


def check_columns(raw: bytes, path: Path | str, max_columns: int | None = None) -> None:
    """Refuse a delimited text with a row of more than ``max_columns`` columns.

    Such a row is at least ``max_columns`` bytes long, so it holds a whole aligned block of
    ``max_columns // 2`` bytes without a line feed: one ``bytes.find`` per block finds the
    candidates (a few milliseconds for 100 MB), whose fields are then counted (``,``,
    ``;``, TAB or runs of spaces, whichever gives most).
    """
    cap = limits().max_columns if max_columns is None else max_columns
    if len(raw) < cap:
        return
    block = max(cap // 2, 1)
    done = 0  # end of the last line checked
    for i in range(0, len(raw) - block + 1, block):
        if i < done or raw.find(b"\n", i, i + block) != -1:
            continue
        start = raw.rfind(b"\n", 0, i) + 1
        end = raw.find(b"\n", i)
        end = len(raw) if end == -1 else end
        done = end
        line = raw[start:end]
        n = max(line.count(b","), line.count(b";"), line.count(b"\t"),
                len(line.split()) - 1) + 1
        if n > cap:
            line_no = raw.count(b"\n", 0, start) + 1
            raise InputFileError(path, f"line {line_no} has {n} "
                                 f"columns, more than the limit of {cap} per row",
                                 "give an export with one column per channel, or raise "
                                 "[import] max_columns in the manifest")


def check_rows(n_rows: int, path: Path | str, what: str = "sheet",
               max_rows: int | None = None) -> None:
    """Refuse a table of more than ``max_rows`` rows."""
    cap = limits().max_rows if max_rows is None else max_rows
    if n_rows > cap:
        raise InputFileError(path, f"the {what} has more than {cap} rows (the limit)",
                             "split it, or raise [import] max_rows in the manifest")


def capped_rows(rows: Iterable[tuple[Any, ...]], path: Path | str, what: str = "worksheet"
                ) -> Iterator[tuple[Any, ...]]:
    """The rows of a worksheet, refused after :attr:`Limits.max_rows` rows or at a row of
    more than :attr:`Limits.max_columns` columns."""
    lim = limits()
    for i, row in enumerate(rows):
        if i >= lim.max_rows:
            check_rows(i + 1, path, what, lim.max_rows)
        if len(row) > lim.max_columns:
            raise InputFileError(path, f"row {i + 1} of the {what} has {len(row)} columns, more "
                                 f"than the limit of {lim.max_columns} per row",
                                 "raise [import] max_columns in the manifest if it is real")
        yield row


def check_xlsx(path: Path | str, what: str = "workbook") -> None:
    """Refuse an ``.xlsx`` whose parts unpack to more than :attr:`Limits.max_file_mb` (a
    zip bomb: a few MB that unpack to gigabytes), before any part is unpacked."""
    p = Path(path)
    check_path(p, what)
    limit, mb = _limit_bytes(None)
    try:
        with zipfile.ZipFile(p) as zf:
            total = sum(i.file_size for i in zf.infolist())
    except (zipfile.BadZipFile, OSError, ValueError):
        return  # not a zip: the workbook reader says it is not readable
    if total > limit:
        raise InputFileError(p, f"its parts unpack to {total / MB:.0f} MB, more than the "
                             f"{mb:g} MB limit (a compressed 'zip bomb', or a workbook too "
                             "large)", "save the data as CSV, or raise [import] max_file_mb "
                             "in the manifest if the workbook is real")


__all__ = ["LIMIT_KEYS", "Limits", "capped_rows", "check_columns", "check_path", "check_rows",
           "check_xlsx", "configure", "limits", "read_bytes", "scope"]

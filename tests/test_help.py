"""Every ``--help`` page reads as written: no doubled percent sign, no pointer to files that
``pip install`` does not install."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from ligfit.cli import build_parser

from .conftest import run_cli


def _commands() -> list[list[str]]:
    """argv prefixes of every (sub)command of the parser, from the parser itself."""
    out: list[list[str]] = [[]]

    def walk(p: argparse.ArgumentParser, prefix: list[str]) -> None:
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    out.append([*prefix, name])
                    walk(sub, [*prefix, name])

    walk(build_parser(), [])
    return out


@pytest.mark.parametrize("argv", _commands(), ids=lambda a: " ".join(a) or "ligfit")
def test_help_pages_show_single_percent_signs(argv: list[str]) -> None:
    code, out, err = run_cli(*argv, "--help")
    assert code == 0, err
    assert "%%" not in out, [ln for ln in out.splitlines() if "%%" in ln]


@pytest.mark.parametrize("argv", _commands(), ids=lambda a: " ".join(a) or "ligfit")
def test_help_points_only_to_guides_the_install_has(argv: list[str]) -> None:
    # pip install does not install the repository's docs/ folder: help names `ligfit docs X`
    import re

    from ligfit.docs import GUIDES, guide_path

    out = run_cli(*argv, "--help")[1]
    assert "docs/" not in out
    out = re.sub(r"-\n\s+", "-", out)  # argparse wraps 'file-formats' at its hyphen
    for name in re.findall(r"ligfit docs ([a-z-]+)", out):
        assert name in GUIDES and guide_path(name).is_file(), name


def test_ligfit_docs_lists_and_prints_the_installed_guides() -> None:
    from ligfit.docs import GUIDES, guide_path

    code, out, _ = run_cli("docs")
    assert code == 0
    for name in GUIDES:
        assert str(guide_path(name)) in out and guide_path(name).is_file()
    assert "documentation site" in out and "sphinx" in out  # names the site (issue 40)
    site = Path(__file__).resolve().parents[1] / "docs" / "conf.py"
    assert site.is_file()  # the folder it names
    code, out, _ = run_cli("docs", "statistics")
    assert code == 0 and out == guide_path("statistics").read_text(encoding="utf-8")
    code, _, err = run_cli("docs", "nonsense")
    assert code == 2 and "model, statistics, file-formats" in err


def test_a_warning_raised_during_a_command_reaches_the_user_as_one_line_in_words(
        monkeypatch, capsys) -> None:
    """A ligfit warning that a command lets through (analyze's band at an extrapolated
    rate) was printed by Python as 'path/prediction.py:231: ExtrapolationWarning: ...' and
    the source line; the command line says it as one 'ligfit: warning:' line."""
    import warnings

    import ligfit.cli.parser as parser
    from ligfit.cli import main
    from ligfit.core.errors import ExtrapolationWarning

    def noisy(a: argparse.Namespace) -> int:
        warnings.warn("extrapolation: a population band outside the fitted rates",
                      ExtrapolationWarning, stacklevel=1)
        return 0

    monkeypatch.setattr(parser, "cmd_docs", noisy)
    monkeypatch.delenv("LIGFIT_DEBUG", raising=False)
    assert main(["docs"]) == 0
    err = capsys.readouterr().err
    assert err == ("ligfit: warning: extrapolation: a population band outside the fitted "
                   "rates\n")

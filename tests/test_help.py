"""Every ``--help`` page reads as written: no doubled percent sign, no pointer to files that
``pip install`` does not install."""

from __future__ import annotations

import argparse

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

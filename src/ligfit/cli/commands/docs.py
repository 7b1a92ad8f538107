"""``ligfit docs``: argv to settings, one call of the API, what is printed."""

from __future__ import annotations

import argparse


def cmd_docs(a: argparse.Namespace) -> int:
    """``ligfit docs [NAME]``: list the installed guides, or print one."""
    from ...docs import GUIDES, guide_path

    if a.name is None:
        for name, what in GUIDES.items():
            print(f"{name:13s} {what}\n{'':13s} {guide_path(name)}")
        print("ligfit docs NAME prints one (e.g. ligfit docs statistics | less)")
        return 0
    print(guide_path(a.name).read_text(encoding="utf-8"), end="")
    return 0

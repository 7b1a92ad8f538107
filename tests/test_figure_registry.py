"""The summary figures come from one registry (output.figures.SUMMARY_REGISTRY): the files,
the helper's schedule and the report's images all follow it."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from ligfit.output import figures

TEMPLATE = (Path(figures.__file__).parents[1] / "templates" / "report.html.j2").read_text()


def test_file_order_and_helper_schedule_are_the_registry():
    names = [f.name for f in figures.SUMMARY_REGISTRY]
    assert list(figures.SUMMARY_FIGURES) == names and len(set(names)) == len(names)
    assert sorted(figures._HELPER_ORDER) == sorted(names)
    ranks = [f.helper_rank for f in figures.SUMMARY_REGISTRY]
    assert sorted(ranks) == list(range(len(names)))  # one place in the schedule each


def test_the_report_shows_every_registered_figure_with_its_alt_text():
    shown = set(re.findall(r"img\(figs\.(\w+), alt\.(\w+)\)", TEMPLATE))
    assert shown == {(f.name, f.name) for f in figures.SUMMARY_REGISTRY}


def test_an_unknown_figure_name_is_refused_naming_the_known_ones():
    with pytest.raises(ValueError, match="one of properties, rupture_sites"):
        figures.summary_figure(None, "propertys", ("png",))  # type: ignore[arg-type]

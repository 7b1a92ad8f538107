"""The io package was split by concept (issue 25); every name outside code imported from
the old modules (``ligfit.io.study``, ``ligfit.io.readers``, ``ligfit.io.text``) still
resolves there, to the very object of its new home, so old imports keep working and no
copy can drift apart from the original."""

from __future__ import annotations

import importlib

import pytest

# (old module, name, new module[:new name]): names imported from the old modules by src,
# tests, benchmarks or documentation before the split
MOVED = [
    ("ligfit.io.study", "Curve", "ligfit.io.curve"),
    ("ligfit.io.study", "curve_from_raw", "ligfit.io.curve"),
    ("ligfit.io.study", "apply_sign", "ligfit.io.curve"),
    ("ligfit.io.study", "sign_decisions", "ligfit.io.curve"),
    ("ligfit.io.study", "Specimen", "ligfit.io.specimen"),
    ("ligfit.io.study", "marked_synthetic", "ligfit.io.specimen"),
    ("ligfit.io.study", "missing_group", "ligfit.io.sheet"),
    ("ligfit.io.study", "parse_exclude_option", "ligfit.io.sheet"),
    ("ligfit.io.study", "read_overrides", "ligfit.io.sheet"),
    ("ligfit.io.study", "read_sheet", "ligfit.io.sheet"),
    ("ligfit.io.study", "id_key", "ligfit.io.sheet"),
    ("ligfit.io.study", "_MANIFEST_KEYS", "ligfit.io.manifest"),
    ("ligfit.io.study", "_read_manifest", "ligfit.io.manifest:read_manifest"),
    ("ligfit.io.readers", "split_name_unit", "ligfit.io.channels"),
    ("ligfit.io.readers", "ChannelInfo", "ligfit.io.channels"),
    ("ligfit.io.readers", "CHANNELS", "ligfit.io.channels"),
    ("ligfit.io.readers", "READERS", "ligfit.io.layouts"),
    ("ligfit.io.readers", "detect_reader", "ligfit.io.layouts"),
    ("ligfit.io.readers", "get_reader", "ligfit.io.layouts"),
    ("ligfit.io.readers", "RawCurve", "ligfit.io.raw"),
    ("ligfit.io.text", "decode", "ligfit.io.decoding"),
    ("ligfit.io.text", "decode_detected", "ligfit.io.decoding"),
    ("ligfit.io.text", "mojibake_hint", "ligfit.io.decoding"),
    ("ligfit.io.text", "to_float", "ligfit.io.tokens"),
    ("ligfit.io.text", "is_unit_row", "ligfit.io.tokens"),
]


@pytest.mark.parametrize(("old", "name", "new"), MOVED)
def test_old_import_path_names_the_moved_object(old: str, name: str, new: str) -> None:
    module, _, new_name = new.partition(":")
    moved = getattr(importlib.import_module(module), new_name or name)
    assert getattr(importlib.import_module(old), name) is moved


def test_package_names_are_the_split_modules_objects() -> None:
    import ligfit.io as io
    from ligfit.io import curve, layouts, raw, study

    assert io.Curve is curve.Curve and io.curve_from_raw is curve.curve_from_raw
    assert io.RawCurve is raw.RawCurve and io.READERS is layouts.READERS
    assert io.load_study is study.load_study

"""NI LabVIEW ``.tdms`` files (custom rigs) through npTDMS, the optional extra
``ligfit[tdms]`` (``pip install npTDMS``).

A TDMS file holds groups of channels; the group read is the one whose channels have the
most samples (or the ``block``-th group, 1-based), its channels of that length become the
table's columns, named by channel name with the unit of the channel's ``unit_string``
property.  File and group properties become metadata.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..core.errors import InputFileError
from .text import Table

#: the first bytes of a TDMS segment ("TDSm"; an index file starts "TDSh")
TDMS_MAGIC = b"TDSm"


def _numeric_groups(f: Any, path: Path) -> list[tuple[Any, list[Any], int]]:
    """The groups of a TDMS file with two or more numeric channels of the group's longest
    length: ``(group, those channels, samples)``, in file order.

    Raises
    ------
    InputFileError
        When no group has two such channels.
    """
    groups = []
    for g in f.groups():
        chans = [c for c in g.channels() if np.issubdtype(np.asarray(c[:]).dtype, np.number)]
        if not chans:
            continue
        n = max(len(c) for c in chans)
        groups.append((g, [c for c in chans if len(c) == n], n))
    groups = [gr for gr in groups if len(gr[1]) >= 2 and gr[2] >= 2]
    if not groups:
        raise InputFileError(path, "no TDMS group holds two or more numeric channels of one "
                             "length", "check that this file is a force-elongation record")
    return groups


def _choose_group(groups: list[tuple[Any, list[Any], int]], group: str | None,
                  block: int | None, path: Path) -> tuple[Any, list[Any], int]:
    """The group named (``group``), else the ``block``-th (1-based), else the longest.

    Raises
    ------
    InputFileError
        For a named group without data, or a ``block`` out of range.
    """
    if group is not None:
        named = [gr for gr in groups if gr[0].name == group]
        if not named:
            raise InputFileError(path, f"the TDMS group '{group}' named in the column mapping "
                                 "holds no data (groups: "
                                 f"{', '.join(repr(gr[0].name) for gr in groups)})",
                                 "name a group and channel as \"Group/Channel\"")
        return named[0]
    if block is not None:
        if not 1 <= block <= len(groups):
            raise InputFileError(path, f"group {block} was asked for ([import] block) but the "
                                 f"file has {len(groups)} groups with data",
                                 f"set block between 1 and {len(groups)}")
        return groups[block - 1]
    return max(groups, key=lambda gr: gr[2])


def read_tdms_table(path: Path, block: int | None = None, group: str | None = None) -> Table:
    """The numeric channels of one group of a TDMS file as a :class:`~ligfit.io.text.Table`.

    ``group`` names the group to read (from a ``"Group/Channel"`` column mapping), else
    ``block`` (1-based), else the group with the most samples.

    Raises
    ------
    InputFileError
        If npTDMS is not installed, the file is not readable TDMS, or no group holds two
        channels of one length.
    """
    try:
        from nptdms import TdmsFile
    except ImportError:
        raise InputFileError(path, "is a NI TDMS file and npTDMS is not installed",
                             "pip install 'ligfit[tdms]' (or pip install npTDMS), or export "
                             "the channels as CSV/text from LabVIEW") from None
    try:
        f = TdmsFile.read(str(path))
    except Exception as exc:  # npTDMS raises many types for a damaged file
        raise InputFileError(path, f"is not a readable TDMS file ({exc.__class__.__name__})",
                             "save it again from LabVIEW, or export it as CSV/text") from None
    groups = _numeric_groups(f, path)
    g, chans, n = _choose_group(groups, group, block, path)
    notes = []
    if len(groups) > 1 and block is None and group is None:
        notes.append(f"the TDMS file holds {len(groups)} groups with data "
                     f"({', '.join(repr(gr[0].name) for gr in groups)}); read '{g.name}' (the "
                     "most samples); [import] block = N reads the N-th")
    meta = {str(k): str(v) for k, v in {**f.properties, **g.properties}.items()}
    data = np.column_stack([np.asarray(c[:], dtype=float) for c in chans])
    return Table(names=[c.name for c in chans],
                 units=[str(c.properties.get("unit_string", "")) for c in chans],
                 data=data, metadata=meta, delimiter="TDMS", decimal=".", first_data_line=1,
                 n_blocks=len(groups), blocks=[(0, gr[2]) for gr in groups], notes=notes)

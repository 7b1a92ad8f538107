"""``ligfit inspect``: argv to settings, one call of the API, what is printed."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ..common import (
    _mapping_arg,
    _sign_arg,
)


def cmd_inspect(a: argparse.Namespace) -> int:
    from ...io import inspect
    from ...io.inspection import import_settings

    imp: dict[str, Any] = import_settings(a.manifest) if a.manifest else {}
    for key, opt in (("format", a.format), ("encoding", a.encoding), ("block", a.block)):
        if opt is not None:
            imp[key] = opt
    for key, opt in (("columns", a.columns), ("units", a.units)):
        if opt:
            imp[key] = {**imp.get(key, {}), **_mapping_arg(opt, f"--{key}")}
    if a.sign is not None or "sign" not in imp:
        imp["sign"] = _sign_arg(a.sign)
    res = inspect(a.export, imp.pop("format", None), **imp)
    print(res.text())
    if a.out:
        res.write_canonical(a.out)
        table = res.canonical()
        print(f"wrote {len(table)} rows ({', '.join(table.columns)}) to {a.out}",
              file=sys.stderr)
    return 0

"""``ligfit docs``: argv to settings, one call of the API, what is printed."""

from __future__ import annotations

import argparse
import json
from typing import Any

#: the formats whose JSON Schema ``ligfit docs --schema`` prints
SCHEMAS = ("fit", "overrides", "outputs")


def _schema(name: str) -> dict[str, Any]:
    """The JSON Schema of a format ligfit writes and reads, from its declaration."""
    if name == "outputs":
        from ...output.folder import outputs_schema

        return outputs_schema()
    if name == "overrides":
        from ...io.sheet import overrides_schema

        return overrides_schema()
    from ...io.fitfile import FORMAT_VERSION
    from ...io.fitschema import fit_json_schema
    from ...models import REGISTRY

    return fit_json_schema(sorted(REGISTRY), FORMAT_VERSION)


def cmd_docs(a: argparse.Namespace) -> int:
    """``ligfit docs [NAME]``: list the installed guides, or print one;
    ``ligfit docs --schema fit``: the JSON Schema of FIT.json."""
    from ...docs import GUIDES, guide_path

    if getattr(a, "schema", None) is not None:
        print(json.dumps(_schema(a.schema), indent=2, ensure_ascii=False))
        return 0
    if a.name is None:
        for name, what in GUIDES.items():
            print(f"{name:13s} {what}\n{'':13s} {guide_path(name)}")
        print("ligfit docs NAME prints one (e.g. ligfit docs statistics | less); "
              "ligfit docs --schema fit prints FIT.json's JSON Schema")
        return 0
    print(guide_path(a.name).read_text(encoding="utf-8"), end="")
    return 0

"""Fields of a file format declared once: name, type, allowed values or range, unit,
meaning; the checks and the JSON Schema of a field come from its declaration.

A :class:`Field` says what one key of a JSON object (or one column of a CSV row) must be;
:func:`check_fields` checks a mapping against a tuple of them, naming the field that fails;
:func:`object_schema` is the JSON Schema of such a mapping.  The formats that declare their
fields with it: FIT.json (:mod:`ligfit.io.fitschema`), the overrides file
(:data:`ligfit.io.sheet.OVERRIDE_FIELDS`) and ``ligfit-outputs.json``
(:data:`ligfit.output.folder.OUTPUTS_FIELDS`).  Standard library only (command-line
start-up).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

#: the largest whole number a FIT.json count may hold
MAX_WHOLE = 10**15

Kind = Literal["number", "whole", "text", "flag", "choice", "interval", "numbers", "texts",
               "mapping"]


@dataclass(frozen=True)
class Field:
    """One key of a JSON object in FIT.json.

    Attributes
    ----------
    name : str
        The key.
    kind : {"number", "whole", "text", "flag", "choice", "interval", "numbers", "texts", \
"mapping"}
        A finite number, a whole number, text, true/false, one of ``choices``, an interval
        ``[low, high]`` (an end ``null`` = open), a list of numbers, a list of texts, or a
        mapping (JSON object).
    doc : str
        What it means, in words (the schema's ``description``).
    unit : str
        Its unit (``""`` for none or the parameter's own unit).
    required : bool
        The key must be present.
    null : bool
        ``null`` is allowed (a number that is not finite, or "does not apply").
    low, high : float
        The closed range of a number (``low_open``: the low end excluded: positive).
    choices : tuple of str
        The allowed values of a ``choice``.
    """

    name: str
    kind: Kind
    doc: str
    unit: str = ""
    required: bool = False
    null: bool = False
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    choices: tuple[str, ...] = ()

    def range_text(self) -> str:
        """The range of a number in words: ``(0, 1]``, ``[0, inf)``; ``""`` if unbounded."""
        if self.kind not in ("number", "whole", "numbers", "interval"):
            return ""
        lo = "(" if self.low_open or self.low == -math.inf else "["
        hi = ")" if self.high == math.inf else "]"
        if self.low == -math.inf and self.high == math.inf:
            return ""
        return f"{lo}{self.low:g}, {self.high:g}{hi}"


def short_text(v: Any) -> str:
    """A JSON value in at most 60 characters (a huge whole number by its digit count)."""
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) > MAX_WHOLE:
        return f"a whole number of {len(str(abs(v)))} digits"
    r = repr(v) if not isinstance(v, dict | list) else ("{…}" if isinstance(v, dict)
                                                         else "[…]")
    return r if len(r) <= 60 else r[:57] + "..."


def kind_text(v: Any) -> str:
    """What a JSON value is, in words, with the value: ``text ('logit')``."""
    names = {dict: "a mapping", list: "a list", str: "text", bool: "true/false",
             int: "a whole number", float: "a number", type(None): "null"}
    return f"{names.get(type(v), type(v).__name__)} ({short_text(v)})"


def _g(x: float) -> str:
    return f"{x:g}".replace("e+", "e")


def _number(f: Field, v: Any, where: str, fail: Callable[[str, str], Exception]) -> None:
    if v is None and f.null:
        return
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise fail(where, f"must be a number{' or null' if f.null else ''}; found "
                   f"{kind_text(v)}")
    try:
        x = float(v)
    except OverflowError:
        x = math.inf
    if not math.isfinite(x):
        raise fail(where, f"must be a finite number; found {kind_text(v)}")
    if f.low == 0.0 and f.low_open and not x > 0:
        raise fail(where, f"must be positive; found {x:g}")
    if f.low == 0.0 and x < 0:
        raise fail(where, f"must not be negative; found {x:g}")
    if x < f.low or x > f.high or (f.low_open and x <= f.low):
        raise fail(where, f"must be within {f.range_text()}; found {x:g}")


def check_value(f: Field, v: Any, where: str, fail: Callable[[str, str], Exception]) -> None:
    """Check one value against its declaration; ``fail(where, problem)`` is raised."""
    if f.kind == "number":
        _number(f, v, where, fail)
    elif f.kind == "whole":
        if isinstance(v, bool) or not isinstance(v, int):
            raise fail(where, f"must be a whole number; found {kind_text(v)}")
        if not f.low <= v <= f.high:
            raise fail(where, f"must be a whole number from {_g(f.low)} to {_g(f.high)}; "
                       f"found {short_text(v)}")
    elif f.kind in ("text", "choice"):
        if v is None and f.null:
            return
        if not isinstance(v, str):
            raise fail(where, f"must be text; found {kind_text(v)}")
        if f.kind == "choice" and v not in f.choices:
            raise fail(where, f"must be one of {', '.join(map(repr, f.choices))}; found "
                       f"{v!r}")
    elif f.kind == "flag":
        if not isinstance(v, bool):
            raise fail(where, f"must be true or false; found {kind_text(v)}")
    elif f.kind == "mapping":
        if not isinstance(v, dict):
            raise fail(where, f"must be a mapping (JSON object); found {kind_text(v)}")
    elif f.kind == "texts":
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            raise fail(where, f"must be a list of texts; found {kind_text(v)}")
    elif f.kind in ("interval", "numbers"):
        if v is None and f.null:
            return
        if not isinstance(v, list):
            raise fail(where, f"must be a list; found {kind_text(v)}")
        if f.kind == "interval" and len(v) != 2:
            raise fail(where, f"must have 2 entries; found {len(v)}")
        if f.kind == "numbers" and not v:
            raise fail(where, "must not be empty")
        end = Field(f.name, "number", f.doc, low=f.low, high=f.high, low_open=f.low_open,
                    null=f.kind == "interval")
        for i, e in enumerate(v):
            _number(end, e, f"{where}[{i}]", fail)


def check_fields(d: Mapping[str, Any], fields: Sequence[Field], where: str,
                 fail: Callable[[str, str], Exception]) -> None:
    """Check the declared ``fields`` of the mapping ``d`` (the JSON object at ``where``):
    a required one must be present, a present one must be what its :class:`Field` says.
    Keys not declared are left alone (a newer ligfit may add some)."""
    prefix = f"{where}." if where else ""
    for f in fields:
        if f.name not in d:
            if f.required:  # missing: what null would be told
                check_value(f, None, f"{prefix}{f.name}", fail)
            continue
        check_value(f, d[f.name], f"{prefix}{f.name}", fail)


# --- JSON Schema -----------------------------------------------------------------------------

def field_schema(f: Field) -> dict[str, Any]:
    """The JSON Schema of one declared field."""
    num: dict[str, Any] = {"type": "number"}
    if f.low != -math.inf:
        num["exclusiveMinimum" if f.low_open else "minimum"] = f.low
    if f.high != math.inf:
        num["maximum"] = f.high
    s: dict[str, Any]
    if f.kind == "number":
        s = num
    elif f.kind == "whole":
        s = {**num, "type": "integer"}
    elif f.kind == "text":
        s = {"type": "string"}
    elif f.kind == "choice":
        s = {"enum": list(f.choices)}
    elif f.kind == "flag":
        s = {"type": "boolean"}
    elif f.kind == "mapping":
        s = {"type": "object"}
    elif f.kind == "texts":
        s = {"type": "array", "items": {"type": "string"}}
    elif f.kind == "interval":
        s = {"type": "array", "minItems": 2, "maxItems": 2,
             "items": {"anyOf": [num, {"type": "null"}]}}
    else:
        s = {"type": "array", "minItems": 1, "items": num}
    if f.null:
        s = {"anyOf": [s, {"type": "null"}]} if f.kind != "choice" else \
            {"enum": [*f.choices, None]}
    s["description"] = f.doc + (f" ({f.unit})" if f.unit else "")
    return s


def object_schema(fields: Sequence[Field], doc: str = "") -> dict[str, Any]:
    """The JSON Schema of an object whose keys are ``fields`` (others allowed)."""
    s: dict[str, Any] = {"type": "object",
                         "properties": {f.name: field_schema(f) for f in fields}}
    req = [f.name for f in fields if f.required]
    if req:
        s["required"] = req
    if doc:
        s["description"] = doc
    return s


__all__ = ["MAX_WHOLE", "Field", "Kind", "check_fields", "check_value", "field_schema",
           "kind_text", "object_schema", "short_text"]

"""Typed run settings: one frozen, validated record per manifest section.

Every option of a run is a field of one of these records (ligfit/docs/file-formats.md, "TOML
manifest"); its default is declared here, once, beside the check its values must pass:

- :class:`StudySettings` — ``[study]``
- :class:`ImportSettings` — ``[import]``, how the curve files are read
- :class:`AnalysisSettings` — ``[analysis]``, the curve analysis of ligfit/docs/model.md
- :class:`FitSettings` — ``[fit]`` and the options of ``ligfit fit``; the elongation origin
  is a parsed :class:`Origin` and each parameter one :class:`ParameterSetting`
- :class:`ReportSettings` — ``[report]``
- :class:`StatsSettings` — the group statistics (``--mwu``, ``--correction``)
- :class:`ValidationSettings` — the independent study a fit is validated on
- :class:`RunSettings` — every record one run used (``ligfit-outputs.json`` ``settings``)

Each record has ``from_mapping`` (an unknown key, a wrong type or a value out of range is a
:class:`SettingsError` naming the key, the value and what must hold: exit 2 from the command
line), ``replace(**changes)`` (validated like construction) and a lossless
``to_dict``/``from_dict``.

Precedence, stated once (:func:`layered`): **built-in default < manifest < command line**.
A command may declare its own built-in defaults (:data:`ANALYZE_FIT_DEFAULTS`); the manifest's
keys replace them and the command-line options given (not ``None``) replace those.

This module imports only the standard library, :mod:`ligfit.core.constants` and
:mod:`ligfit.core.errors`, so the command line may use it before any numerical library loads.
It is one concept (every setting, its default and its check), hence its length.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from dataclasses import replace as _dc_replace
from typing import Any, ClassVar, TypeVar

from .constants import (
    DEFAULT_FIGURE_FORMATS,
    DEFAULT_MAX_STRAIN,
    MAX_AREA_MM2,
    MAX_LENGTH_MM,
    MAX_STRAIN_LIMIT,
    MIN_BOOTSTRAP,
    figure_formats,
)
from .errors import FitError, LigfitError, shown

__all__ = ["ANALYZE_FIT_DEFAULTS", "AnalysisSettings", "FitSettings", "ImportSettings",
           "Origin", "ParameterSetting", "ReportSettings", "SettingsError", "StatsSettings",
           "RunSettings", "StudySettings", "ValidationSettings", "layered", "option_name"]

S = TypeVar("S", bound="_Section")


class SettingsError(LigfitError):
    """A setting is unknown, of the wrong type or out of range (the message says which)."""


class _Bad(Exception):  # noqa: N818 (a signal between converter and record, never raised out)
    """Raised by a converter: ``must`` says what the value must be."""

    def __init__(self, must: str):
        super().__init__(must)
        self.must = must


#: the bounds of the numeric settings (each setting's range is declared beside it)
MAX_RATE_PER_S = 1e4
MAX_FORCE_N = 1e6
MAX_FILE_MB = 1_048_576.0  # 1 TiB
MAX_BLOCK = 10_000
MAX_SMOOTHING_POINTS = 100_000
MAX_STARTS = 100
MAX_BOOTSTRAP = 10_000
MAX_SEED = 2**63 - 1


def option_name(key: str) -> str:
    """The command-line option of a settings key: ``max_strain`` -> ``--max-strain``."""
    return "--" + key.replace("_", "-")


# --- converters: raw value (TOML, JSON, argparse) -> typed value, or _Bad ------------------

Conv = Callable[[Any], Any]


def _number(v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise _Bad("must be a number")
    f = float(v)
    if not math.isfinite(f):
        raise _Bad("must be a finite number")
    return f


@dataclass(frozen=True)
class Range:
    """The values a number may take: ``[lo, hi]`` (``lo_open``/``hi_open``: that end
    excluded), whole numbers only if ``whole``, plus the single values ``also`` (``0`` =
    off).  Every numeric setting and option declares one (:func:`setting_ranges`)."""

    lo: float
    hi: float
    lo_open: bool = False
    hi_open: bool = False
    whole: bool = False
    unit: str = ""
    also: tuple[float, ...] = ()
    #: instead of ``[lo, hi]``: where the range is declared (a model parameter's domain)
    elsewhere: str = ""

    def holds(self, x: float) -> bool:
        if x in self.also or self.elsewhere:
            return True
        return ((x > self.lo if self.lo_open else x >= self.lo)
                and (x < self.hi if self.hi_open else x <= self.hi))

    def text(self) -> str:
        """``(0, 1]``, ``[1, 100] whole``, ``0 or [20, 10000]``, with the unit."""
        if self.elsewhere:
            return self.elsewhere
        span = (("(" if self.lo_open else "[") + f"{_num_text(self.lo)}, {_num_text(self.hi)}"
                + (")" if self.hi_open else "]"))
        also = "".join(f"{_num_text(a)} or " for a in self.also)
        return f"{also}{span}" + (f" {self.unit}" if self.unit else "")

    def must(self) -> str:
        what = "a whole number" if self.whole else "a number"
        if self.also and not self.elsewhere:
            span = Range(self.lo, self.hi, self.lo_open, self.hi_open, unit=self.unit).text()
            return f"must be {' or '.join(map(_num_text, self.also))} or {what} in {span}"
        return f"must be {what} in {self.text()}"


def _num_text(x: float) -> str:
    if isinstance(x, int) or (float(x).is_integer() and abs(x) < 1e16):
        return f"{int(x)}"
    return f"{x:g}"


#: a model parameter's value or bound: its model's domain, checked when the model is known
DOMAIN = Range(-math.inf, math.inf, elsewhere="inside the model parameter's domain "
               "(ligfit docs model)")


def _ranged(conv: Conv, rng: Range) -> Conv:
    conv.range = rng  # type: ignore[attr-defined]
    return conv


def _real(lo: float, hi: float, *, lo_open: bool = True, hi_open: bool = True,
          unit: str = "", must: str = "") -> Conv:
    """A finite number in ``lo``..``hi`` (``must``: the message, else the range)."""
    rng = Range(lo, hi, lo_open, hi_open, unit=unit)

    def conv(v: Any) -> float:
        f = _number(v)
        if not rng.holds(f):
            raise _Bad(must or rng.must())
        return f
    return _ranged(conv, rng)


def _whole(lo: int, hi: int, note: str = "", also: tuple[int, ...] = ()) -> Conv:
    """A whole number in [lo, hi] (or one of ``also``); the message names the range."""
    rng = Range(lo, hi, whole=True, also=also)
    must = rng.must() + (f" ({note})" if note else "")

    def conv(v: Any) -> int:
        if isinstance(v, bool) or not isinstance(v, int) or not rng.holds(v):
            raise _Bad(must)
        return int(v)
    return _ranged(conv, rng)


def _flag(v: Any) -> bool:
    if not isinstance(v, bool):
        raise _Bad("must be true or false")
    return v


def _text(v: Any) -> str:
    if not isinstance(v, str):
        raise _Bad("must be a text")
    return v


def _choice(*options: str) -> Conv:
    def conv(v: Any) -> str:
        if not isinstance(v, str) or v not in options:
            raise _Bad("must be one of " + ", ".join(repr(o) for o in options))
        return v
    return conv


def _optional(inner: Conv) -> Conv:
    def conv(v: Any) -> Any:
        return None if v is None else inner(v)
    rng = getattr(inner, "range", None)
    return _ranged(conv, rng) if rng is not None else conv


def _text_map(v: Any) -> dict[str, str]:
    if not isinstance(v, Mapping) or not all(isinstance(k, str) and isinstance(x, str)
                                             for k, x in v.items()):
        raise _Bad("must be a table of names to texts (e.g. {force = \"Load\"})")
    return dict(v)


def _pair(lo_min: float, hi_max: float, must: str) -> Conv:
    """Two numbers [low, high], ``lo_min <= low < high <= hi_max``."""
    def conv(v: Any) -> tuple[float, float]:
        try:
            lo, hi = (_number(x) for x in v)
        except (TypeError, ValueError, _Bad):
            raise _Bad(must) from None
        if not lo_min <= lo < hi <= hi_max:
            raise _Bad(must)
        return lo, hi
    return _ranged(conv, Range(lo_min, hi_max))


# --- the base of every record ---------------------------------------------------------------

def _opt(default: Any, conv: Conv, doc: str = "") -> Any:
    """A settings field: its default, its converter (which says what must hold) and a doc."""
    if isinstance(default, dict | list):
        return field(default_factory=lambda: type(default)(default),
                     metadata={"conv": conv, "doc": doc})
    return field(default=default, metadata={"conv": conv, "doc": doc})


def _plain(v: Any) -> Any:
    """A JSON/TOML-ready copy (tuples -> lists, records -> their dict form)."""
    if isinstance(v, Origin):
        return str(v)
    if isinstance(v, ParameterSetting):
        return v.to_dict()
    if isinstance(v, Mapping):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, tuple | list):
        return [_plain(x) for x in v]
    return v


@dataclass(frozen=True)
class _Section:
    """Shared behaviour: convert and check every field, build from a mapping, dict forms."""

    #: the manifest section the record is read from (``""``: none)
    SECTION: ClassVar[str] = ""

    def __post_init__(self) -> None:
        for f in fields(self):
            conv = f.metadata.get("conv")
            if conv is None:
                continue
            value = getattr(self, f.name)
            try:
                object.__setattr__(self, f.name, conv(value))
            except _Bad as bad:  # "key = value: must ..." or "key = value is ..."
                sep = " " if bad.must.startswith("is ") else ": "
                raise SettingsError(f"{f.name} = {shown(value)}{sep}{bad.must}") from None
        self._check_together()

    def _check_together(self) -> None:
        """Checks between fields (none by default)."""

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        """The names of the settings, in declaration order."""
        return tuple(f.name for f in fields(cls))

    @classmethod
    def defaults(cls) -> dict[str, Any]:
        """Each setting's built-in default, in its dict form."""
        return cls().to_dict()

    @classmethod
    def from_mapping(cls: type[S], m: Mapping[str, Any] | None, where: str = "") -> S:
        """The record from a manifest section or option mapping; missing keys take defaults.

        Parameters
        ----------
        m : mapping, optional
            Key -> value (TOML or JSON types).
        where : str
            Where the values come from, for the messages (e.g. ``"study.toml [fit]"``).

        Raises
        ------
        SettingsError
            An unknown key (naming it and the known ones), a wrong type or a value out of
            range (naming the key, the value and what must hold).
        """
        return cls().replace_from(m, where)

    def replace_from(self: S, m: Mapping[str, Any] | None, where: str = "",
                     options: bool = False) -> S:
        """A copy with the keys of ``m`` replaced (``options``: name them as ``--options``)."""
        m = dict(m or {})
        if not m:
            return self
        known = self.keys()
        label = option_name if options else str
        unknown = [k for k in m if k not in known]
        if unknown:
            raise SettingsError(f"{where + ': ' if where else ''}unknown "
                                f"{'option' if options else 'key'} {label(unknown[0])!r}"
                                + (f" in [{self.SECTION}]" if self.SECTION and not options
                                   and not where else "")
                                + f"; the known ones are {', '.join(map(label, known))}")
        try:
            return _dc_replace(self, **self._convert_input(m))
        except SettingsError as exc:
            text = str(exc)
            if options:  # "max_strain = 3.0: ..." -> "--max-strain 3.0: ..."
                key, sep, rest = text.partition(" = ")
                if sep and key in known:
                    text = f"{option_name(key)} {rest}"
            raise SettingsError(f"{where}: {text}" if where else text) from None

    @classmethod
    def _convert_input(cls, m: dict[str, Any]) -> dict[str, Any]:
        """Hook: turn dict-form values (e.g. parameter tables) into field values."""
        return m

    def replace(self: S, **changes: Any) -> S:
        """A validated copy with ``changes`` (unknown names refused like unknown keys)."""
        return self.replace_from(changes)

    def to_dict(self) -> dict[str, Any]:
        """Every setting, JSON-ready; ``from_dict`` of it gives an equal record."""
        return {f.name: _plain(getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_dict(cls: type[S], d: Mapping[str, Any]) -> S:
        """The inverse of :meth:`to_dict`."""
        return cls.from_mapping(d)

    def changed(self) -> dict[str, Any]:
        """The settings that differ from the built-in defaults (dict form)."""
        base = type(self)().to_dict()
        return {k: v for k, v in self.to_dict().items() if base[k] != v}


def layered(base: S, manifest: Mapping[str, Any] | None = None,
            command_line: Mapping[str, Any] | None = None, *, manifest_where: str = "") -> S:
    """Built-in default < manifest < command line, applied in that order.

    Parameters
    ----------
    base : settings record
        The built-in defaults (``FitSettings()`` or a command's declared defaults).
    manifest : mapping, optional
        The manifest section (every key given there replaces the default).
    command_line : mapping, optional
        Option values by settings key; ``None`` means "not given" (the manifest's or the
        default value stays).
    manifest_where : str
        Names the manifest in messages, e.g. ``"study.toml [fit]"``.
    """
    out = base.replace_from(manifest, manifest_where)
    given = {k: v for k, v in (command_line or {}).items() if v is not None}
    return out.replace_from(given, "command line", options=True)


# --- the records ----------------------------------------------------------------------------

#: what an elongation origin must be (every message about one says it the same way)
ORIGIN_MUST = "must be 'recorded', 'fit' or 'preload:N' with N > 0 newtons"


@dataclass(frozen=True)
class Origin:
    """The elongation origin of a fit (ligfit/docs/model.md, "Fitting and prediction").

    ``recorded`` (the export's own zero), ``preload`` (the first time the force reaches
    ``preload_N`` newtons) or ``fit`` (a slack per curve fitted with the parameters).
    Written ``recorded``, ``preload:N`` or ``fit``; :meth:`parse` is the only parser.
    """

    kind: str = "recorded"
    preload_N: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in ("recorded", "preload", "fit") or (
                self.kind == "preload") != (math.isfinite(self.preload_N)
                                            and self.preload_N > 0):
            raise FitError(f"origin {ORIGIN_MUST} (e.g. preload:2); found "
                           f"{self.kind}:{self.preload_N}")

    @classmethod
    def parse(cls, text: str | Origin) -> Origin:
        """``"recorded"``, ``"fit"`` or ``"preload:N"`` (N > 0 newtons) -> Origin.

        Raises
        ------
        FitError
            Anything else (the message shows the three forms).
        """
        if isinstance(text, Origin):
            return text
        s = str(text).strip()
        if s in ("recorded", "fit"):
            return cls(s)
        kind, sep, val = s.partition(":")
        if kind == "preload" and sep:
            try:
                n = float(val)
            except ValueError:
                n = float("nan")
            if math.isfinite(n) and n > 0:
                return cls("preload", n)
        raise FitError(f"origin {ORIGIN_MUST} (e.g. preload:2); found '{text}'")

    def __str__(self) -> str:
        return f"preload:{self.preload_N:g}" if self.kind == "preload" else self.kind


def _origin(v: Any) -> Origin:
    if not isinstance(v, str | Origin):
        raise _Bad(ORIGIN_MUST)
    try:
        return Origin.parse(v)
    except FitError:
        raise _Bad(f"{ORIGIN_MUST} (e.g. preload:2)") from None


@dataclass(frozen=True)
class ParameterSetting:
    """How one model parameter enters a fit (in the spirit of lmfit's ``Parameter``).

    Attributes
    ----------
    value : float, optional
        Start value (or the held value when ``fixed``), in the parameter's unit; ``None``:
        the model's default start.
    fixed : bool
        Held at ``value``, not fitted.
    lower, upper : float, optional
        Bounds of the fit, inside the parameter's domain; ``None``: the model's domain.
    """

    value: float | None = None
    fixed: bool = False
    lower: float | None = None
    upper: float | None = None

    def __post_init__(self) -> None:
        for name in ("value", "lower", "upper"):
            v = getattr(self, name)
            if v is not None:
                try:
                    object.__setattr__(self, name, _number(v))
                except _Bad as bad:
                    raise SettingsError(f"parameter {name} = {shown(v)}: {bad.must}") from None
        if not isinstance(self.fixed, bool):
            raise SettingsError(f"parameter fixed = {self.fixed!r}: must be true or false")
        if self.fixed and self.value is None:
            raise SettingsError("a fixed parameter needs a value")
        if (self.lower is None) != (self.upper is None):
            raise SettingsError(f"parameter bounds ({self.lower}, {self.upper}): give both "
                                "lower and upper, or neither")
        if self.lower is not None and self.upper is not None and not self.lower < self.upper:
            raise SettingsError(f"parameter bounds ({self.lower:g}, {self.upper:g}): lower "
                                "must be below upper")

    @property
    def bounds(self) -> tuple[float, float] | None:
        """``(lower, upper)`` or ``None``."""
        if self.lower is None or self.upper is None:
            return None
        return self.lower, self.upper

    def to_dict(self) -> dict[str, Any]:
        return {"value": self.value, "fixed": self.fixed, "lower": self.lower,
                "upper": self.upper}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ParameterSetting:
        unknown = set(d) - {"value", "fixed", "lower", "upper"}
        if unknown:
            raise SettingsError(f"unknown parameter field(s) {sorted(unknown)}; use value, "
                                "fixed, lower, upper")
        return cls(**dict(d))


def _parameters(v: Any) -> dict[str, ParameterSetting]:
    """``{name: {value, fixed, lower, upper}}``; the numbers' range is the model's domain
    (:data:`DOMAIN`, checked by the fit, which knows the model)."""
    if not isinstance(v, Mapping):
        raise _Bad("must be a table of parameter names to {value, fixed, lower, upper}")
    out = {}
    for k, p in v.items():
        if not isinstance(k, str):
            raise _Bad("parameter names must be texts")
        if isinstance(p, ParameterSetting):
            out[k] = p
        elif isinstance(p, Mapping):
            try:
                out[k] = ParameterSetting.from_dict(p)
            except SettingsError as exc:
                raise _Bad(f"{k}: {exc}") from None
        else:
            raise _Bad(f"{k}: must be a table {{value, fixed, lower, upper}}")
    return out


_parameters.range = DOMAIN  # type: ignore[attr-defined]


def _weights(v: Any) -> str | dict[str, float]:
    if v in ("curve", "point"):
        return str(v)
    if isinstance(v, Mapping) and v:
        try:
            out = {str(k): _number(x) for k, x in v.items()}
        except _Bad:
            out = {}
        if out and all(WEIGHT.holds(x) for x in out.values()):
            return out
    raise _Bad("must be 'curve', 'point' or a table of specimen, group or rate to a weight "
               "in [0, 1e6]")


#: a relative weight of a specimen, group or rate
WEIGHT = Range(0, 1e6)
_weights.range = WEIGHT  # type: ignore[attr-defined]


def _numbers(rng: Range, must: str, empty: bool = False) -> Conv:
    """A list of numbers each in ``rng`` (``empty``: none at all is allowed)."""
    def conv(v: Any) -> tuple[float, ...]:
        if isinstance(v, str) or not isinstance(v, Sequence) or not (v or empty):
            raise _Bad(must)
        try:
            out = tuple(_number(x) for x in v)
        except _Bad:
            raise _Bad(must) from None
        if not all(rng.holds(x) for x in out):
            raise _Bad(must)
        return out
    return _ranged(conv, rng)


#: the range of a strain rate (1/s), everywhere one is given
RATE = Range(0, MAX_RATE_PER_S, lo_open=True, unit="1/s")
_rates = _numbers(RATE, "must be a list of strain rates (1/s) in (0, 1e4], e.g. [0.1, 1]")


def _formats(v: Any) -> tuple[str, ...]:
    try:
        return figure_formats(v, "figures")
    except LigfitError:
        raise _Bad("must be a list of png, svg, pdf (e.g. [\"png\", \"svg\"])") from None


_strains = _numbers(Range(0, 1, lo_open=True),
                    "must be a list of strains, fractions in (0, 1]")


MAX_STRAIN_MUST = (f"must be a strain fraction in (0, {MAX_STRAIN_LIMIT:g}] (0.3 = 30 %, "
                   "1.5 = 150 %)")


def _max_strain(v: Any) -> float:
    f = _number(v)
    if f > MAX_STRAIN_LIMIT:
        raise _Bad(f"is above {MAX_STRAIN_LIMIT:g}: strain is a fraction (0.3 = 30 %); up "
                   f"to {MAX_STRAIN_LIMIT:g} (1.5 = 150 %) is accepted; give {f / 100:g} for "
                   f"{v} %")
    if not f > 0:
        raise _Bad(MAX_STRAIN_MUST)
    return f


_max_strain.range = Range(0, MAX_STRAIN_LIMIT, lo_open=True)  # type: ignore[attr-defined]
SIGNS = ("auto", "flip", "none")


def _sign(v: Any) -> str | dict[str, str]:
    must = ("must be 'auto', 'flip', 'none' or a table per channel, e.g. "
            "{force = \"flip\", elongation = \"none\"}")
    if isinstance(v, str) and v in SIGNS:
        return v
    if isinstance(v, Mapping) and v and set(v) <= {"force", "elongation"} \
            and all(x in SIGNS for x in v.values()):
        return {str(k): str(x) for k, x in v.items()}
    raise _Bad(must)


@dataclass(frozen=True)
class StudySettings(_Section):
    """``[study]``: the sheet and what the study is (paths as written in the manifest)."""

    SECTION: ClassVar[str] = "study"

    sheet: str = _opt("", _text, "the specimen sheet, relative to the manifest")
    sheet_name: str | None = _opt(None, _optional(_text), "the worksheet of an .xlsx sheet")
    name: str = _opt("", _text, "the study's name (default: the manifest's file name)")
    tissue: str = _opt("", _text, "tissue, e.g. ACL (ACL adds the literature table)")
    synthetic: bool = _opt(False, _flag, "the data are generated, not measured")
    group_by: str | None = _opt(None, _optional(_text), "the grouping column")
    description: str = _opt("", _text, "free text")
    source: str = _opt("", _text, "where the data come from")
    validation: str = _opt("", _text, "a study of independent specimens to validate the fit")


@dataclass(frozen=True)
class ImportSettings(_Section):
    """``[import]``: how curve exports are read (``None``: detected per file)."""

    SECTION: ClassVar[str] = "import"

    format: str | None = _opt(None, _optional(_text), "reader name")
    encoding: str | None = _opt(None, _optional(_text), "text encoding")
    block: int | None = _opt(None, _optional(_whole(1, MAX_BLOCK, "the 1-based data block")),
                             "data block")
    sign: str | dict[str, str] = _opt("auto", _sign, "tension positive: auto, flip, none")
    columns: dict[str, str] | None = _opt(None, _optional(_text_map),
                                          "channel -> column name")
    units: dict[str, str] | None = _opt(None, _optional(_text_map), "channel -> unit")
    delimiter: str | None = _opt(None, _optional(_text), "field delimiter")
    decimal: str | None = _opt(None, _optional(_choice(".", ",")), "decimal mark")
    wide: str | None = _opt(None, _optional(_text), "the channel of a table with one curve "
                            "per column (file = \"table.csv#COLUMN\")")
    # read limits (ligfit.io.guard.Limits holds the same defaults; guard.configure applies
    # them while the study is read)
    max_file_mb: float = _opt(512.0, _real(0, MAX_FILE_MB, hi_open=False, unit="MB"),
                              "largest file read, and largest unpacked .xlsx (MB)")
    max_columns: int = _opt(10_000, _whole(1, 1_000_000),
                            "most columns in one row")
    max_rows: int = _opt(1_048_576, _whole(1, 100_000_000),
                         "most rows of a sheet")

    def reader_options(self) -> dict[str, Any]:
        """The keyword arguments of :func:`ligfit.io.read_curve` (not ``format``)."""
        return {"encoding": self.encoding, "block": self.block, "columns": self.columns,
                "units": self.units, "delimiter": self.delimiter, "decimal": self.decimal,
                "wide": self.wide}


_ramp_strains = _numbers(Range(0, 3, True, True), "must be a list of strains (fractions) in "
                         "(0, 3), e.g. [0.01, 0.02]", empty=True)


def _fraction_open(name: str) -> Conv:
    return _real(0.0, 1.0, must=f"{name} must be a fraction in (0, 1)")


STRAIN_WINDOW_MUST = ("must be two strains [low, high] as fractions, 0 <= low < high <= 1 "
                      "(ISO 527: [0.0005, 0.0025])")


@dataclass(frozen=True)
class AnalysisSettings(_Section):
    """``[analysis]``: parameters of the curve analysis (ligfit/docs/model.md, "Properties")."""

    SECTION: ClassVar[str] = "analysis"

    zero_force_fraction: float = _opt(0.01, _real(0, 0.5, must="must be in (0, 0.5)"))
    zero_force_N: float | None = _opt(None, _optional(_real(0, MAX_FORCE_N, hi_open=False,
                                                                   unit="N")))
    drop_fraction: float = _opt(0.2, _real(0, 1, must="must be in (0, 1)"))
    linear_method: str = _opt("force-band", _choice("force-band", "max-slope"))
    force_band: tuple[float, float] = _opt(
        (0.2, 0.8), _pair(0, 1, "must be two fractions [low, high], 0 <= low < high <= 1"))
    window_fraction: float = _opt(0.2, _real(0, 1, must="must be in (0, 1)"))
    smoothing_points: int = _opt(0, _whole(0, MAX_SMOOTHING_POINTS, "samples of the moving "
                                           "average; 0 or 1 = none"))
    yield_tolerance: float = _opt(0.05, _real(0, 1, must="must be in (0, 1)"))
    yield_method: str = _opt("tolerance", _choice("tolerance", "offset"),
                             "yield: first point below the linear fit, or offset yield")
    yield_offset: float = _opt(0.002, _real(0, 0.5, must="must be a strain in (0, 0.5), "
                                            "e.g. 0.002"), "offset of the offset yield")
    ramp_strains: tuple[float, ...] = _opt((0.01, 0.02, 0.03), _ramp_strains,
                                           "strains at which each ramp's force is reported")
    plausible_failure_strain: tuple[float, float] = _opt(
        (0.005, 3.0), _pair(0, 100, "must be two strains [low, high], 0 <= low < high <= 100"))
    plausible_modulus_MPa: tuple[float, float] = _opt(
        (0.1, 10000.0), _pair(0, 1e6, "must be two moduli (MPa) [low, high], 0 <= low < high "
                              "<= 1e6"))
    plausible_failure_stress_MPa: tuple[float, float] = _opt(
        (0.01, 500.0), _pair(0, 1e5, "must be two stresses (MPa) [low, high], 0 <= low < "
                             "high <= 1e5"))
    min_linear_r2: float = _opt(0.9, _real(0, 1, lo_open=False, hi_open=False,
                                           must="must be in [0, 1]"))
    early_failure_fraction: float = _opt(0.02, _real(0, 1, lo_open=False,
                                                     must="must be in [0, 1)"))
    strain_source: str = _opt("local", _choice("local", "crosshead"),
                              "strain of the material properties: the export's local strain "
                              "channel (extensometer, video, DIC) when it has one, else the "
                              "crosshead elongation / L0")
    modulus_strain_window: tuple[float, float] | None = _opt(
        None, _optional(_pair(0, 1, STRAIN_WINDOW_MUST)),
        "Young's modulus over this strain window (ISO 527: [0.0005, 0.0025]) instead of the "
        "linear region")
    modulus_window_method: str = _opt("regression", _choice("regression", "chord"),
                                      "modulus over the strain window: least-squares line "
                                      "or chord between its ends")

    def _check_together(self) -> None:
        if self.force_band[1] > 1:
            raise SettingsError(f"force_band = {list(self.force_band)}: must be two fractions "
                                "[low, high], 0 <= low < high <= 1")
        w = self.modulus_strain_window
        if w is not None and w[1] > 1:
            raise SettingsError(f"modulus_strain_window = {list(w)}: {STRAIN_WINDOW_MUST}")


#: ``[fit] intervals = "auto"``: profile-likelihood intervals for a model of at most this many
#: parameters, else asymptotic ones (profiles cost one refit per parameter and end)
AUTO_PROFILE_MAX_PARAMETERS = 6


@dataclass(frozen=True)
class FitSettings(_Section):
    """``[fit]`` and the options of ``ligfit fit``: what is fitted, and how.

    The defaults are those of ``ligfit fit``; ``analyze`` and ``demo`` start from
    :data:`ANALYZE_FIT_DEFAULTS`.
    """

    SECTION: ClassVar[str] = "fit"
    #: the keys a manifest's ``[fit]`` may give (the others are command-line options)
    MANIFEST_KEYS: ClassVar[tuple[str, ...]] = ("max_strain", "model", "mode", "origin",
                                                "intervals", "length_mm", "population",
                                                "band")

    model: str = _opt("devita-slaughter", _text, "registered model name")
    max_strain: float = _opt(DEFAULT_MAX_STRAIN, _max_strain, "engineering-strain cut-off "
                             "ΔL/L0")
    mode: str = _opt("specimen", _choice("specimen", "paper"))
    rate: str = _opt("auto", _choice("auto", "measured", "crosshead"), "strain-rate definition")
    origin: Origin = _opt(Origin(), _origin, "elongation origin")
    intervals: str = _opt("asymptotic", _choice("asymptotic", "profile", "auto"))
    weights: str | dict[str, float] = _opt("curve", _weights)
    starts: int = _opt(3, _whole(1, MAX_STARTS), "least-squares starts")
    bootstrap: int = _opt(0, _whole(MIN_BOOTSTRAP, MAX_BOOTSTRAP, "0 = off", also=(0,)),
                          "specimen resamples")
    seed: int = _opt(0, _whole(0, MAX_SEED), "random seed of starts and bootstrap")
    population: bool = _opt(False, _flag, "also fit the population model")
    band: float = _opt(0.9, _real(0, 1, must="must be a fraction in (0, 1), e.g. 0.9"),
                       "prediction-band fraction of a population fit")
    per_specimen: bool = _opt(False, _flag, "also fit every specimen on its own")
    length_mm: float | None = _opt(None, _optional(_real(0, MAX_LENGTH_MM, hi_open=False,
                                                                  unit="mm")),
                                   "paper mode: resting length of the average curves")
    parameters: dict[str, ParameterSetting] = _opt({}, _parameters,
                                            "start value, fixed, bounds per parameter")

    def _check_together(self) -> None:
        if 0 < self.bootstrap < MIN_BOOTSTRAP:
            raise SettingsError(f"bootstrap = {self.bootstrap}: needs at least "
                                f"{MIN_BOOTSTRAP} resamples for a 95 % interval (or 0 for "
                                "none)")
        if self.mode == "paper" and self.population:
            raise SettingsError("population = true needs the specimens' own curves; mode = "
                                "'paper' fits the rate-average curves: use mode 'specimen'")
        if self.mode == "paper" and self.per_specimen:
            raise SettingsError("per_specimen = true needs the specimens' own curves; mode = "
                                "'paper' fits the rate-average curves: use mode 'specimen'")
        for k, p in self.parameters.items():
            b = p.bounds
            if p.fixed and b is not None and p.value is not None \
                    and not b[0] <= p.value <= b[1]:
                raise SettingsError(f"parameter {k}: fixed value {p.value:g} lies outside its "
                                    f"own bounds {p.lower:g}:{p.upper:g}; a fixed parameter is "
                                    "not fitted: drop one of the two")

    # --- the three maps the fit takes ------------------------------------------------------
    @property
    def fixed(self) -> dict[str, float]:
        """Held parameters: name -> value."""
        return {k: float(p.value) for k, p in self.parameters.items()
                if p.fixed and p.value is not None}

    @property
    def initial(self) -> dict[str, float]:
        """Start values of the free parameters that have one."""
        return {k: float(p.value) for k, p in self.parameters.items()
                if not p.fixed and p.value is not None}

    @property
    def bounds(self) -> dict[str, tuple[float, float]]:
        """(lower, upper) of the parameters that have bounds."""
        return {k: b for k, p in self.parameters.items() if (b := p.bounds) is not None}

    def intervals_for(self, n_parameters: int) -> str:
        """The interval method for a model of ``n_parameters`` (resolves ``auto``)."""
        if self.intervals != "auto":
            return self.intervals
        return "profile" if n_parameters <= AUTO_PROFILE_MAX_PARAMETERS else "asymptotic"

    def summary(self) -> str:
        """One line: the effective settings a user needs to see which value won."""
        parts = [f"model {self.model}", f"max_strain {self.max_strain:g}", f"mode {self.mode}",
                 f"origin {self.origin}", f"intervals {self.intervals}",
                 f"rate {self.rate}", f"starts {self.starts}"]
        if self.bootstrap:
            parts.append(f"bootstrap {self.bootstrap} (seed {self.seed})")
        if self.population:
            parts.append(f"population (band {self.band:g})")
        if self.per_specimen:
            parts.append("per-specimen")
        if self.length_mm is not None:
            parts.append(f"length_mm {self.length_mm:g}")
        if self.weights != "curve":
            parts.append(f"weights {self.weights}")
        for k, p in self.parameters.items():
            parts.append(f"{k} fixed at {p.value:g}" if p.fixed else
                         f"{k} " + ", ".join(x for x in (
                             f"from {p.value:g}" if p.value is not None else "",
                             f"in [{p.lower:g}, {p.upper:g}]" if p.bounds else "") if x))
        return "; ".join(parts)

    @staticmethod
    def from_maps(*, fixed: Mapping[str, float] | None = None,
                  initial: Mapping[str, float] | None = None,
                  bounds: Mapping[str, tuple[float, float]] | None = None
                  ) -> dict[str, ParameterSetting]:
        """One :class:`ParameterSetting` per name from the three maps of :func:`ligfit.fit`."""
        names = dict.fromkeys([*(initial or {}), *(fixed or {}), *(bounds or {})])
        out = {}
        for k in names:
            b = (bounds or {}).get(k)
            fx = k in (fixed or {})
            v = (fixed or {})[k] if fx else (initial or {}).get(k)
            out[k] = ParameterSetting(value=v, fixed=fx, lower=None if b is None else b[0],
                               upper=None if b is None else b[1])
        return out


#: ``analyze`` and ``demo``: profile intervals where the model is small (``intervals =
#: "auto"``); everything else as :class:`FitSettings`
ANALYZE_FIT_DEFAULTS = FitSettings(intervals="auto")

@dataclass(frozen=True)
class ReportSettings(_Section):
    """``[report]``: what the analysis adds to its report."""

    SECTION: ClassVar[str] = "report"

    #: nominal strain rates (1/s) predicted beside the tested ones; None: the tested rates,
    #: their midpoints and a decade above
    #: (:func:`ligfit.predict.prediction.default_prediction_rates`)
    prediction_rates_per_s: tuple[float, ...] | None = _opt(None, _optional(_rates))
    literature: str | None = _opt(None, _optional(_text), "extra literature rows (CSV)")
    figures: tuple[str, ...] = _opt(DEFAULT_FIGURE_FORMATS, _formats, "figure formats")


@dataclass(frozen=True)
class StatsSettings(_Section):
    """The group statistics (``--mwu``, ``--correction``; ligfit/docs/statistics.md)."""

    mwu: str = _opt("exact", _choice("exact", "asymptotic"), "Mann-Whitney p method")
    correction: str = _opt("none", _choice("none", "bonferroni", "holm"),
                           "multiple-comparison correction of the pairwise p values")


#: strains (fractions) at which a validation reports the force error
VALIDATION_STRAINS = (0.1, 0.2, 0.3)


@dataclass(frozen=True)
class ValidationSettings(_Section):
    """How a fit is validated on independent specimens (``ligfit validate``, ``[study]
    validation``)."""

    study: str = _opt("", _text, "the independent study (sheet or manifest)")
    max_strain: float | None = _opt(None, _optional(_max_strain),
                                    "cut-off; default: the fit's own")
    strains: tuple[float, ...] = _opt(VALIDATION_STRAINS, _strains)


#: every record, by manifest section (``ligfit-outputs.json`` records them under these names)
SECTIONS: dict[str, type[_Section]] = {"study": StudySettings, "import": ImportSettings,
                                       "analysis": AnalysisSettings, "fit": FitSettings,
                                       "report": ReportSettings}



@dataclass(frozen=True)
class RunSettings:
    """Every settings record one run used, by section: what ``ligfit-outputs.json`` records
    under ``settings`` (a section the command has no use for is None and left out).

    ``import_`` is the ``[import]`` section (``import`` is a Python keyword).
    """

    study: StudySettings | None = None
    import_: ImportSettings | None = None
    analysis: AnalysisSettings | None = None
    fit: FitSettings | None = None
    report: ReportSettings | None = None
    statistics: StatsSettings | None = None
    validation: ValidationSettings | None = None

    def replace(self, **changes: Any) -> RunSettings:
        """A copy with whole records replaced (``report=...``, ``statistics=...``)."""
        return _dc_replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """``{section: record.to_dict()}`` for each section given, in manifest order."""
        return {f.name.rstrip("_"): rec.to_dict() for f in fields(self)
                if (rec := getattr(self, f.name)) is not None}


# --- every numeric setting and command-line option, with its range ------------------------

#: most samples ``predict --points`` computes (a 10⁶-sample curve is ~50 MB of CSV)
MAX_PREDICT_POINTS = 1_000_000
#: most simulated studies per n of ``ligfit plan --draws`` (10⁵ take minutes)
MAX_DRAWS = 100_000


def field_range(record: type[_Section], key: str) -> Range | None:
    """The declared range of a numeric setting (``None`` for one that is not a number)."""
    f = {x.name: x for x in fields(record)}[key]
    return getattr(f.metadata.get("conv"), "range", None)


@dataclass(frozen=True)
class NumberOption:
    """A numeric command-line option: its range, what it is, and the setting it sets (whose
    converter then checks it, so the two cannot differ)."""

    range: Range
    doc: str
    setting: tuple[type[_Section], str] | None = None
    #: a comma-separated list of numbers (``--rates 0.01,0.1``)
    listed: bool = False
    #: one element of the setting's list (``--predict-rates R [R ...]``)
    element: bool = False


def _setting_option(record: type[_Section], key: str, doc: str, element: bool = False
                    ) -> NumberOption:
    rng = field_range(record, key)
    assert rng is not None, key
    return NumberOption(rng, doc, (record, key), element=element)


_FRACTION = Range(0, 1, True, True)
_LOG_SD = Range(0, 5, hi_open=True)

#: every numeric option of the command line, by name (the same name has the same range in
#: every command); ``ligfit.cli.parser`` takes its converters from here
OPTIONS: dict[str, NumberOption] = {
    "--max-strain": _setting_option(FitSettings, "max_strain", "engineering-strain cut-off "
                                    "ΔL/L0 (a fraction)"),
    "--starts": _setting_option(FitSettings, "starts", "least-squares starts"),
    "--bootstrap": _setting_option(FitSettings, "bootstrap", "specimen resamples"),
    "--seed": _setting_option(FitSettings, "seed", "random seed"),
    "--length-mm": _setting_option(FitSettings, "length_mm", "resting length"),
    "--block": _setting_option(ImportSettings, "block", "the 1-based data block"),
    "--predict-rates": _setting_option(ReportSettings, "prediction_rates_per_s",
                                       "nominal strain rates predicted", element=True),
    "--strain-rate": NumberOption(RATE, "nominal strain rate"),
    "--area-mm2": NumberOption(Range(0, MAX_AREA_MM2, lo_open=True, unit="mm²"),
                               "cross-section area"),
    "--points": NumberOption(Range(2, MAX_PREDICT_POINTS, whole=True),
                             "samples of the predicted curve"),
    "--band": _setting_option(FitSettings, "band", "fraction of specimens in the band"),
    "--reference-strain": NumberOption(Range(-0.5, 1, lo_open=True),
                                       "strain of the reference pose (a fraction)"),
    "--reference-force-N": NumberOption(Range(0, MAX_FORCE_N, lo_open=True, unit="N"),
                                        "force of the reference pose"),
    "--rates": NumberOption(RATE, "nominal strain rates", listed=True),
    "--strain": NumberOption(_FRACTION, "engineering strain (a fraction)"),
    "--power": NumberOption(_FRACTION, "target power"),
    "--alpha": NumberOption(_FRACTION, "significance level"),
    "--draws": NumberOption(Range(100, MAX_DRAWS, whole=True), "simulated studies per n"),
    "--within-log-sd": NumberOption(_LOG_SD, "SD of the log force of one specimen retested"),
    "--area-log-sd": NumberOption(_LOG_SD, "SD of log area between specimens"),
}


def _one_number(text: str, whole: bool) -> float:
    t = text.strip()
    try:
        v = float(t)
    except ValueError:
        raise _Bad(f"'{text}' is not {'a whole number' if whole else 'a number'}") from None
    if whole:
        if not (math.isfinite(v) and v.is_integer()):
            raise _Bad(f"'{text}' is not a whole number")
        try:
            return int(t)
        except ValueError:  # "1e9": a whole number written as a float
            return int(v)
    return v


def option_value(option: str, text: str) -> Any:
    """The value of a numeric command-line option's text, checked against its range.

    Raises
    ------
    SettingsError
        Not a number, or outside the range; the message names the range.
    """
    spec = OPTIONS[option]
    rng = spec.range

    def one(part: str) -> Any:
        try:
            v = _one_number(part, rng.whole)
            if spec.setting is not None and not (spec.listed or spec.element):
                record, key = spec.setting
                conv = {f.name: f for f in fields(record)}[key].metadata["conv"]
                return conv(v)
            if not rng.holds(v):
                raise _Bad(rng.must())
            return v
        except _Bad as bad:
            if bad.must.startswith("'"):  # not a number at all
                raise SettingsError(f"{bad.must}; give {rng.must()[8:]} ({spec.doc})") \
                    from None
            named = rng.text() in bad.must or rng.must() in bad.must
            must = bad.must if named else f"{bad.must}; {rng.must()}"
            raise SettingsError(f"{must} ({spec.doc}); found {part.strip()}") from None
    if spec.listed:
        parts = [t for t in text.split(",") if t.strip()]
        if not parts:
            raise SettingsError(f"give one or more numbers in {rng.text()}, comma-separated")
        return [one(t) for t in parts]
    return one(text)


def setting_ranges() -> list[tuple[str, str, str, str]]:
    """(where, name, range, default) of every numeric manifest setting and command-line
    option: the list of the docs and of the closing note (``python -m ligfit.core.settings``)."""
    out: list[tuple[str, str, str, str]] = []
    records: list[type[_Section]] = [*SECTIONS.values(), ValidationSettings]
    for record in records:
        for f in fields(record):
            rng = getattr(f.metadata.get("conv"), "range", None)
            if rng is not None:
                where = f"[{record.SECTION}]" if record.SECTION else record.__name__
                out.append((where, f.name, rng.text(), repr(_plain(getattr(record(), f.name)))))
    for name, spec in OPTIONS.items():
        setting = f" (= [{spec.setting[0].SECTION}] {spec.setting[1]})" if spec.setting else ""
        out.append(("option", name + setting, spec.range.text()
                    + (" each, comma-separated" if spec.listed else ""), spec.doc))
    return out


def ranges_markdown() -> str:
    """:func:`setting_ranges` as a Markdown table."""
    rows = ["| where | setting or option | range | default / meaning |", "|---|---|---|---|"]
    rows += [f"| {w} | `{n}` | {r} | {d} |" for w, n, r, d in setting_ranges()]
    return "\n".join(rows) + "\n"


if __name__ == "__main__":  # pragma: no cover
    print(ranges_markdown(), end="")

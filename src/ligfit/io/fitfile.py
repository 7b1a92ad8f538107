"""FIT.json: read it bounded and check every field's type and range before it is used.

:func:`read_fit_json` is how :meth:`ligfit.fitting.FitResult.from_json` — so ``predict``,
``validate``, ``export`` and their ``--band`` — reads a fit. The file must be a regular
file of at most :data:`MAX_FIT_MB` (a FIFO or ``/dev/zero`` is refused at once,
:mod:`.guard`) and valid JSON (a 5 000-digit integer or an array nested 100 000 deep is
refused, not a crash), and it must pass :func:`check_fit`: every field ligfit writes has
the type it writes (lists where lists belong, mappings where mappings belong, ``nfev`` a
whole number), numbers are finite where a number is needed, positive where physical
(areas, lengths, rates, standard errors), ``settings.max_strain`` is in (0, 10],
``settings.rates_per_s`` is a non-empty list (absent only in a result built in Python
rather than by a fit: no rate is then judged an extrapolation), and a population block has
every key a band needs, of matching sizes.  A failure is one :class:`InputFileError`
naming the field (``settings.max_strain``, ``population.log_covariance``) — exit 2.

Fields ligfit does not know are ignored (a newer ligfit may add some), except inside
``settings.options``: those are the run's typed :class:`~ligfit.core.settings.FitSettings` and
are checked as strictly as a manifest's ``[fit]`` (an unknown key is refused, with a hint
to upgrade if a newer ligfit wrote it); ``format_version``
(written from version 1 on; absent in older files, read as 1) above
:data:`FORMAT_VERSION` is refused.  ``null`` stands for a number that is not finite (JSON
has no NaN) where ligfit writes one.

:func:`write_fit_json` writes :meth:`~ligfit.fitting.FitResult.to_dict` atomically.  The
module is one concept, the FIT.json format (its schema, checks, reading and writing), hence
its length.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..core.errors import FitError, InputFileError, LigfitError, UnknownNameError
from ..core.fields import check_fields, kind_text, short_text
from ..core.settings import ORIGIN_MUST, FitSettings, Origin
from ..models import get_model
from . import guard
from .fitschema import (
    CURVE_FIELDS,
    GOODNESS_FIELDS,
    PARAMETER_FIELDS,
    RUN_FIELDS,
    SETTINGS_FIELDS,
    SPECIMEN_PARAMETER_FIELDS,
)
from .write import atomic_write_text

#: the FIT.json layout this ligfit writes and reads
FORMAT_VERSION = 1
#: the largest FIT.json read (MiB): a population fit of 2 000 specimens is ~3 MB
MAX_FIT_MB = 64.0

_FIX = "give a FIT.json written by 'ligfit fit' (or rerun it)"


class _Check:
    """Type and range checks that name the field (``where``) of one FIT.json."""

    def __init__(self, source: Path | str) -> None:
        self.source = source

    def fail(self, where: str, problem: str) -> InputFileError:
        return InputFileError(self.source, f"{where} {problem}", _FIX, where)

    def mapping(self, v: Any, where: str) -> Mapping[str, Any]:
        if not isinstance(v, dict):
            raise self.fail(where, f"must be a mapping (JSON object); found {_kind(v)}")
        return v

    def items(self, v: Any, where: str, n: int | None = None, nonempty: bool = False
              ) -> list[Any]:
        if not isinstance(v, list):
            raise self.fail(where, f"must be a list; found {_kind(v)}")
        if n is not None and len(v) != n:
            raise self.fail(where, f"must have {n} entries; found {len(v)}")
        if nonempty and not v:
            raise self.fail(where, "must not be empty")
        return v

    def text(self, v: Any, where: str) -> str:
        if not isinstance(v, str):
            raise self.fail(where, f"must be text; found {_kind(v)}")
        return v

    def flag(self, v: Any, where: str) -> bool:
        if not isinstance(v, bool):
            raise self.fail(where, f"must be true or false; found {_kind(v)}")
        return v

    def whole(self, v: Any, where: str, minimum: int = 0) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(where, f"must be a whole number; found {_kind(v)}")
        if not minimum <= v <= 10**15:
            raise self.fail(where, f"must be a whole number from {minimum} to 1e15; found "
                            f"{_short(v)}")
        return v

    def number(self, v: Any, where: str, *, null: bool = False, positive: bool = False,
               nonnegative: bool = False, low: float = -math.inf, high: float = math.inf
               ) -> float | None:
        """A JSON number (finite; ``null`` allowed if ``null``), in range."""
        if v is None and null:
            return None
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.fail(where, f"must be a number{' or null' if null else ''}; found "
                            f"{_kind(v)}")
        try:
            x = float(v)
        except OverflowError:
            x = math.inf
        if not math.isfinite(x):
            raise self.fail(where, f"must be a finite number; found {_short(v)}")
        if positive and not x > 0:
            raise self.fail(where, f"must be positive; found {x:g}")
        if nonnegative and x < 0:
            raise self.fail(where, f"must not be negative; found {x:g}")
        if not low <= x <= high:
            span = f"(0, {high:g}]" if positive and low == -math.inf else f"[{low:g}, {high:g}]"
            raise self.fail(where, f"must be within {span}; found {x:g}")
        return x

    def interval(self, v: Any, where: str, null: bool = True) -> None:
        if v is None and null:
            return
        for i, e in enumerate(self.items(v, where, 2)):
            self.number(e, f"{where}[{i}]", null=True)

    def matrix(self, v: Any, where: str, n: int) -> None:
        for i, row in enumerate(self.items(v, where, n)):
            for j, e in enumerate(self.items(row, f"{where}[{i}]", n)):
                self.number(e, f"{where}[{i}][{j}]")


_kind, _short = kind_text, short_text


def _parameter(c: _Check, p: Any, where: str, full: bool = True) -> None:
    """One parameter: the fields :data:`.fitschema.PARAMETER_FIELDS` declares (of a
    population's specimen, :data:`~.fitschema.SPECIMEN_PARAMETER_FIELDS`)."""
    check_fields(c.mapping(p, where), PARAMETER_FIELDS if full else SPECIMEN_PARAMETER_FIELDS,
                 where, c.fail)


def _goodness(c: _Check, g: Any, where: str) -> None:
    check_fields(g, GOODNESS_FIELDS, where, c.fail)


def _fixed(c: _Check, fixed: Any) -> None:
    """``settings.fixed``: parameter -> value, or (older files) a list of names."""
    if isinstance(fixed, dict):
        for k, v in fixed.items():
            c.number(v, f"settings.fixed.{k}")
    else:
        for i, k in enumerate(c.items(fixed, "settings.fixed")):
            c.text(k, f"settings.fixed[{i}]")


def _bootstrap(c: _Check, b: Any) -> None:
    """``settings.bootstrap``: resamples, converged, seed (whole numbers) and scheme."""
    b = c.mapping(b, "settings.bootstrap")
    for k in ("resamples", "converged"):
        c.whole(b.get(k), f"settings.bootstrap.{k}")
    seed = b.get("seed")
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise c.fail("settings.bootstrap.seed", f"must be a whole number; found "
                     f"{_kind(seed)}")
    c.text(b.get("scheme"), "settings.bootstrap.scheme")


def _per_specimen(c: _Check, ps: Any) -> None:
    """``settings.per_specimen.spread``: per parameter mean, sd, cv and the specimens whose
    value is undetermined."""
    ps = c.mapping(ps, "settings.per_specimen")
    spread = c.mapping(ps.get("spread"), "settings.per_specimen.spread")
    for name, st in spread.items():
        w = f"settings.per_specimen.spread.{name}"
        st = c.mapping(st, w)
        for k in ("mean", "sd", "cv"):
            c.number(st.get(k), f"{w}.{k}", null=True)
        for i, sid in enumerate(c.items(st.get("undetermined_specimens", []),
                                        f"{w}.undetermined_specimens")):
            c.text(sid, f"{w}.undetermined_specimens[{i}]")


def _settings(c: _Check, s: Any) -> None:
    s = c.mapping(s, "settings")
    # the single-valued fields (fitschema.SETTINGS_FIELDS); rates_per_s is absent only in a
    # result built in Python, not by a fit (then no rate is judged an extrapolation, as
    # FitResult.extrapolation does); an empty list is a tampered file
    check_fields(s, SETTINGS_FIELDS, "settings", c.fail)
    if "origin" in s:  # the record holds an Origin: refused here, naming the field
        try:
            Origin.parse(s["origin"])
        except FitError:
            raise c.fail("settings.origin", f"{ORIGIN_MUST}; found {_short(s['origin'])}") \
                from None
    if "fixed" in s:
        _fixed(c, s["fixed"])
    if s.get("strain_reached_by_rate") is not None:
        for i, pair in enumerate(c.items(s["strain_reached_by_rate"],
                                         "settings.strain_reached_by_rate")):
            w = f"settings.strain_reached_by_rate[{i}]"
            rate, strain = c.items(pair, w, n=2)
            c.number(rate, f"{w}[0]", positive=True)
            c.number(strain, f"{w}[1]", nonnegative=True)
    if s.get("bootstrap") is not None:
        _bootstrap(c, s["bootstrap"])
    if s.get("options") is not None:
        options = c.mapping(s["options"], "settings.options")
        try:
            FitSettings.from_dict(options)
        except LigfitError as exc:
            raise c.fail("settings.options", f"are not settings this ligfit knows ({exc}); "
                         "if a newer ligfit wrote the file, upgrade ligfit") from None
    if "per_specimen" in s:
        _per_specimen(c, s["per_specimen"])


def _population(c: _Check, pop: Any, names: set[str]) -> None:
    pop = c.mapping(pop, "population")
    if not pop:
        return
    for k in ("method", "distribution"):
        c.text(pop.get(k), f"population.{k}")
    c.whole(pop.get("n_specimens"), "population.n_specimens", minimum=2)
    lists: dict[str, list[str]] = {}
    for key in ("scale_parameters", "shared_parameters"):
        lists[key] = [c.text(n, f"population.{key}[{i}]")
                      for i, n in enumerate(c.items(pop.get(key), f"population.{key}"))]
        unknown = [n for n in lists[key] if n not in names]
        if unknown:
            raise c.fail(f"population.{key}", f"names {', '.join(unknown)}, not parameters "
                         "of the model")
    scale, shared = lists["scale_parameters"], lists["shared_parameters"]
    if not scale:
        raise c.fail("population.scale_parameters", "must not be empty")
    n_scale, n_shared = len(scale), len(shared)
    params = c.mapping(pop.get("parameters"), "population.parameters")
    for n in scale:
        w = f"population.parameters.{n}"
        p = c.mapping(params.get(n), w)
        c.number(p.get("median"), f"{w}.median", positive=True)
        c.number(p.get("log_sd"), f"{w}.log_sd", nonnegative=True)
        for key in ("median_ci95", "log_sd_ci95"):
            c.interval(p.get(key), f"{w}.{key}", null=False)
        for key in ("observed_log_sd", "mean_estimation_log_sd"):
            c.number(p.get(key), f"{w}.{key}", null=True, nonnegative=True)
        c.text(p.get("unit"), f"{w}.unit")
    for i, v in enumerate(c.items(pop.get("log_mean"), "population.log_mean", n_scale)):
        c.number(v, f"population.log_mean[{i}]")
    for key in ("log_covariance", "log_mean_covariance"):
        c.matrix(pop.get(key), f"population.{key}", n_scale)
    if "mean_estimation_log_covariance" in pop:
        c.matrix(pop["mean_estimation_log_covariance"],
                 "population.mean_estimation_log_covariance", n_scale)
    if "shared_covariance" in pop:
        c.matrix(pop["shared_covariance"], "population.shared_covariance", n_shared)
    if "shared_log_scale" in pop:
        for i, v in enumerate(c.items(pop["shared_log_scale"], "population.shared_log_scale",
                                      n_shared)):
            c.flag(v, f"population.shared_log_scale[{i}]")


def _header(c: _Check, d: dict[str, Any], source: Path | str) -> None:
    """``format_version`` (refused when newer than this ligfit reads), ``model``,
    ``ligfit_version`` and ``message``."""
    if "format_version" in d:
        v = c.whole(d["format_version"], "format_version", minimum=1)
        if v > FORMAT_VERSION:
            raise InputFileError(source, f"format_version {v} was written by a newer ligfit "
                                 f"(this one reads up to {FORMAT_VERSION})",
                                 "upgrade ligfit to read it", "format_version")
    for k in ("model", "ligfit_version", "message"):
        if k in d or k == "model":
            c.text(d.get(k), k)


def _correlation(c: _Check, d: dict[str, Any]) -> None:
    """``correlation``: parameter -> parameter -> a number in [-1, 1] (or null)."""
    corr = c.mapping(d.get("correlation", {}), "correlation")
    for a, row in corr.items():
        for b, r in c.mapping(row, f"correlation.{a}").items():
            c.number(r, f"correlation.{a}.{b}", null=True, low=-1 - 1e-6, high=1 + 1e-6)


def _curves(c: _Check, d: dict[str, Any]) -> None:
    """``curves``: one entry per fitted curve (specimen, positive rate in 1/s, goodness,
    origin in mm)."""
    for i, row in enumerate(c.items(d.get("curves", []), "curves")):
        w = f"curves[{i}]"
        check_fields(c.mapping(row, w), (*CURVE_FIELDS, *GOODNESS_FIELDS), w, c.fail)


def _run(c: _Check, d: dict[str, Any]) -> None:
    """How the optimiser ran: ``success``, ``nfev``, ``aic``, ``bic``,
    ``condition_number`` and ``warnings``."""
    check_fields(d, RUN_FIELDS, "", c.fail)
    for i, w in enumerate(c.items(d.get("warnings", []), "warnings")):
        c.text(w, f"warnings[{i}]")


def _identifiability(c: _Check, d: dict[str, Any]) -> None:
    """``identifiability`` (statement, counts, singular values) and ``well_determined``
    (combinations of parameters with value and standard errors)."""
    ident = c.mapping(d.get("identifiability", {}), "identifiability")
    if "statement" in ident:
        c.text(ident["statement"], "identifiability.statement")
    for k in ("determined", "free"):
        if k in ident:
            c.whole(ident[k], f"identifiability.{k}")
    for k in ("singular_values", "direction_relative_se"):
        for i, v in enumerate(c.items(ident.get(k, []), f"identifiability.{k}")):
            c.number(v, f"identifiability.{k}[{i}]", null=True)
    for i, comb in enumerate(c.items(d.get("well_determined", []), "well_determined")):
        w = f"well_determined[{i}]"
        comb = c.mapping(comb, w)
        c.text(comb.get("expression"), f"{w}.expression")
        for k in ("value", "stderr", "relative_stderr"):
            c.number(comb.get(k), f"{w}.{k}", null=k != "value")


def _specimens(c: _Check, d: dict[str, Any]) -> None:
    """``specimens`` of a population fit: id, group, positive rates (1/s), curve count,
    per-specimen parameters and goodness."""
    for i, sp in enumerate(c.items(d.get("specimens", []), "specimens")):
        w = f"specimens[{i}]"
        sp = c.mapping(sp, w)
        c.text(sp.get("specimen"), f"{w}.specimen")
        if "group" in sp:
            c.text(sp["group"], f"{w}.group")
        for j, r in enumerate(c.items(sp.get("strain_rates_per_s", []),
                                      f"{w}.strain_rates_per_s")):
            c.number(r, f"{w}.strain_rates_per_s[{j}]", positive=True)
        if "n_curves" in sp:
            c.whole(sp["n_curves"], f"{w}.n_curves", minimum=1)
        for name, p in c.mapping(sp.get("parameters", {}), f"{w}.parameters").items():
            _parameter(c, p, f"{w}.parameters.{name}", full=False)
        _goodness(c, sp, w)


def _influence(c: _Check, d: dict[str, Any], names: set[str]) -> None:
    """``influence``: one row per specimen (id text; ``delta_<p>_se`` and ``<p>_without``
    numbers or null for parameters of the model; the others' R² numbers or null;
    ``beyond_interval`` parameter names; ``influential``/``converged`` flags;
    ``robust_weight`` in [0, 1])."""
    for i, row in enumerate(c.items(d.get("influence", []), "influence")):
        w = f"influence[{i}]"
        row = c.mapping(row, w)
        c.text(row.get("specimen"), f"{w}.specimen")
        for k, v in row.items():
            if k.startswith("delta_") and k.endswith("_se") and k[6:-3] not in names:
                raise c.fail(f"{w}.{k}", f"names '{k[6:-3]}', not a parameter of the model")
            if (k.startswith("delta_") or k.endswith("_without")
                    or k in ("r2_rest", "r2_rest_without")):
                c.number(v, f"{w}.{k}", null=True)
        for j, n in enumerate(c.items(row.get("beyond_interval", []),
                                      f"{w}.beyond_interval")):
            if c.text(n, f"{w}.beyond_interval[{j}]") not in names:
                raise c.fail(f"{w}.beyond_interval[{j}]", f"names '{n}', not a parameter "
                             "of the model")
        for k in ("influential", "converged"):
            if k in row:
                c.flag(row[k], f"{w}.{k}")
        if "robust_weight" in row:
            c.number(row["robust_weight"], f"{w}.robust_weight", low=0.0, high=1.0)
        if "flagged" in row:
            c.text(row["flagged"], f"{w}.flagged")


def _robust(c: _Check, d: dict[str, Any], names: set[str]) -> None:
    """``robust``: the method (text), each specimen's weight in [0, 1], the down-weighted
    ones, the goodness of the full-weight curves and the least-squares fit it replaced
    (parameters and goodness)."""
    rb = c.mapping(d.get("robust", {}), "robust")
    if not rb:
        return
    c.text(rb.get("method"), "robust.method")
    for key in ("weights", "down_weighted"):
        for sid, v in c.mapping(rb.get(key, {}), f"robust.{key}").items():
            c.number(v, f"robust.{key}.{sid}", low=0.0, high=1.0)
    if "started_without" in rb:
        c.text(rb["started_without"], "robust.started_without")
    for k in ("iterations", "nfev"):
        if k in rb:
            c.whole(rb[k], f"robust.{k}")
    _goodness(c, c.mapping(rb.get("goodness_full_weight", {}), "robust.goodness_full_weight"),
              "robust.goodness_full_weight")
    ls = c.mapping(rb.get("least_squares"), "robust.least_squares")
    for name, p in c.mapping(ls.get("parameters"), "robust.least_squares.parameters").items():
        if name not in names:
            raise c.fail(f"robust.least_squares.parameters.{name}", "is not a parameter of "
                         "the model")
        _parameter(c, p, f"robust.least_squares.parameters.{name}", full=False)
    _goodness(c, c.mapping(ls.get("goodness", {}), "robust.least_squares.goodness"),
              "robust.least_squares.goodness")


def check_fit(d: Any, source: Path | str = "FIT.json") -> dict[str, Any]:
    """Check a parsed FIT.json field by field (module docstring); returns it unchanged.

    The sections are checked in file order, so the first bad field is the one named.

    Raises
    ------
    InputFileError
        The first field of the wrong type or out of range, named (``settings.max_strain``).
    """
    c = _Check(source)
    if not isinstance(d, dict):
        raise InputFileError(source, "is not a ligfit fit file (not a JSON object)", _FIX)
    _header(c, d, source)
    params = c.mapping(d.get("parameters"), "parameters")
    for name, p in params.items():
        _parameter(c, p, f"parameters.{name}")
    _correlation(c, d)
    _goodness(c, c.mapping(d.get("goodness", {}), "goodness"), "goodness")
    _curves(c, d)
    _settings(c, d.get("settings"))
    _run(c, d)
    _identifiability(c, d)
    _population(c, d.get("population", {}), set(params))
    _specimens(c, d)
    _model(c, d["model"], params)
    _influence(c, d, set(params))  # after the model: names checked against a known model
    _robust(c, d, set(params))
    return d


def _model(c: _Check, name: str, params: Mapping[str, Any]) -> None:
    """The model is registered and ``parameters`` holds each of its parameters, and only
    those, every value inside the parameter's domain."""
    try:
        mcls = get_model(name)
    except UnknownNameError as exc:
        raise InputFileError(c.source, str(exc), _FIX) from None
    table = {q.name: q for q in mcls.parameter_table}
    extra = set(params) - set(table)
    if extra:
        raise InputFileError(c.source, f"parameter(s) {', '.join(sorted(extra))} are not "
                             f"parameters of {mcls.name}", _FIX)
    for pname, q in table.items():
        where = f"parameters.{pname}"
        if pname not in params:
            raise InputFileError(c.source, f"{mcls.name} parameter '{pname}' is missing", _FIX,
                                 where)
        v = params[pname]["value"]
        if not q.lower <= v <= q.upper:
            raise InputFileError(c.source, f"{pname} = {v:g} is outside its domain "
                                 f"[{q.lower:g}, {q.upper:g}]", _FIX, where)


def parse_fit(raw: bytes, source: Path | str = "FIT.json") -> Any:
    """The JSON value of a FIT.json's bytes; refuses bad UTF-8, bad JSON, a whole number too
    long to convert and nesting too deep to parse (each an :class:`InputFileError`)."""
    try:
        return json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise InputFileError(source, "is not UTF-8 text", _FIX) from None
    except json.JSONDecodeError as exc:
        raise InputFileError(source, f"is not valid JSON ({exc.msg}, line {exc.lineno})",
                             _FIX) from None
    except RecursionError:
        raise InputFileError(source, "is nested too deep to be a FIT.json (lists or mappings "
                             "inside each other thousands of levels deep)", _FIX) from None
    except ValueError as exc:  # a whole number of more than sys.get_int_max_str_digits()
        raise InputFileError(source, f"holds a number ligfit cannot read ({exc})", _FIX) \
            from None


def read_fit_json(path: Path | str) -> dict[str, Any]:
    """Read and check a FIT.json: the parsed object, every field checked (:func:`check_fit`).

    :meth:`ligfit.fitting.FitResult.from_json` builds the result from it.

    Raises
    ------
    InputFileError
        What the path is if it is no regular file (FIFO, device, link loop), a file larger
        than :data:`MAX_FIT_MB`, bad JSON, or the first field that fails :func:`check_fit`.
    """
    p = Path(path)
    try:
        raw = guard.read_bytes(p, "FIT.json", max_mb=MAX_FIT_MB, setting=None)
    except InputFileError as exc:
        if "does not exist" in str(exc):
            raise InputFileError(p, "the fit file does not exist", "run 'ligfit fit' first") \
                from None
        raise
    return check_fit(parse_fit(raw, p), p)


def _clean(o: Any) -> Any:
    """JSON-ready: numpy scalars as Python numbers, a non-finite float as null."""
    if isinstance(o, dict):
        return {str(k): _clean(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_clean(v) for v in o]
    if isinstance(o, np.generic):
        o = o.item()
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return o


def fit_json_text(d: Mapping[str, Any], check: bool = True) -> str:
    """The FIT.json text of a fit's mapping (:meth:`ligfit.fitting.FitResult.to_dict`):
    indented JSON, ``null`` for a number that is not finite (JSON has no NaN).

    The mapping passes the reader's checks (:func:`check_fit`) first (``check=False``: a
    fragment, not a whole FIT.json): ligfit never writes a FIT.json it would refuse to read.

    Raises
    ------
    FitError
        The mapping holds a field the reader refuses (a bug in ligfit, said so).
    """
    clean = _clean(dict(d))
    try:
        if check:
            check_fit(clean, "the fit being written")
    except InputFileError as exc:
        raise FitError(f"ligfit would write a FIT.json its own reader refuses ({exc}); "
                       "nothing was written; this is a bug in ligfit, please report it") \
            from None
    return json.dumps(clean, indent=2, allow_nan=False)


def write_fit_json(d: Mapping[str, Any], path: Path | str) -> str:
    """Write :func:`fit_json_text` of ``d`` to ``path`` atomically; returns the text."""
    text = fit_json_text(d)
    atomic_write_text(path, text + "\n")
    return text


__all__ = ["FORMAT_VERSION", "MAX_FIT_MB", "check_fit", "fit_json_text", "parse_fit",
           "read_fit_json", "write_fit_json"]

"""The plain-text report of a fit (:meth:`ligfit.fitting.FitResult.report`), in the spirit
of lmfit's ``fit_report``: statistics, parameters with intervals, identifiability, the best
determined combinations, correlations, warnings and per-curve goodness.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ..core.formats import format_relative, interval_text, number_text
from ..fitting.population import per_specimen_table, population_report

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from ..fitting.record import FitRecord


def _fmt_ci(ci: list[float | None] | None) -> str:
    return interval_text(ci) if ci else "[–]"


def fit_report(result: FitRecord) -> str:
    """A plain-text fit report (parameters, intervals, identifiability, goodness, warnings)."""
    lines = [*_statistics(result), "[[Parameters]]  value ± stderr (relative) [95 % interval]"
             + _interval_legend(result),
             *(_parameter_line(name, p) for name, p in result.parameters.items()),
             *_identifiability(result), *_correlations(result)]
    if result.warnings:
        lines.append("[[Warnings]]")
        lines.extend(f"    {w}" for w in result.warnings)
    lines.append("[[Curves]]  (goodness on the samples used, export elongation frame)")
    lines.extend(_curve_line(c) for c in result.curves)
    lines.extend(robust_lines(result))
    lines.extend(influence_lines(result))
    if result.population or result.settings.per_specimen:
        lines.append(population_report(result) if result.population
                     else per_specimen_table(result))
    return "\n".join(lines)


def robust_lines(result: FitRecord) -> list[str]:
    """[[Robust fit]]: the specimens the specimen-level reweighting down-weighted, by how
    much, and the least-squares fit it replaced ([] when it changed nothing)."""
    rb = result.robust
    if not rb:
        return []
    full = rb.get("goodness_full_weight") or {}
    ls = rb.get("least_squares") or {}
    lines = ["[[Robust fit]]  (the result above; specimen-level reweighting, "
             "ligfit/docs/model.md)",
             "    down-weighted: " + ", ".join(f"{k} weight {v:.2f}" for k, v in
                                              (rb.get("down_weighted") or {}).items()),
             f"    R² of the full-weight curves {number_text(full.get('r2'), '.4f')} "
             f"(n {full.get('n', '?')}); least squares over all curves: R² "
             f"{number_text((ls.get('goodness') or {}).get('r2'), '.4f')}",
             "    least-squares parameters: " + ", ".join(
                 f"{k} {number_text(p.get('value'), '.4g')}" for k, p in
                 (ls.get("parameters") or {}).items())]
    return lines


def influence_lines(result: FitRecord) -> list[str]:
    """[[Influence]]: per specimen, the change of each free parameter (in standard errors of
    the least-squares fit) and of the other curves' R² when it is left out ([] when not
    computed)."""
    rows = result.influence
    if not rows:
        return []
    names = [k[len("delta_"):-len("_se")] for k in rows[0] if k.startswith("delta_")
             and k.endswith("_se") and k != "delta_r2_rest"]
    head = "    " + f"{'specimen':<14}" + "".join(f"{'d' + n + '/SE':>16}" for n in names) \
        + f"{'R² rest':>10}{'without':>10}{'weight':>8}"
    lines = ["[[Influence]]  (each specimen left out; least-squares fit; * influential)", head]
    for r in rows:
        mark = "*" if r.get("influential") else " "
        lines.append(f"  {mark} {str(r['specimen']):<14}"
                     + "".join(f"{number_text(r.get(f'delta_{n}_se'), '+.2f'):>16}" for n in names)
                     + f"{number_text(r.get('r2_rest'), '.4f'):>10}"
                     + f"{number_text(r.get('r2_rest_without'), '.4f'):>10}"
                     + f"{float(r.get('robust_weight', 1.0)):>8.2f}")
    return lines


def _interval_legend(result: FitRecord) -> str:
    """What the reported interval accounts for, when it is the cluster-robust one."""
    if any(getattr(p, "robust_ci95", None) for p in result.parameters.values()):
        return ("; the interval allows for specimens that differ and residuals correlated "
                "along a curve")
    return ""


def _statistics(result: FitRecord) -> list[str]:
    """[[Model]] and [[Fit statistics]]: data, samples, convergence, goodness."""
    s, g = result.settings, result.goodness
    return [f"[[Model]] {result.model.name}  ({result.model.reference})",
            "[[Fit statistics]]",
            f"    data: {'SYNTHETIC, ' if s.synthetic else ''}"
            f"{len(result.curves)} curves, {g.get('n', '?')} points, "
            f"max strain {s.max_strain}, mode {s.mode}, rate "
            f"{s.rate_definition}, origin {s.origin}",
            f"    samples used: {s.samples or 'as prepared'}",
            f"    converged: {result.success} ({result.message}); function evals {result.nfev}",
            f"    R² {g.get('r2', float('nan')):.4f}   RMSE "
            f"{g.get('rmse_N', float('nan')):.3g} N   NRMSE "
            f"{g.get('nrmse', float('nan')):.3g}   AIC {result.aic:.1f}   "
            f"BIC {result.bic:.1f}",
            *([f"    residuals: median lag-1 autocorrelation "
               f"{number_text(g['residual_lag1_median'], '.2f')} (each curve after its own "
               "fit)" + (f"; between-specimen variance {g['specimen_scatter_ratio']:.3g}x "
                         "what the noise implies" if g.get("specimen_scatter_ratio")
                         is not None else "")]
              if g.get("residual_lag1_median") is not None else [])]


def _parameter_line(name: str, p: Any) -> str:
    """One parameter: value ± stderr (relative) [interval] unit (method), bootstrap, bound."""
    if p.fixed:
        return f"    {name:<18} {p.value:.6g} {p.unit}  (fixed)"
    rel = abs(p.stderr / p.value) if p.value else float("nan")
    line = (f"    {name:<18} {p.value:.6g} ± {p.stderr:.3g} ({format_relative(rel)}) "
            f"{_fmt_ci(p.ci95)} {p.unit} ({p.ci_method}")
    line += f", {p.scale} scale)" if p.ci_method != "profile" else ")"
    if p.white_ci95:
        line += f"  white noise {_fmt_ci(p.white_ci95)} ({p.white_ci_method or 'asymptotic'})"
    if p.bootstrap_ci95:
        kind = (p.bootstrap_method or "percentile").split(" ")[0]
        line += f"  bootstrap {_fmt_ci(p.bootstrap_ci95)} ({kind})"
    if p.at_bound:
        line += f"  AT {p.at_bound.upper()} BOUND"
    return line


def _identifiability(result: FitRecord) -> list[str]:
    """[[Identifiability]] and [[Best determined]] (each only when there is one)."""
    lines = []
    ident = result.identifiability.get("statement")
    if ident:
        lines += ["[[Identifiability]]", f"    {ident}"]
    if result.combinations:
        lines.append("[[Best determined]]")
        lines += [f"    {c['expression']} = {c['value']:.6g} ± {number_text(c['stderr'], '.3g')} "
                  f"({format_relative(c['relative_stderr'])})"
                  for c in result.combinations]
    return lines


def _correlations(result: FitRecord) -> list[str]:
    """[[Correlations]]: each pair with |r| > 0.5, once."""
    lines = ["[[Correlations]] (|r| > 0.5)"]
    seen = set()
    for a, row in result.correlation.items():
        for b, r in row.items():
            if a != b and (b, a) not in seen and r is not None and abs(r) > 0.5:
                seen.add((a, b))
                lines.append(f"    C({a}, {b}) = {r:+.4f}")
    return lines


def _curve_line(c: dict[str, Any]) -> str:
    """One curve's goodness on the samples used, and its elongation origin."""
    org = c.get("origin_mm")
    o = "" if org is None else f"  origin {org:.3g} mm"
    if c.get("origin_stderr_mm") is not None:
        o += f" ± {c['origin_stderr_mm']:.2g}"
    if "residual_lag1" in c:
        o += (f"  lag-1 {number_text(c['residual_lag1'], '.2f')} (n_eff "
              f"{number_text(c.get('effective_n'), '.3g')})")
    return (f"    {c['specimen']:<14} rate {c['strain_rate_per_s']:<7g} "
            f"n {c.get('n', '?'):<5} R² {number_text(c.get('r2'), '.4f')}  RMSE "
            f"{number_text(c['rmse_N'], '.3g')} N  NRMSE {number_text(c['nrmse'], '.3g')}{o}")


__all__ = ["fit_report"]

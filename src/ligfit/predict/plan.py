"""Study planning (``ligfit plan``): specimens needed to detect a rate effect, by simulation.

From a population fit (``ligfit fit --population``: shared shape parameters, log-normal
per-specimen scale parameters), the force at one engineering strain E at each planned
nominal rate rᵢ is drawn for simulated specimens, and each simulated study is analysed with
the test ligfit itself uses on such a study at α (default 0.05):

- **independent design** (n specimens per rate, each tested once): the exact two-sided
  Mann–Whitney U (SPSS "Exact Sig.", :func:`ligfit.stats.mwu_exact_p`) for two rates,
  Kruskal–Wallis (χ²(k − 1)) for three or more;
- **repeated-measures design** (n specimens, each tested at every rate): the Wilcoxon
  signed-rank test (exact for n ≤ 50) for two rates, Friedman (exact p where the rank-sum
  table is small, else χ²) for three or more (:mod:`ligfit.stats.repeated`).

A simulated specimen's log scale parameters are drawn from the fit's between-specimen
normal (``population.log_mean``, ``population.log_covariance``; the fit's point estimates:
their own uncertainty is not propagated), the shape parameters are the fit's.  Its force at
strain E under constant crosshead speed at nominal rate r is A · P(ln(1 + E), r / (1 + E)).
Two optional sources of scatter the population fit does not hold: ``area_log_sd`` (SD of
log area between specimens) and ``within_log_sd`` (SD of the log force of one specimen
tested again at the same rate: test-retest scatter, which the repeated-measures design
depends on).  With neither, every specimen of a population with one shared shape shows the
same sign of rate effect and the repeated-measures answer is the smallest n at which its
test can reach α at all.

Power at n is the fraction of ``draws`` simulated studies with p < α; its Monte Carlo
error is √(power (1 − power) / draws).  The answer is the smallest n with power ≥ the
target, found by computing the power at n = 2, 3, … 20, then at doubling n, then by
bisection; every n computed is in the returned table.  Each n has its own random stream
(seeded by ``seed``, the design and n), so a result is reproducible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
import pandas as pd

from ..core.errors import LigfitError
from ..stats.distributions import chi2_sf, norm_sf
from ..stats.groups import mwu_exact_p
from ..stats.related import friedman_null_table, signed_rank_exact_p

LINEAR_SCAN = 20  # n = 2..LINEAR_SCAN computed one by one, then doubling and bisection
MAX_N = 500  # the largest n searched
CHUNK_VALUES = 4_000_000  # simulated values per batch of studies (memory)


@dataclass(frozen=True)
class Plan:
    """The answer of :func:`plan` (see the module docstring)."""

    rates_per_s: tuple[float, ...]
    strain: float
    alpha: float
    power: float
    draws: int
    seed: int
    area_mm2: float
    median_force_N: tuple[float, ...]
    independent_n_per_rate: int | None
    independent_power: float
    independent_test: str
    repeated_n: int | None
    repeated_power: float
    repeated_test: str
    table: pd.DataFrame
    notes: tuple[str, ...] = field(default=())

    @property
    def independent_total(self) -> int | None:
        n = self.independent_n_per_rate
        return None if n is None else n * len(self.rates_per_s)

    def mc_error(self, p: float) -> float:
        """Monte Carlo standard error of a power estimate ``p`` from :attr:`draws` studies."""
        return math.sqrt(max(p * (1 - p), 0.0) / self.draws)

    def summary(self) -> str:
        """The plan in one line (``ligfit plan --quiet``)."""
        def n_text(n: int | None, unit: str) -> str:
            return f"more than {MAX_N} {unit}" if n is None else f"{n} {unit}"
        return (f"plan: {n_text(self.independent_n_per_rate, 'specimens per rate')} "
                f"(independent) or {n_text(self.repeated_n, 'specimens in total')} "
                f"(repeated measures) for power {self.power:g} at alpha {self.alpha:g}")

    def text(self) -> str:
        """The report ``ligfit plan`` prints."""
        r = ", ".join(f"{x:g}" for x in self.rates_per_s)
        f = ", ".join(f"{x:.4g}" for x in self.median_force_N)
        lines = [f"Study plan: force at strain {self.strain:g} at rates {r} 1/s "
                 f"(median specimen, A = {self.area_mm2:g} mm²: {f} N)",
                 f"tests at alpha = {self.alpha:g}, target power {self.power:g}; "
                 f"{self.draws} simulated studies per n (seed {self.seed})"]

        def one(title: str, n: int | None, p: float, test: str, unit: str) -> str:
            if n is None:
                return f"{title}: more than {MAX_N} {unit} ({test}); the effect is too small"
            return (f"{title}: {n} {unit} ({test}): power {p:.3f} ± {self.mc_error(p):.3f} "
                    "(Monte Carlo standard error)")
        lines.append(one("independent design", self.independent_n_per_rate,
                         self.independent_power, self.independent_test, "specimens per rate")
                     + (f", {self.independent_total} specimens in total"
                        if self.independent_total else ""))
        lines.append(one("repeated-measures design", self.repeated_n, self.repeated_power,
                         self.repeated_test, "specimens in total, each at every rate"))
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)


def _force_basis(result: Any, rates: np.ndarray, strain: float) -> tuple[list[str], np.ndarray,
                                                                        np.ndarray]:
    """Per-unit scale-parameter stress terms g_j(r) (MPa per unit of parameter j) at the
    strain, with P = Σ s_j g_j checked at the fitted medians."""
    model = result.model
    pop = result.population
    scale = list(pop["scale_parameters"])
    if model.has_memory or not set(scale) <= set(type(model).linear_parameters):
        raise LigfitError(f"ligfit plan needs a model whose per-specimen scale parameters "
                          f"enter the stress linearly and without memory (devita-slaughter); "
                          f"{model.name} with {', '.join(scale)} is not supported yet")
    e = np.full(len(rates), math.log1p(strain))
    rate = rates / (1.0 + strain)  # log strain rate at strain E under constant crosshead
    g = model.stress_gradient(e, rate, None)
    basis = np.array([np.asarray(g[s], float) for s in scale])  # scale × rates
    med = np.array([model.values()[s] for s in scale])
    full = np.asarray(model.nominal_stress_MPa(e, rate), float)
    if not np.allclose(med @ basis, full, rtol=1e-9, atol=1e-12):
        raise LigfitError(f"{model.name}: its stress is not the sum of its scale parameters' "
                          "terms at this strain; ligfit plan cannot use it")
    return scale, basis, full


def _draw_scales(rng: np.random.Generator, shape: tuple[int, ...], mu: np.ndarray,
                 cov: np.ndarray, area_log_sd: float) -> np.ndarray:
    """Scale parameters of simulated specimens (shape + (scale,)), times their area factor."""
    s = np.exp(rng.multivariate_normal(mu, cov, size=shape, method="eigh"))
    if area_log_sd > 0:
        s *= np.exp(rng.normal(0.0, area_log_sd, size=shape))[..., None]
    return s


def _ranks(a: np.ndarray, axis: int) -> np.ndarray:
    """Ranks 1..m along an axis (continuous draws: no ties)."""
    return np.argsort(np.argsort(a, axis=axis), axis=axis) + 1.0


@lru_cache(maxsize=256)
def _mwu_table(n: int) -> np.ndarray:
    return np.array([mwu_exact_p(min(u, n * n - u), n, n) for u in range(n * n + 1)])


@lru_cache(maxsize=256)
def _wilcoxon_table(n: int) -> np.ndarray:
    top = n * (n + 1) // 2
    return np.array([signed_rank_exact_p(t, n) for t in range(top + 1)])


@lru_cache(maxsize=64)
def _friedman_table(n: int, k: int) -> tuple[np.ndarray, np.ndarray] | None:
    return friedman_null_table(n, k)


def independent_p(F: np.ndarray) -> np.ndarray:
    """p of each simulated independent study: F is draws × k rates × n specimens."""
    d, k, n = F.shape
    r = _ranks(F.reshape(d, k * n), axis=1).reshape(d, k, n)
    if k == 2:
        u = (r[:, 0].sum(axis=1) - n * (n + 1) / 2).astype(int)
        return _mwu_table(n)[u]
    N = k * n
    H = 12.0 / (N * (N + 1)) * (r.sum(axis=2) ** 2 / n).sum(axis=1) - 3.0 * (N + 1)
    return np.asarray(chi2_sf(H, k - 1), float)


def repeated_p(F: np.ndarray) -> np.ndarray:
    """p of each simulated repeated-measures study: F is draws × n specimens × k rates."""
    d, n, k = F.shape
    if k == 2:
        diff = F[:, :, 1] - F[:, :, 0]
        r = _ranks(np.abs(diff), axis=1)
        t = (r * (diff > 0)).sum(axis=1)
        if n <= 50:
            return _wilcoxon_table(n)[t.astype(int)]
        z = (t - n * (n + 1) / 4) / math.sqrt(n * (n + 1) * (2 * n + 1) / 24)
        return np.minimum(1.0, 2 * np.asarray(norm_sf(np.abs(z)), float))
    R = _ranks(F, axis=2).sum(axis=1)  # draws × k
    chi2 = 12.0 / (n * k * (k + 1)) * (R**2).sum(axis=1) - 3.0 * n * (k + 1)
    table = _friedman_table(n, k)
    if table is None:
        return np.asarray(chi2_sf(chi2, k - 1), float)
    vals, upper = table
    i = np.searchsorted(vals, np.round(chi2, 9) - 1e-7, side="left")
    return upper[np.minimum(i, len(upper) - 1)]


def simulated_power(basis: np.ndarray, mu: np.ndarray, cov: np.ndarray, *, design: str,
                    n: int, draws: int, seed: int = 0, alpha: float = 0.05,
                    within_log_sd: float = 0.0, area_log_sd: float = 0.0) -> float:
    """Fraction of ``draws`` simulated studies of one design and n with p < ``alpha``.

    Parameters
    ----------
    basis : ndarray
        Stress terms g_j(r) (scale parameters × rates): a specimen's force ∝ Σ s_j g_j(r).
    mu, cov : ndarray
        Mean and covariance of the specimens' log scale parameters.
    design : {"independent", "repeated"}
        n specimens per rate, each tested once; or n specimens, each at every rate.
    """
    k = basis.shape[1]
    d = {"independent": 0, "repeated": 1}[design]
    rng = np.random.default_rng([seed, d, n])
    chunk = max(1, CHUNK_VALUES // (k * n * basis.shape[0]))  # studies per batch (memory)
    hits = 0
    for start in range(0, draws, chunk):
        m = min(chunk, draws - start)
        if d == 0:  # k groups of n different specimens, group j at rate j
            sc = _draw_scales(rng, (m, k, n), mu, cov, area_log_sd)
            F = np.einsum("djis,sj->dji", sc, basis)  # studies × k × n
        else:
            sc = _draw_scales(rng, (m, n), mu, cov, area_log_sd)
            F = sc @ basis  # studies × n × k
        if within_log_sd > 0:
            F = F * np.exp(rng.normal(0.0, within_log_sd, size=F.shape))
        p = independent_p(F) if d == 0 else repeated_p(F)
        hits += int(np.count_nonzero(p < alpha))
    return hits / draws


def plan(result: Any, rates_per_s: Any, strain: float, *, power: float = 0.8,
         alpha: float = 0.05, draws: int = 2000, seed: int = 0, area_mm2: float | None = None,
         within_log_sd: float = 0.0, area_log_sd: float = 0.0) -> Plan:
    """Specimens needed per design (module docstring).

    Parameters
    ----------
    result : FitResult
        A population fit (``result.population`` set).
    rates_per_s : sequence of float
        Two or more nominal strain rates (1/s).
    strain : float
        Engineering strain (fraction) at which the force is compared.
    power, alpha : float
        Target power and significance level.
    draws : int
        Simulated studies per n.
    seed : int
        Random seed.
    area_mm2 : float, optional
        Area for the printed forces (default the fit's reference area; the rank tests do
        not depend on it).
    within_log_sd, area_log_sd : float
        Test-retest scatter of one specimen's log force, and between-specimen SD of log
        area (both 0 by default).
    """
    pop = getattr(result, "population", None) or {}
    if not pop:
        raise LigfitError("ligfit plan needs a population fit (per-specimen scatter): fit "
                          "with ligfit fit --population")
    rates = np.array(sorted({float(r) for r in rates_per_s}))
    if len(rates) < 2 or not (rates > 0).all():
        raise LigfitError("give two or more distinct positive rates, e.g. --rates 0.003,0.3")
    if not 0 < strain < 3:
        raise LigfitError(f"the strain must be a fraction in (0, 3); found {strain:g} (a "
                          "fraction, not %)")
    if not (0 < power < 1 and 0 < alpha < 0.5):
        raise LigfitError("power must be in (0, 1) and alpha in (0, 0.5)")
    if draws < 100:
        raise LigfitError("use 100 or more draws per n")
    if within_log_sd < 0 or area_log_sd < 0:
        raise LigfitError("the log-SDs must be zero or positive")
    scale, basis, med_stress = _force_basis(result, rates, strain)
    mu = np.array(pop["log_mean"], float)
    cov = np.array(pop["log_covariance"], float)
    A = float(area_mm2 if area_mm2 is not None else result.settings.reference_area_mm2)
    k = len(rates)
    rows: list[dict[str, Any]] = []

    def power_at(design: int, n: int) -> float:
        pw = simulated_power(basis, mu, cov, design=("independent", "repeated")[design], n=n,
                             draws=draws, seed=seed, alpha=alpha, within_log_sd=within_log_sd,
                             area_log_sd=area_log_sd)
        rows.append({"design": ("independent", "repeated")[design], "n": n, "power": pw,
                     "mc_error": math.sqrt(pw * (1 - pw) / draws),
                     "specimens": n * k if design == 0 else n})
        return pw

    def search(design: int, n0: int) -> tuple[int | None, float]:
        got: dict[int, float] = {}
        for n in range(n0, LINEAR_SCAN + 1):
            got[n] = power_at(design, n)
            if got[n] >= power:
                return n, got[n]
        lo, hi = LINEAR_SCAN, 2 * LINEAR_SCAN
        while hi <= MAX_N:
            got[hi] = power_at(design, hi)
            if got[hi] >= power:
                break
            lo, hi = hi, 2 * hi
        else:
            return None, got[lo]
        while hi - lo > 1:
            mid = (lo + hi) // 2
            got[mid] = power_at(design, mid)
            if got[mid] >= power:
                hi = mid
            else:
                lo = mid
        return hi, got[hi]

    n_ind, p_ind = search(0, 2)
    n_rep, p_rep = search(1, 2)
    notes = ["between-specimen scatter: the population fit's log-normal "
             f"{', '.join(scale)} (point estimates; their own uncertainty is not in the plan)"]
    if within_log_sd == 0:
        notes.append("no test-retest scatter given (--within-log-sd): the repeated-measures "
                     "answer assumes a specimen's rate effect is measured without error, "
                     "which makes it the smallest n the test can reach significance with "
                     "whenever every specimen's force rises with rate")
    if area_log_sd == 0:
        notes.append("no scatter of area between specimens (--area-log-sd): the force "
                     "varies between specimens only by the fitted scale parameters")
    ind_test = ("Mann-Whitney U, exact, two-sided" if k == 2
                else f"Kruskal-Wallis, chi2({k - 1})")
    rep_test = ("Wilcoxon signed-rank, exact, two-sided" if k == 2
                else "Friedman, exact where enumerable")
    table = pd.DataFrame(rows).sort_values(["design", "n"]).reset_index(drop=True)
    return Plan(rates_per_s=tuple(rates.tolist()), strain=float(strain), alpha=alpha,
                power=power, draws=draws, seed=seed, area_mm2=A,
                median_force_N=tuple((A * med_stress).tolist()),
                independent_n_per_rate=n_ind, independent_power=p_ind,
                independent_test=ind_test, repeated_n=n_rep, repeated_power=p_rep,
                repeated_test=rep_test, table=table, notes=tuple(notes))

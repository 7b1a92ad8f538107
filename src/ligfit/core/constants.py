"""Named defaults shared by the pipeline, the CLI and the outputs (imports only ligfit.core.errors).

See ``ligfit/docs/model.md`` for where each value comes from.
"""

from __future__ import annotations

from collections.abc import Sequence

from .errors import LigfitError, shown

#: Engineering-strain cut-off ΔL/L0 of every fit and prediction, as in the reference study
#: (Marieswaran et al. 2021 fitted up to 30 % strain). A fraction, never percent.
DEFAULT_MAX_STRAIN = 0.3

#: Fewest specimen resamples of a bootstrap 95 % interval (fewer: refused).
MIN_BOOTSTRAP = 20
#: specimen resamples of ``--bootstrap`` without a number: the ends of a 95 % interval then
#: move by about 4 % of its half-width between seeds (a quantile's Monte Carlo SE at 2.5 %
#: is 2.67/√B standard deviations of a normal estimate; Efron & Tibshirani 1993, §19)
DEFAULT_BOOTSTRAP = 1000

#: Resting length (mm) the reference study used for its average-curve ("paper" mode) fit.
PAPER_LENGTH_MM = 30.0


#: The largest engineering-strain cut-off accepted (10 = 1 000 %: elastomers and skin go
#: beyond 100 %); above it a value is taken for a percent and refused with the fraction.
MAX_STRAIN_LIMIT = 10.0


def check_max_strain(value: float, where: str = "--max-strain") -> float:
    """``value`` as a float if it is a usable strain cut-off, else a :class:`LigfitError`.

    Parameters
    ----------
    value : float
        Engineering-strain cut-off ΔL/L0 (dimensionless fraction).
    where : str
        Name of the option or field, used in the message (empty: the value alone).

    Returns
    -------
    float
        The validated cut-off, 0 < value ≤ :data:`MAX_STRAIN_LIMIT`.
    """
    loc = f"{where} = {value}" if where else f"{value}"
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise LigfitError(f"{loc} is not a number; give a strain fraction such as 0.3") \
            from None
    if not v > 0 or v != v:
        raise LigfitError(f"{loc} is not positive; give a strain fraction such as 0.3")
    if v > MAX_STRAIN_LIMIT:
        raise LigfitError(f"{loc} is above {MAX_STRAIN_LIMIT:g}: strain is a fraction "
                          f"(0.3 = 30 %); up to {MAX_STRAIN_LIMIT:g} (1.5 = 150 %) is "
                          f"accepted; give {v / 100:g} for {value} %")
    return v


#: physical ranges of a specimen's geometry: up to 1 m² and 10 m (1e308 mm² would give
#: infinite forces); FIT.json's reference geometry and every --area-mm2 / --length-mm
MAX_AREA_MM2 = 1e6
MAX_LENGTH_MM = 1e4

#: The registered model names (for the command line's help, which must not import the
#: models: start-up time); tests/test_startup.py checks it equals ligfit.models.REGISTRY.
MODEL_NAMES = ("blankevoort", "devita-slaughter", "exponential", "qlv", "qlv-fung")

#: The ways ``ligfit fit`` fits a study, each with the options that select it: one
#: parameter set to every specimen's curve, to the rate-average curves (paper), with
#: per-specimen scale parameters and their spread (population), or also each specimen on its
#: own (per-specimen).  tests/test_contract_matrix.py runs every registered model in every
#: mode through every consumer of its FIT.json: a mode added here joins it.
FIT_MODES: dict[str, tuple[str, ...]] = {"specimen": (), "paper": ("--mode", "paper"),
                                         "population": ("--population",),
                                         "per-specimen": ("--per-specimen",)}

#: The models ``analyze`` compares in every report (ligfit/docs/model.md), in the order of the
#: comparison table; qlv-fung is slower: fit it on request.  The one list of them.
COMPARED_MODELS = ("devita-slaughter", "qlv", "blankevoort", "exponential")

#: Figure file formats ligfit can write; PNG is the default (and the one the report embeds).
FIGURE_FORMATS = ("png", "svg", "pdf")
DEFAULT_FIGURE_FORMATS = ("png",)


def figure_formats(value: str | Sequence[str] | None, where: str = "--figures") -> tuple[str, ...]:
    """Figure formats from ``"png,svg"`` or ``["png", "svg"]``, checked, in a fixed order.

    Raises
    ------
    LigfitError
        An unknown or empty format list (names ``where`` and the formats allowed).
    """
    if value is None:
        return DEFAULT_FIGURE_FORMATS
    if not isinstance(value, str | list | tuple):
        raise LigfitError(f"{where}: give the figure formats as a list such as png,svg; "
                          f"found {shown(value)}")
    items = value.split(",") if isinstance(value, str) else list(value)
    names = [str(x).strip().lower().lstrip(".") for x in items]
    bad = [n for n in names if n not in FIGURE_FORMATS]
    if bad or not any(names):
        named = list(dict.fromkeys(bad or items))  # each once, clipped
        raise LigfitError(f"{where}: unknown figure format(s) "
                          f"{', '.join(shown(n) for n in named[:8])}"
                          f"{f' and {len(named) - 8} more' if len(named) > 8 else ''}"
                          f"; use a comma-separated list of {', '.join(FIGURE_FORMATS)} "
                          "(e.g. png,svg)")
    return tuple(f for f in FIGURE_FORMATS if f in names)

"""Named defaults shared by the pipeline, the CLI and the outputs (imports only ligfit.errors).

See ``docs/model.md`` for where each value comes from.
"""

from __future__ import annotations

from .errors import LigfitError

#: Engineering-strain cut-off ΔL/L0 of every fit and prediction, as in the reference study
#: (Marieswaran et al. 2021 fitted up to 30 % strain). A fraction, never percent.
DEFAULT_MAX_STRAIN = 0.3

#: Resting length (mm) the reference study used for its average-curve ("paper" mode) fit.
PAPER_LENGTH_MM = 30.0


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
        The validated cut-off, 0 < value ≤ 1.
    """
    loc = f"{where} = {value}" if where else f"{value}"
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise LigfitError(f"{loc} is not a number; give a strain fraction such as 0.3") \
            from None
    if not v > 0 or v != v:
        raise LigfitError(f"{loc} is not positive; give a strain fraction such as 0.3")
    if v > 1:
        raise LigfitError(f"{loc} is above 1: strain is a fraction (0.3 = 30 %); "
                          f"give {v / 100:g} for {value} %")
    return v

"""ligfit: tensile properties, SPSS-identical group statistics and rate-dependent fits for
ligaments and tendons.

Public names are imported on first use (PEP 562 module ``__getattr__``) — lazy: start-up
time — so ``import ligfit`` and ``ligfit --version`` / ``--help`` load no numerical
library.  ``from ligfit import fit`` and ``ligfit.DeVitaSlaughter`` work as usual.
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

from .errors import LigfitError

# Public name -> module that defines it (relative to this package).  To add a public name,
# add it here and to __all__; a plain top-level import would load numpy at start-up.
_LAZY: dict[str, str] = {
    "FitResult": ".fitting", "average_curves": ".fitting", "fit": ".fitting",
    "Curve": ".io", "Specimen": ".io", "Study": ".io", "load_study": ".io",
    "read_curve": ".io",
    "QLV": ".models", "Blankevoort": ".models", "DeVitaSlaughter": ".models",
    "Exponential": ".models", "QLVFung": ".models", "get_model": ".models",
    "AnalysisSettings": ".properties", "CurveAnalysis": ".properties",
    "analyze_curve": ".properties", "properties_table": ".properties",
    "ConstantCrosshead": ".simulate", "ConstantLogRate": ".simulate",
    "LandingPulse": ".simulate", "Measured": ".simulate", "Simulation": ".simulate",
    "simulate": ".simulate",
    "single_blas_thread": ".threads",
}

if TYPE_CHECKING:  # for type checkers and IDEs: the same names, eagerly
    from .fitting import FitResult, average_curves, fit
    from .io import Curve, Specimen, Study, load_study, read_curve
    from .models import QLV, Blankevoort, DeVitaSlaughter, Exponential, QLVFung, get_model
    from .properties import AnalysisSettings, CurveAnalysis, analyze_curve, properties_table
    from .simulate import (
        ConstantCrosshead,
        ConstantLogRate,
        LandingPulse,
        Measured,
        Simulation,
        simulate,
    )
    from .threads import single_blas_thread


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'ligfit' has no attribute '{name}'")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


class _Package(types.ModuleType):
    """``ligfit.simulate`` is the function (as in 0.1.0), not the submodule of that name.

    Importing the submodule ``ligfit.simulate`` makes Python bind it as an attribute of the
    package; this property keeps the public function in that place (the submodule stays in
    ``sys.modules`` for ``from ligfit.simulate import ...``).
    """

    @property
    def simulate(self) -> Any:
        return importlib.import_module(".simulate", __name__).simulate

    @simulate.setter
    def simulate(self, value: Any) -> None:  # the import system binding the submodule
        pass


sys.modules[__name__].__class__ = _Package


__all__ = ["QLV", "AnalysisSettings", "Blankevoort", "ConstantCrosshead", "ConstantLogRate",
           "Curve", "CurveAnalysis", "DeVitaSlaughter", "Exponential", "FitResult",
           "LandingPulse", "LigfitError", "Measured", "QLVFung", "Simulation", "Specimen", "Study",
           "__version__", "analyze_curve", "average_curves", "fit", "get_model", "load_study",
           "properties_table", "read_curve", "simulate", "single_blas_thread"]

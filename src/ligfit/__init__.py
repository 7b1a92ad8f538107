"""ligfit: tensile properties, SPSS-identical group statistics and rate-dependent fits for
ligaments and tendons.

The public names below are imported on first use (PEP 562), not when ``ligfit`` is imported:
the command line then starts, and refuses bad arguments such as an ``--out`` that is a file,
without loading pandas, scipy's optimisers or matplotlib. ``from ligfit import fit`` and
``ligfit.fit`` work as usual; ``ligfit --version`` and ``--help`` load no numerical library
(tests/test_startup.py).
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING, Any

from ._version import __version__
from .core.errors import LigfitError

_PUBLIC = {
    ".fitting": ("FitResult", "average_curves", "fit"),
    ".io": ("Curve", "Specimen", "Study", "load_study", "read_curve"),
    ".models": ("QLV", "Blankevoort", "DeVitaSlaughter", "Exponential", "QLVFung", "get_model"),
    ".properties": ("AnalysisSettings", "CurveAnalysis", "analyze_curve", "properties_table"),
    ".models.loading": ("ConstantCrosshead", "ConstantLogRate", "LandingPulse", "Measured",
                  "Simulation", "simulate"),
    ".core.threads": ("single_blas_thread",),
}
_WHERE = {name: module for module, names in _PUBLIC.items() for name in names}

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs only
    from .core.threads import single_blas_thread
    from .fitting import FitResult, average_curves, fit
    from .io import Curve, Specimen, Study, load_study, read_curve
    from .models import QLV, Blankevoort, DeVitaSlaughter, Exponential, QLVFung, get_model
    from .models.loading import (
        ConstantCrosshead,
        ConstantLogRate,
        LandingPulse,
        Measured,
        Simulation,
        simulate,
    )
    from .properties import AnalysisSettings, CurveAnalysis, analyze_curve, properties_table


#: subpackages reachable as attributes of ``ligfit`` (imported on first use)
_SUBPACKAGES = frozenset({"datasets", "export", "fitting", "io", "models", "output"})


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        if name in _SUBPACKAGES:  # ligfit.fitting etc. without importing them first
            sub = importlib.import_module(f".{name}", __name__)
            globals()[name] = sub
            return sub
        raise AttributeError(f"module 'ligfit' has no attribute '{name}'")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_WHERE))


class _Package(types.ModuleType):
    """Keeps a public function whose name is also a submodule's (``ligfit.models.loading``): the
    import system's ``setattr(ligfit, "simulate", <module>)`` is ignored, as the eager
    ``from .simulate import simulate`` used to overwrite it."""

    def __setattr__(self, name: str, value: Any) -> None:
        if name in _WHERE and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


__all__ = ["QLV", "AnalysisSettings", "Blankevoort", "ConstantCrosshead", "ConstantLogRate",
           "Curve", "CurveAnalysis", "DeVitaSlaughter", "Exponential", "FitResult",
           "LandingPulse", "LigfitError", "Measured", "QLVFung", "Simulation", "Specimen", "Study",
           "__version__", "analyze_curve", "average_curves", "fit", "get_model", "load_study",
           "properties_table", "read_curve", "simulate", "single_blas_thread"]

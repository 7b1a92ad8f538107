"""What the population and validation functions need of a fit result (a structural type).

:class:`~ligfit.fitting.result.FitResult` satisfies :class:`FitRecord`; the functions of
:mod:`.population` and :mod:`.independent` take a ``FitRecord``, so they import nothing of
:mod:`.result` (not even for type checking) and :mod:`.result` may import them: the import
graph has no circle.
"""

from __future__ import annotations

from typing import Any, Protocol

from ..models.base import Model
from ..models.loading import Simulation
from .conditions import FitConditions


class FitRecord(Protocol):
    """The fields and prediction methods of a fit result that other fitting modules read."""

    @property
    def model(self) -> Model: ...

    @property
    def settings(self) -> FitConditions: ...

    @property
    def curves(self) -> list[dict[str, Any]]: ...

    @property
    def warnings(self) -> list[str]: ...

    @property
    def population(self) -> dict[str, Any]: ...

    @property
    def specimens(self) -> list[dict[str, Any]]: ...

    @property
    def identifiability(self) -> dict[str, Any]: ...

    @property
    def parameters(self) -> dict[str, Any]: ...

    @property
    def goodness(self) -> dict[str, float]: ...

    @property
    def correlation(self) -> dict[str, dict[str, float]]: ...

    @property
    def combinations(self) -> list[dict[str, Any]]: ...

    @property
    def success(self) -> bool: ...

    @property
    def message(self) -> str: ...

    @property
    def nfev(self) -> int: ...

    @property
    def aic(self) -> float: ...

    @property
    def bic(self) -> float: ...

    def extrapolation(self, strain_rate_per_s: float | None = None,
                      max_strain: float | None = None) -> list[str]: ...

    def loading(self, strain_rate_per_s: float | None, max_strain: float, *,
                area_mm2: float | None = None, length_mm: float | None = None,
                protocol: Any = None, n: int = 301, what: str = "predict"
                ) -> tuple[float, float, Any]: ...

    def predict(self, strain_rate_per_s: float | None = None, max_strain: float = ..., *,
                area_mm2: float | None = None, length_mm: float | None = None,
                protocol: Any = None, n: int = 301) -> Simulation: ...

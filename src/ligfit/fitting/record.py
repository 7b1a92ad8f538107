"""What the population and validation functions need of a fit result (a structural type).

:class:`~ligfit.fitting.result.FitResult` satisfies :class:`FitRecord`; the functions of
:mod:`.population` and :mod:`.independent` take a ``FitRecord``, so they import nothing of
:mod:`.result` (not even for type checking) and :mod:`.result` may import them: the import
graph has no circle.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from ..models.base import Model
    from .conditions import FitConditions


class FitRecord(Protocol):
    """The fields of a fit result that the stages after fitting read."""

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
    def influence(self) -> list[dict[str, Any]]: ...

    @property
    def robust(self) -> dict[str, Any]: ...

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

"""ligfit.models.check_model: every registered model keeps the contract, and the check
catches a model that breaks it (each broken model below differs from a good one in one
way, so each check is shown able to fail)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from ligfit.core.constants import COMPARED_MODELS, MODEL_NAMES
from ligfit.models import (
    REGISTRY,
    Exponential,
    Model,
    ModelContractError,
    Parameter,
    check_model,
)


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_every_registered_model_keeps_the_contract(name):
    check_model(REGISTRY[name])


def test_the_model_lists_name_registered_models():
    assert sorted(MODEL_NAMES) == sorted(REGISTRY)
    assert set(COMPARED_MODELS) <= set(REGISTRY) and len(set(COMPARED_MODELS)) == len(
        COMPARED_MODELS)


@dataclass(frozen=True)
class Toy(Exponential):
    """SYNTHETIC test model: the exponential law under another name (a good model)."""

    name = "toy-exponential"


@dataclass(frozen=True)
class StressedAtRest(Exponential):
    name = "toy-stressed"

    def nominal_stress_MPa(self, log_strain: Any, log_strain_rate_per_s: Any) -> np.ndarray:
        return super().nominal_stress_MPa(log_strain, log_strain_rate_per_s) + 0.1


@dataclass(frozen=True)
class Softening(Exponential):
    name = "toy-softening"

    def nominal_stress_MPa(self, log_strain: Any, log_strain_rate_per_s: Any) -> np.ndarray:
        e = np.asarray(log_strain, float)
        return self.A_MPa * e * np.exp(-40.0 * e)  # peaks at 2.5 % strain, then falls


@dataclass(frozen=True)
class WrongGradient(Exponential):
    name = "toy-gradient"

    def stress_gradient(self, log_strain: Any, log_strain_rate_per_s: Any, time_s: Any = None,
                        *, wrt: Any = None, search: bool = False) -> dict[str, np.ndarray]:
        g = Exponential.stress_gradient(self, log_strain, log_strain_rate_per_s, time_s)
        return {k: 1.01 * v for k, v in g.items()}  # 1 % off


@dataclass(frozen=True)
class BadUnitName(Model):
    """A stress scale in MPa named without its unit."""

    name = "toy-units"
    parameter_table = (Parameter("A", "MPa", 2.0, 1e-6, 1e5, "stress scale"),
                       Parameter("B", "", 10.0, 1e-3, 200.0, "exponent"))
    A: float = 2.0
    B: float = 10.0

    def nominal_stress_MPa(self, log_strain: Any, log_strain_rate_per_s: Any) -> np.ndarray:
        return self.A * np.expm1(self.B * np.asarray(log_strain, float))


@dataclass(frozen=True)
class FalseLinear(Exponential):
    name = "toy-linear"
    linear_parameters = ("A_MPa", "B")  # B enters the exponent: not linear


@pytest.mark.parametrize(("cls", "check"), [
    (StressedAtRest, "resting length"), (Softening, "loading"),
    (WrongGradient, "stress_gradient"), (FalseLinear, "linear_parameters"),
])
def test_check_model_names_the_broken_check(cls, check):
    check_model(Toy, registered=False)  # the same law, unbroken, passes
    with pytest.raises(ModelContractError, match=f"{cls.name}: {check}:"):
        check_model(cls, registered=False)


def test_check_model_refuses_a_unit_free_name_and_an_unregistered_model():
    with pytest.raises(ModelContractError, match="unit names"):
        check_model(BadUnitName, registered=False)
    with pytest.raises(ModelContractError, match="registry"):
        check_model(Toy)

"""Constitutive models, registered by name (see :func:`get_model`)."""

from .base import REGISTRY, Model, Parameter, get_model, register
from .blankevoort import Blankevoort
from .check import ModelContractError, check_model
from .devita import DeVitaSlaughter
from .exponential import Exponential
from .qlv import QLV, QLVFung, prony_convolution

__all__ = ["QLV", "QLVFung", "REGISTRY", "Blankevoort", "DeVitaSlaughter", "Exponential", "Model",
           "ModelContractError", "Parameter", "check_model", "get_model", "prony_convolution",
           "register"]

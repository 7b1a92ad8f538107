"""Constitutive models, registered by name (see :func:`get_model`)."""

from .base import REGISTRY, Model, Parameter, get_model, register
from .blankevoort import Blankevoort
from .devita import DeVitaSlaughter
from .exponential import Exponential
from .qlv import QLV, QLVFung, prony_convolution

__all__ = ["QLV", "QLVFung", "REGISTRY", "Blankevoort", "DeVitaSlaughter", "Exponential", "Model",
           "Parameter", "get_model", "prony_convolution", "register"]

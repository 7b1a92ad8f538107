"""Bundled data sets: the SYNTHETIC demo study and the ACL literature table."""

from .demo import demo_study_path
from .literature import load_literature

__all__ = ["demo_study_path", "load_literature"]

"""Exceptions raised by ligfit.

Every error a user can cause derives from :class:`LigfitError` (itself a
``ValueError``), and its message says what must hold, what was found and how to
fix it.  The command line turns these into one line on stderr and exit code 2.
"""

from __future__ import annotations


class LigfitError(ValueError):
    """Base class of all ligfit errors caused by input or settings."""


class InputFileError(LigfitError):
    """A curve file or specimen sheet cannot be read or is not what it must be."""

    def __init__(self, path: object, problem: str, fix: str, where: str | None = None):
        self.path = str(path)
        self.where = where
        loc = f"{self.path}" + (f", {where}" if where else "")
        super().__init__(f"{loc}: {problem}; {fix}")


class UnitError(LigfitError):
    """A unit string is not one ligfit knows."""


class UnknownNameError(LigfitError, KeyError):
    """A model, reader or protocol name is not registered."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class FitError(LigfitError):
    """A fit cannot be set up with the given data or settings."""


class AnalysisError(LigfitError):
    """A curve has too little usable data for the requested analysis."""


class BandWarning(UserWarning):
    """A population band that rests on a spread the fitted specimens do not determine."""


class ExtrapolationWarning(UserWarning):
    """A prediction outside the fitted rates (factor > 2) or strains (ligfit/docs/model.md, "Fitting
    and prediction")."""

"""Exceptions raised by ligfit.

Every error a user can cause derives from :class:`LigfitError` (itself a
``ValueError``), and its message says what must hold, what was found and how to
fix it.  The command line turns these into one line on stderr and exit code 2.
"""

from __future__ import annotations

import reprlib


class _Shown(reprlib.Repr):
    def repr_dict(self, x: dict[object, object], level: int) -> str:
        """A table in its own order (``reprlib`` sorts the keys)."""
        if not x:
            return "{}"
        if level <= 0:
            return "{...}"
        items = [f"{self.repr1(k, level - 1)}: {self.repr1(v, level - 1)}"
                 for k, v in list(x.items())[:self.maxdict]]
        return "{" + ", ".join(items) + (", ...}" if len(x) > self.maxdict else "}")


#: how a message shows a value it quotes: short values as ``repr`` shows them; a long list,
#: table or text clipped with ``...`` and nesting shown to three levels, so that a value of
#: 10 000 items or 500 levels (a hostile manifest) gives a message of one readable line
_SHOWN = _Shown()
_SHOWN.maxlevel, _SHOWN.maxlist, _SHOWN.maxtuple, _SHOWN.maxdict = 3, 8, 8, 6
_SHOWN.maxset = _SHOWN.maxfrozenset = 8
_SHOWN.maxstring, _SHOWN.maxother, _SHOWN.maxlong = 80, 80, 40


def shown(value: object) -> str:
    """``repr(value)`` for a message, clipped (at most about 200 characters; ``...`` where
    items or characters are left out)."""
    return _SHOWN.repr(value)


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

"""Plain-text reports of a fit: ``text`` (the fit report)."""

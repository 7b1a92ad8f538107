"""Prediction from a fitted model: ``prediction`` (force–elongation at a rate or a loading
history, extrapolation warnings), ``forecast`` (a fit result's predictions), ``band``
(population prediction bands), ``plan`` (specimens needed for a rate effect).
"""

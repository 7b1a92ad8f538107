"""What every stage may import: settings, errors, constants, number formats, text
neutralising, BLAS threads, progress, the worker pool and the list of lazy imports.

Nothing is imported here: ``ligfit.core.errors`` and ``ligfit.core.settings`` load without
numpy (command-line start-up, tests/test_startup.py).
"""

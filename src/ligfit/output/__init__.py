"""Rendering of computed results: figures, tables, the HTML report, the results workbook and
the writer that puts a whole output set into a folder.

Data flows one way: :mod:`ligfit.pipeline` computes, this package renders and writes, and
:mod:`ligfit.cli` calls both. Nothing here is imported by the computing modules.
"""

"""Rendering: the figures, the machine drawing, the lift chart's table and picture, the
report and the explorer.

This layer reads the results of the computing modules and writes pictures and pages; no
computing module imports it. matplotlib and plotly are imported here, never below.
Static assets (the explorer's JavaScript, the pages' style sheets) live in ``static/`` and
are read with :mod:`importlib.resources`.
"""

"""The package version (one place; :mod:`railspectrum` and the summary read it)."""

__version__ = "0.1.0"

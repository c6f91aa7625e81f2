"""The pages' static assets: style sheets and the explorer's script, from ``static/``.

The files are package data (``render/static/*`` in ``pyproject.toml``), read with
:mod:`importlib.resources`, so they are found in a source tree, an installed wheel or a
zip alike, and read once per process.
"""

from __future__ import annotations

from functools import lru_cache
from importlib.resources import files

__all__ = ["STATIC_FILES", "static_text"]

#: The files of ``render/static/``.
STATIC_FILES = ("explorer.css", "explorer.js", "report.css")


@lru_cache(maxsize=len(STATIC_FILES))
def static_text(name: str) -> str:
    """The text of the static file ``name`` (one of :data:`STATIC_FILES`).

    Parameters
    ----------
    name
        The file's name in ``render/static/``, e.g. ``"explorer.js"``.

    Returns
    -------
    str
        Its text, decoded as UTF-8, exactly as in the file (newlines ``\\n``).

    Raises
    ------
    ValueError
        If ``name`` is not one of :data:`STATIC_FILES`.
    """
    if name not in STATIC_FILES:
        raise ValueError(f"no static file {name!r} (there are {', '.join(STATIC_FILES)})")
    return (files("railspectrum.render") / "static" / name).read_text(encoding="utf-8")

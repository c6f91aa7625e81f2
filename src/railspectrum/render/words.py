"""How a duty is said, in the words the report, the chart and the terminal share.

A light module (the standard library and :mod:`railspectrum.readable` only), so that the
command line can use it without loading what the rest of :mod:`railspectrum.render` needs
(matplotlib, pyarrow).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from railspectrum.readable import num

if TYPE_CHECKING:
    from railspectrum.machine import Duty

__all__ = ["factor_words"]


def factor_words(duty: Duty | Mapping[str, Any]) -> str:
    """A duty's factors in words: ``"k_s 1.333, k_1 1.111, k_h 1.149, least wheel load 10
    kN"`` (k_1 and the least wheel load where the duty has them).

    Parameters
    ----------
    duty
        A :class:`railspectrum.machine.Duty`, or its entry in ``summary.json``
        (``settings.duty``: the same keys).

    Returns
    -------
    str
        k_s, k_1 and k_h to four significant digits, the least wheel load in kN.
    """
    def get(key: str) -> Any:
        return duty[key] if isinstance(duty, Mapping) else getattr(duty, key)

    parts = [f"k_s {get('stability_factor'):.4g}"]
    if get("wheel_lift_factor") is not None:
        parts.append(f"k_1 {get('wheel_lift_factor'):.4g}")
    parts.append(f"k_h {get('hydraulic_factor'):.4g}")
    if get("min_wheel_load_kN") is not None:
        parts.append(f"least wheel load {num(get('min_wheel_load_kN'))} kN")
    return ", ".join(parts)

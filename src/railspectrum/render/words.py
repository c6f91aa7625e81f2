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

__all__ = ["factor_words", "load_case_words"]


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
    parts.extend(load_case_words(duty))
    return ", ".join(parts)


def load_case_words(duty: Duty | Mapping[str, Any]) -> list[str]:
    """The duty's load case in words (docs/model.md "Load cases"), one phrase per force it
    has: ``["φ_h 1.1", "wind 15 m/s (the worst direction)", "slew 2 rpm, 10 °/s²",
    "braking 0.5 m/s²"]``; empty for a static duty (or a ``summary.json`` entry without
    the keys)."""
    def get(key: str, default: Any) -> Any:
        if isinstance(duty, Mapping):
            return duty.get(key, default)
        return getattr(duty, key, default)

    parts = []
    if get("hoist_factor", 1.0) != 1.0:
        parts.append(f"φ_h {get('hoist_factor', 1.0):.4g}")
    if get("wind_speed_m_s", 0.0) > 0.0:
        way = get("wind_direction_deg", None)
        parts.append(f"wind {num(get('wind_speed_m_s', 0.0))} m/s "
                     + ("(the worst direction)" if way is None else f"toward {num(way)}°"))
    speed, accel = get("slew_speed_rpm", 0.0), get("slew_acceleration_deg_s2", 0.0)
    if speed > 0.0 or accel > 0.0:
        parts.append(f"slew {num(speed)} rpm, {num(accel)} °/s²")
    if get("travel_deceleration_m_s2", 0.0) > 0.0:
        parts.append(f"braking {num(get('travel_deceleration_m_s2', 0.0))} m/s²")
    return parts

"""The unit a name promises (docs/conventions.md: units go in names): ``radius_mm`` → mm,
``stiffness_n_per_mm`` → N/mm, ``h_w_per_m2k`` → W/(m²·K).

One parser serves the config reference (its unit column) and the artifact reader (a dataset's ``unit``
attribute must say what its name promises). A name is ``<stem>_<unit>`` or ``<stem>_<unit>_per_<unit>``, where
each unit is one token of :data:`TOKENS`; ``<stem>_per_<unit>`` (no numerator) reads 1/<unit>.
"""

from __future__ import annotations

TOKENS = {
    "nmm": "N·mm", "ns": "N·s", "mpa": "MPa", "mm": "mm", "mm2": "mm²", "mm3": "mm³", "m2k": "m²·K",
    "mps2": "m/s²", "rad": "rad", "deg": "deg", "kg": "kg", "px": "px", "dn": "DN", "a": "A", "t": "T", "n": "N",
    "s": "s", "w": "W", "k": "K", "c": "°C", "j": "J", "hz": "Hz",
}


def _token(name: str) -> str:
    """The unit of the last ``_token`` of ``name`` ('' if it names none)."""
    head, sep, tail = name.rpartition("_")
    return TOKENS.get(tail, "") if sep and head else ""


def unit_of(name: str) -> str:
    """The unit ``name`` (a config field, or a dataset path's last part) carries, or '' if none."""
    base = name.rsplit("/", 1)[-1]
    head, sep, den = base.rpartition("_per_")
    if not sep:
        return _token(base)
    d = TOKENS.get(den)
    if d is None or not head:
        return ""
    return f"{_token(head) or '1'}/" + (f"({d})" if "·" in d else d)

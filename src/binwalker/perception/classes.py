"""Detector classes and how the simulator's litter types map onto them."""

from __future__ import annotations

DETECTOR_CLASSES: tuple[str, ...] = ("bottle", "crushed_bottle", "can", "cup")

LITTER_TO_CLASS: dict[str, str] = {
    "bottle_500ml": "bottle",
    "bottle_1500ml": "bottle",
    "bottle_500ml_crushed": "crushed_bottle",
    "can_330ml": "can",
    "cup": "cup",
}

# Items whose principal axis is estimated (the others get a centroid only).
AXIS_CLASSES: frozenset[str] = frozenset({"bottle", "crushed_bottle", "can"})


def class_id(name: str) -> int:
    """Index of detector class `name` in DETECTOR_CLASSES."""
    try:
        return DETECTOR_CLASSES.index(name)
    except ValueError:
        raise ValueError(f"unknown detector class {name!r}; expected {DETECTOR_CLASSES}") from None


def class_of_litter(kind: str) -> str:
    """Detector class of simulator litter type `kind` (e.g. bottle_1500ml -> bottle)."""
    try:
        return LITTER_TO_CLASS[kind]
    except KeyError:
        raise ValueError(
            f"litter type {kind!r} has no detector class; expected one of {tuple(LITTER_TO_CLASS)}"
        ) from None

"""Detector classes (perception) as litter types (grasp geometry)."""

from __future__ import annotations

from binwalker.world.litter import LITTER_TYPES

CLASS_TO_KIND = {
    "bottle": "bottle_500ml",
    "crushed_bottle": "bottle_500ml_crushed",
    "can": "can_330ml",
    "cup": "cup",
}


def kind_of(cls: str) -> str:
    """Litter type for a detector class (or a litter type passed through)."""
    if cls in LITTER_TYPES:
        return cls
    return CLASS_TO_KIND.get(cls, "bottle_500ml")

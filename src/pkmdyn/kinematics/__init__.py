"""Mechanism kinematics. A mechanism class turns generalised coordinates into every body's motion.

New mechanisms register here by name (the model file's ``mechanism`` field).
"""

from __future__ import annotations

from ..errors import ModelError
from .base import BodyMotion, cross, direction_angles, dot, universal_rotation
from .ups_up import Kinematics, UpsUp

__all__ = [
    "MECHANISMS",
    "BodyMotion",
    "Kinematics",
    "UpsUp",
    "cross",
    "direction_angles",
    "dot",
    "mechanism_for",
    "universal_rotation",
]

MECHANISMS = {"ups_up": UpsUp}


def mechanism_for(model):
    """The mechanism object of a model, built once and cached with the (frozen) model."""
    cache = model._index
    if "mechanism" not in cache:
        try:
            cls = MECHANISMS[model.mechanism]
        except KeyError:
            raise ModelError(
                f"{model.source}: unknown mechanism '{model.mechanism}' "
                f"(known: {', '.join(MECHANISMS)})"
            ) from None
        cache["mechanism"] = cls(model)
    return cache["mechanism"]

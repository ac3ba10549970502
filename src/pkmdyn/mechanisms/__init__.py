"""Mechanism kinematics: one subclass of :class:`Mechanism` per PKM family, by name.

The registry maps the model file's ``mechanism`` field to a class. A mechanism is built once per
model (:func:`mechanism_for` memoises it for the model's lifetime; both are immutable).
:func:`register` adds a class, e.g. a user's own machine or a test's toy model.
"""

from __future__ import annotations

import weakref

from .._checks import real_number
from ..errors import InputError, ModelError
from ..model import Model
from ..model import load_model as _load_file
from .base import (
    BodyMotion,
    Kinematics,
    Mechanism,
    as_samples,
    direction_angles,
    universal_rotation,
)
from .ups_up import UpsUp, UpsUpKinematics

__all__ = [
    "MECHANISMS",
    "BodyMotion",
    "Kinematics",
    "Mechanism",
    "UpsUp",
    "UpsUpKinematics",
    "as_samples",
    "default_path",
    "direction_angles",
    "load_model",
    "mechanism_for",
    "paper_circle",
    "register",
    "universal_rotation",
]

MECHANISMS: dict[str, type[Mechanism]] = {}
# memo of a pure function of an immutable model, keyed by identity: no state is shared
_BUILT: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def register(cls: type[Mechanism]) -> type[Mechanism]:
    """Register a :class:`Mechanism` subclass under ``cls.name`` (usable as a decorator)."""
    if not (isinstance(cls, type) and issubclass(cls, Mechanism) and cls.name):
        raise TypeError("register takes a Mechanism subclass with a non-empty name")
    MECHANISMS[cls.name] = cls
    return cls


def _discover() -> None:
    """Register the ``MECHANISM`` class of every mechanism subpackage (a new machine is a new
    folder here: ``mechanisms/<name>/__init__.py`` defining ``MECHANISM``)."""
    import importlib
    import pkgutil

    for info in pkgutil.iter_modules(__path__):
        if info.ispkg:
            mod = importlib.import_module(f"{__name__}.{info.name}")
            cls = getattr(mod, "MECHANISM", None)
            if cls is not None:
                register(cls)


_discover()


def mechanism_for(model: Model) -> Mechanism:
    """The mechanism object of ``model`` (built on first use, then reused)."""
    if not isinstance(model, Model):
        raise InputError(
            f"model must be a Model (pkmdyn.load_model(name or file)), got {type(model).__name__}"
        )
    mech = _BUILT.get(model)
    if mech is None:
        try:
            cls = MECHANISMS[model.mechanism]
        except KeyError:
            raise ModelError(
                f"{model.source}: unknown mechanism '{model.mechanism}' "
                f"(known: {', '.join(sorted(MECHANISMS))})"
            ) from None
        mech = cls(model)
        _BUILT[model] = mech
    return mech


def load_model(name_or_path="lomp") -> Model:
    """Load a model (preset name or TOML file) and check it against its mechanism.

    Parameters
    ----------
    name_or_path : str or Path
        A preset name (:func:`pkmdyn.model.preset_names`) or a TOML model file.

    Returns
    -------
    Model
        The frozen model; its mechanism has accepted it.

    Raises
    ------
    ModelError
        Invalid file or field, or a model the mechanism cannot use (the message names both).
    """
    model = _load_file(name_or_path)
    mechanism_for(model)
    return model


def paper_circle(
    model: Model,
    *,
    centre=(0.0, 0.0, 1.2),
    radius: float = 0.4,
    period: float = 1.0,
    duration: float = 1.0,
    dt: float = 1e-3,
    check: bool = True,
):
    """The 3-UPS/UP paper circle (eq. 27) of ``model``, exact derivatives.

    Parameters
    ----------
    model : Model
        A model of mechanism ``ups_up``.
    centre : (3,)
        Circle centre [m], base frame.
    radius : float
        [m].
    period, duration, dt : float
        Revolution period, length of the path and sampling step [s].
    check : bool
        Check every limit on the samples (LimitError otherwise).
    """
    return mechanism_for(model).path(
        "paper_circle",
        centre=centre,
        radius=radius,
        period=period,
        duration=duration,
        dt=dt,
        check=check,
    )


def default_path(model: Model, *, dt: float | None = None, lazy: bool = False):
    """The model's default built-in trajectory (``[defaults] trajectory`` in the model file, or
    the mechanism's first path) sampled every ``dt`` [s] (default: the model's ``dt``).

    A :class:`~pkmdyn.trajectory.Trajectory`, or with ``lazy`` (and a mechanism whose
    ``lazy_paths`` is set) a :class:`~pkmdyn.trajectory.LazyTrajectory` made block by block,
    for runs of any length.
    """
    mech = mechanism_for(model)
    name = model.defaults.get("trajectory") or (mech.paths[0] if mech.paths else None)
    if name is None:
        raise ModelError(f"{model.source}: no default trajectory; give a trajectory file")
    dt = real_number(dt, "default_path: dt", unit="s", none=True)
    step = dt if dt is not None else model.defaults.get("dt", 1e-3)
    if lazy and mech.lazy_paths:
        return mech.path(name, dt=step, lazy=True)
    return mech.path(name, dt=step)

"""Closed-loop simulation: controllers at their rate (zero-order hold), the plant integrated at
a finer fixed step (docs/model.md §8), on a choice of backend.

:func:`simulate` only chooses the backend (:data:`BACKENDS`): the numpy loop
(:mod:`pkmdyn.sim.reference`) and the compiled loop (:mod:`pkmdyn.sim.compiled`) share
:mod:`pkmdyn.sim.loop` and import neither each other nor this module.
"""

from __future__ import annotations

import numpy as np

from .._checks import real_array, real_number
from ..dynamics import singular_mass_matrix
from ..errors import InputError, ModelError
from ..trajectory import Trajectory
from .controllers import Controller
from .integrators import INTEGRATORS
from .loop import SimulationResult, check_loop, check_state
from .plant import Plant
from .reference import simulate_numpy

__all__ = [
    "BACKENDS",
    "SimulationResult",
    "check_arguments",
    "check_loop",
    "check_state",
    "simulate",
]


def _numpy():
    return simulate_numpy


def _numba():
    from .compiled import simulate_compiled  # imports numba: loaded on first use only

    return simulate_compiled


#: backend name -> loader of its closed loop, a function with the keywords of :func:`simulate`
#: (without ``backend``); ``numba`` is loaded on first use, so importing pkmdyn.sim does not
#: import numba
BACKENDS = {"numpy": _numpy, "numba": _numba}


def check_arguments(plant, controllers, traj, wrench_ext, dt_plant, method, friction_rtol,
                    progress):  # fmt: skip
    """The types and values of :func:`simulate`'s arguments, checked before either backend
    runs (InputError naming the argument). Returns (wrench_ext (6,) or None, dt_plant [s],
    friction_rtol)."""
    if not isinstance(plant, Plant):
        raise InputError(
            f"plant must be a Plant (pkmdyn.sim.make_plant or true_friction_plant), got "
            f"{type(plant).__name__}"
        )
    if isinstance(controllers, str) or not isinstance(controllers, list | tuple):
        raise InputError(
            "controllers must be a list of Controller (pkmdyn.sim.make_controller), got "
            f"{type(controllers).__name__}"
        )
    for i, c in enumerate(controllers):
        # any object with a name and command(k, q, qd) is a controller (a user's own too)
        if not (isinstance(c, Controller) or (
            isinstance(getattr(c, "name", None), str) and callable(getattr(c, "command", None))
        )):
            raise InputError(
                f"controllers[{i}] must be a Controller (pkmdyn.sim.make_controller) or an "
                f"object with a str 'name' and a method command(k, q, qd), got "
                f"{type(c).__name__}"
            )
    if not isinstance(traj, Trajectory):
        raise InputError(
            f"traj must be a Trajectory (sampled at the control instants), got "
            f"{type(traj).__name__}"
        )
    if wrench_ext is not None:
        wrench_ext = real_array(wrench_ext, "wrench_ext", "(6,) [N, N·m]")
        if wrench_ext.shape != (6,):
            raise InputError(
                f"wrench_ext must have shape (6,) (a constant load) [N, N·m], got "
                f"{wrench_ext.shape}"
            )
        if not np.isfinite(wrench_ext).all():
            raise InputError(f"wrench_ext: values must be finite, got {wrench_ext.tolist()}")
    dt_plant = real_number(dt_plant, "dt_plant", unit="s")
    if not isinstance(method, str) or method not in INTEGRATORS:
        raise InputError(f"method: unknown integrator {method!r} (known: {', '.join(INTEGRATORS)})")
    friction_rtol = real_number(friction_rtol, "friction_rtol", strict=False)
    if progress is not None and not callable(progress):
        raise InputError(f"progress must be callable (k, K) or None, got {type(progress).__name__}")
    return wrench_ext, dt_plant, friction_rtol


def simulate(
    plant: Plant,
    controllers,
    traj,
    *,
    wrench_ext=None,
    dt_plant: float = 1e-4,
    method: str = "verlet",
    friction_rtol: float = 1e-10,
    progress=None,
    backend: str = "numpy",
) -> SimulationResult:
    """Closed-loop simulation of several controllers on one plant, all at once.

    Parameters
    ----------
    plant : Plant
    controllers : sequence of Controller, sampled at the trajectory's instants.
    traj : Trajectory
        Desired motion; uniform sampling, its step is the control period. The plant starts on
        the trajectory's state at t[0].
    wrench_ext : (6,), optional
        Constant process load on the plant [N, N·m].
    dt_plant : float
        Largest plant step [s] (default 1e-4 s, 10 kHz); the control period is split evenly.
    method : {"euler", "heun", "verlet", "rk4"}
        Plant integrator (:data:`pkmdyn.sim.INTEGRATORS`).
    friction_rtol : float
        Relative and absolute tolerance of the plant's friction fixed point on qdd.
    progress : callable(k, K), optional
        Called after each control period.
    backend : {"numpy", "numba"}
        A key of :data:`BACKENDS`. ``numpy``: :func:`pkmdyn.sim.reference.simulate_numpy`;
        ``numba`` runs the whole loop compiled (:func:`pkmdyn.sim.compiled.simulate_compiled`;
        feedforward-PD controllers, a plain plant — no LuGre, drift, delay or force limits —
        and a mechanism with a compiled closed loop, today the 3-UPS/UP); the same results to
        round-off.

    Raises
    ------
    InputError
        Fewer than two samples, non-uniform sampling, no controllers, a bad step or method.
    LimitError, SingularityError
        The plant's state under a controller leaves a stroke or joint-angle limit or comes
        near a singularity (checked at every control instant; names the controller, time and
        limit). The simulation stops there: no result for a plant outside its workspace.
    ModelError
        The plant's mass matrix is singular at the start (a model without mass on some
        direction: names the bodies and the field).
    """
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise InputError(f"unknown backend {backend!r} (known: {', '.join(BACKENDS)})")
    wrench_ext, dt_plant, friction_rtol = check_arguments(
        plant, controllers, traj, wrench_ext, dt_plant, method, friction_rtol, progress
    )
    # a plant without mass on some direction cannot be accelerated: say so at the start
    # (names the bodies), not "reaction system singular" inside the loop
    found = singular_mass_matrix(plant.model, traj.q[:1]) if traj.size else None
    if found is not None:
        raise ModelError(
            f"{plant.model.source}: the plant cannot be simulated from t = {traj.t[0]:.6g} s: "
            f"{found[1]}"
        )
    return BACKENDS[backend]()(
        plant,
        controllers,
        traj,
        wrench_ext=wrench_ext,
        dt_plant=dt_plant,
        method=method,
        friction_rtol=friction_rtol,
        progress=progress,
    )

"""Inverse and forward dynamics of a mechanism from its kinematics and the reaction solver.

* :func:`inverse_dynamics` — actuator forces and every reaction along a trajectory, with the
  load-dependent friction iterated (docs/model.md §6).
* :func:`joint_space` — M(q), the bias h(q, qd) = C(q, qd) qd, g(q) and the Jacobians, built
  from the same bodies (no second hand-made model): M = sum_b J_b^T diag(m_b, I_b) J_b.
* :func:`forward_dynamics` — qdd and every reaction from the actuator forces, with friction.
* :class:`Solver` — a reusable solver with a backend choice (``"numpy"`` or the compiled
  ``"numba"``), one pose or batches (:mod:`pkmdyn.dynamics.solver`; loaded on first use, so
  that importing this package does not import numba).

This package only re-exports: the numpy implementation is :mod:`pkmdyn.dynamics.reference`,
the solver façade over it :mod:`pkmdyn.dynamics.solver` (which imports the reference, never
this package).
"""

from __future__ import annotations

from ..solver import ForwardResult
from .reference import (
    JointSpace,
    body_jacobians,
    forward_dynamics,
    generalised_friction,
    inverse_dynamics,
    joint_space,
    singular_mass_matrix,
)

__all__ = [
    "ForwardResult",
    "JointSpace",
    "Solver",
    "body_jacobians",
    "forward_dynamics",
    "generalised_friction",
    "inverse_dynamics",
    "joint_space",
    "singular_mass_matrix",
]


def __getattr__(name: str):
    if name == "Solver":
        from .solver import Solver

        return Solver
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

"""pkmdyn: dynamics and control of parallel kinematic machines with load-dependent joint friction.

SI units throughout (m, kg, s, N, N·m, rad). Typical use::

    import pkmdyn
    model = pkmdyn.load_model("lomp")
    traj = pkmdyn.paper_circle(model)
    res = pkmdyn.inverse_dynamics(model, traj.q, traj.qd, traj.qdd,
                                  wrench_ext=[200, 200, 200, 50, 50, 50])
    res.tau        # (N, 3) actuator forces [N]
    res.wrench     # (N, 12, 6) every joint's reaction [N, N·m]
"""

from .dynamics import forward_dynamics, inverse_dynamics, joint_space
from .errors import (
    ConvergenceError,
    InputError,
    LimitError,
    ModelError,
    PkmdynError,
    SingularityError,
)
from .friction import CoulombViscous, Stribeck, laws_from_model
from .kinematics import mechanism_for
from .model import Model, load_model, model_to_dict, preset_names
from .reactions import equilibrium_residual, solve_reactions
from .trajectories import Trajectory, from_csv, paper_circle

__version__ = "0.1.0"

__all__ = [
    "ConvergenceError",
    "CoulombViscous",
    "InputError",
    "LimitError",
    "Model",
    "ModelError",
    "PkmdynError",
    "SingularityError",
    "Stribeck",
    "Trajectory",
    "equilibrium_residual",
    "forward_dynamics",
    "from_csv",
    "inverse_dynamics",
    "joint_space",
    "laws_from_model",
    "load_model",
    "mechanism_for",
    "model_to_dict",
    "paper_circle",
    "preset_names",
    "solve_reactions",
]

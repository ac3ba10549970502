"""Controllers, the simulated plant and closed-loop simulation (paper §6, SPEC §5).

* Controllers see the model and the desired trajectory only, never the plant's "true" friction.
  All are tau = tau_ff(t_k) + J(q_d)^-T (Kp (q_d - q) + Kv (qd_d - qd)), chosen by name:
  ``pd`` (no feedforward), ``feedforward_pd`` (eq. 29: the computed-torque feedforward
  M qdd_d + C qd_d + g + w_ext of the frictionless inverse dynamics at the desired motion) and
  ``feedforward_pd_friction`` (eq. 29 + the model's load-dependent friction, i.e. the
  friction-converged inverse dynamics at the desired motion).
* The plant is the same mechanism's forward dynamics with its own friction laws (SPEC §5 default:
  mu_c 10 % above the model's, a Stribeck rise to 1.3x, sgn regularised as tanh(v / 1e-3)).
* :func:`simulate` runs the controllers at the trajectory's sampling (1 kHz for the paper
  circle, zero-order hold) and integrates the plant with a fixed-step method at >= 10 kHz
  (default: velocity Verlet with a velocity predictor, 2nd order, one evaluation per step;
  Heun, RK4 and semi-implicit Euler by name).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from .dynamics import forward_dynamics, inverse_dynamics
from .errors import InputError
from .friction import laws_from_model
from .kinematics import mechanism_for

__all__ = [
    "CONTROLLERS",
    "INTEGRATORS",
    "PAPER_GAINS",
    "Controller",
    "Gains",
    "Plant",
    "SimulationResult",
    "make_controller",
    "paper_plant",
    "simulate",
]


@dataclass(frozen=True)
class Gains:
    """Diagonal PD gains in the units of q = (alpha, beta, l4).

    kp : (3,) [N·m/rad, N·m/rad, N/m]; kv : (3,) [N·m·s/rad, N·m·s/rad, N·s/m].
    """

    kp: tuple[float, float, float]
    kv: tuple[float, float, float]


#: the paper's gains (eq. 31)
PAPER_GAINS = Gains(kp=(46000.0, 72500.0, 63500.0), kv=(3850.0, 4550.0, 3070.0))


@dataclass(frozen=True)
class Controller:
    """A feedforward + PD controller, precomputed along the desired trajectory.

    Attributes
    ----------
    name : str
    t : (K,) control instants [s]; q_d, qd_d : (K, 3) desired state.
    tau_ff : (K, 3) feedforward actuator forces [N].
    JinvT : (K, 3, 3) J(q_d)^-T mapping generalised forces to actuator forces.
    gains : Gains
    """

    name: str
    t: np.ndarray
    q_d: np.ndarray
    qd_d: np.ndarray
    tau_ff: np.ndarray
    JinvT: np.ndarray
    gains: Gains

    def command(self, k: int, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Actuator forces (3,) [N] at control step ``k`` from the measured q, qd (3,)."""
        tq = np.asarray(self.gains.kp) * (self.q_d[k] - q) + np.asarray(self.gains.kv) * (
            self.qd_d[k] - qd
        )
        return self.tau_ff[k] + self.JinvT[k] @ tq


CONTROLLERS = ("pd", "feedforward_pd", "feedforward_pd_friction")


def make_controller(
    name: str, model, traj, *, gains: Gains = PAPER_GAINS, wrench_ext=None
) -> Controller:
    """Build controller ``name`` (see :data:`CONTROLLERS`) from the model and desired motion.

    Parameters
    ----------
    model : Model
        The controller's model (its friction is the model's: mu_c, mu_v, exact sign).
    traj : Trajectory
        Desired motion sampled at the control instants.
    wrench_ext : (6,) or (K, 6), optional
        The known process load the feedforward compensates [N, N·m].
    """
    if name not in CONTROLLERS:
        raise InputError(f"unknown controller '{name}' (known: {', '.join(CONTROLLERS)})")
    mech = mechanism_for(model)
    J = mech.jacobian(traj.q)
    JinvT = np.linalg.inv(np.swapaxes(J, 1, 2))
    if name == "pd":
        tau_ff = np.zeros_like(traj.q)
    else:
        res = inverse_dynamics(
            model,
            traj.q,
            traj.qd,
            traj.qdd,
            wrench_ext=wrench_ext,
            friction=name == "feedforward_pd_friction",
            t=traj.t,
        )
        tau_ff = res.tau
    return Controller(name, traj.t, traj.q, traj.qd, tau_ff, JinvT, gains)


@dataclass(frozen=True)
class Plant:
    """The simulated machine: the model's bodies with its own ("true") friction laws.

    Attributes
    ----------
    model : Model
    laws : dict joint -> FrictionLaw, or None for a frictionless plant.
    noise : float
        Standard deviation of the measurement noise on q [rad, rad, m] (0: none).
    quantisation : float
        Encoder resolution on q [rad, rad, m] (0: none).
    seed : int
        Seed of the noise generator.
    """

    model: object
    laws: dict | None
    noise: float = 0.0
    quantisation: float = 0.0
    seed: int = 0


def paper_plant(
    model,
    *,
    mu_scale: float = 1.1,
    stribeck_ratio: float = 1.3,
    v_s: float = 0.005,
    v_r: float = 1e-3,
    noise: float = 0.0,
    quantisation: float = 0.0,
    seed: int = 0,
) -> Plant:
    """The SPEC §5 default plant: mu_c x1.1, Stribeck rise to 1.3x at v_s, tanh(v / v_r).

    noise, quantisation, seed : see :class:`Plant`.
    """
    laws = laws_from_model(
        model, mu_scale=mu_scale, stribeck_ratio=stribeck_ratio, v_s=v_s, v_r=v_r
    )
    return Plant(model=model, laws=laws, noise=noise, quantisation=quantisation, seed=seed)


# ------------------------------------------------------------------------------------------
# Fixed-step integrators of x = (q, qd) over one control period of ``sub`` steps of size h
# (the actuator forces are held): period(f, q, qd, h, sub) -> (q, qd)
# ------------------------------------------------------------------------------------------
def _euler(f, q, qd, h, sub):
    """Semi-implicit (symplectic) Euler, 1st order, 1 evaluation per step."""
    for _ in range(sub):
        qd = qd + h * f(q, qd)
        q = q + h * qd
    return q, qd


def _heun(f, q, qd, h, sub):
    """Heun's method (explicit trapezoid), 2nd order, 2 evaluations per step."""
    for _ in range(sub):
        a1 = f(q, qd)
        q1, qd1 = q + h * qd, qd + h * a1
        a2 = f(q1, qd1)
        q, qd = q + 0.5 * h * (qd + qd1), qd + 0.5 * h * (a1 + a2)
    return q, qd


def _verlet(f, q, qd, h, sub):
    """Velocity Verlet with a velocity predictor, 2nd order, 1 evaluation per step (+1 per period).

    q+ = q + h qd + h²/2 a;  a+ = f(q+, qd + h a);  qd+ = qd + h/2 (a + a+). The acceleration at the
    end of a step starts the next one; it is evaluated afresh when the held forces change.
    """
    a = f(q, qd)
    for _ in range(sub):
        q1 = q + h * qd + 0.5 * h * h * a
        a1 = f(q1, qd + h * a)
        qd = qd + 0.5 * h * (a + a1)
        q, a = q1, a1
    return q, qd


def _rk4(f, q, qd, h, sub):
    """Classical Runge-Kutta, 4th order, 4 evaluations per step."""
    for _ in range(sub):
        k1v, k1a = qd, f(q, qd)
        k2v = qd + 0.5 * h * k1a
        k2a = f(q + 0.5 * h * k1v, k2v)
        k3v = qd + 0.5 * h * k2a
        k3a = f(q + 0.5 * h * k2v, k3v)
        k4v = qd + h * k3a
        k4a = f(q + h * k3v, k4v)
        q, qd = (
            q + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v),
            qd + h / 6 * (k1a + 2 * k2a + 2 * k3a + k4a),
        )
    return q, qd


INTEGRATORS = {"euler": _euler, "heun": _heun, "verlet": _verlet, "rk4": _rk4}


@dataclass(frozen=True)
class SimulationResult:
    """Closed-loop time series at the control instants, one slice per controller.

    Attributes
    ----------
    t : (K,) [s]; names : controller names.
    q_d : (K, 3) desired q; q, qd : (C, K, 3) simulated q and qd [rad, rad, m; per s].
    tau : (C, K, 3) commanded actuator forces [N] (held over each control period).
    method : str; dt_plant : float [s]; plant_iterations : int, most friction iterations used.
    """

    t: np.ndarray
    names: tuple[str, ...]
    q_d: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    method: str
    dt_plant: float
    plant_iterations: int

    @property
    def error(self) -> np.ndarray:
        """(C, K, 3) tracking error q - q_d."""
        return self.q - self.q_d[None]

    def metrics(self) -> dict:
        """Max and RMS |error| about X (alpha) and Y (beta) in degrees, per controller."""
        out = {}
        for c, name in enumerate(self.names):
            e = np.rad2deg(np.abs(self.error[c, :, :2]))
            out[name] = {
                "max_error_deg": {"x": float(e[:, 0].max()), "y": float(e[:, 1].max())},
                "rms_error_deg": {
                    "x": float(np.sqrt((e[:, 0] ** 2).mean())),
                    "y": float(np.sqrt((e[:, 1] ** 2).mean())),
                },
            }
        return out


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
    progress : callable(k, K), optional
        Called after each control period.
    """
    if method not in INTEGRATORS:
        raise InputError(f"unknown integrator '{method}' (known: {', '.join(INTEGRATORS)})")
    t = traj.t
    dt = np.diff(t)
    if not np.allclose(dt, dt[0], rtol=1e-9, atol=1e-12):
        k = int(np.argmax(~np.isclose(dt, dt[0], rtol=1e-9, atol=1e-12))) + 1
        raise InputError(
            f"{traj.name}: sample {k} (t = {t[k]:.6g} s): control needs uniform "
            f"sampling (step {dt[k - 1]:.6g} s, expected {dt[0]:.6g} s)"
        )
    sub = int(np.ceil(dt[0] / dt_plant - 1e-9))
    h = dt[0] / sub
    step = INTEGRATORS[method]
    C = len(controllers)
    model = plant.model
    we = None if wrench_ext is None else np.broadcast_to(np.asarray(wrench_ext, float), (C, 6))
    state = {"s": None, "iters": 0}

    def accel(q, qd, tau):
        qdd, res = forward_dynamics(
            model,
            q,
            qd,
            tau,
            wrench_ext=we,
            friction=plant.laws is not None,
            laws=plant.laws,
            rtol=friction_rtol,
            atol=friction_rtol,
            s_init=state["s"],
        )
        state["s"] = res.scalars
        state["iters"] = max(state["iters"], int(res.iterations.max()))
        return qdd

    # the plant's many small linear-algebra calls run faster on one BLAS thread (measured)
    with threadpool_limits(limits=1, user_api="blas"):
        return _run(plant, controllers, traj, t, sub, h, step, accel, state, method, progress)


def _run(plant, controllers, traj, t, sub, h, step, accel, state, method, progress):
    C = len(controllers)
    rng = np.random.default_rng(plant.seed)
    K = t.size
    q = np.repeat(traj.q[:1], C, axis=0)
    qd = np.repeat(traj.qd[:1], C, axis=0)
    Q = np.empty((C, K, 3))
    QD = np.empty((C, K, 3))
    TAU = np.empty((C, K, 3))
    for k in range(K):
        Q[:, k], QD[:, k] = q, qd
        qm, qdm = q, qd
        if plant.noise > 0:
            qm = qm + rng.normal(0.0, plant.noise, qm.shape)
        if plant.quantisation > 0:
            qm = np.round(qm / plant.quantisation) * plant.quantisation
        tau = np.array([c.command(k, qm[i], qdm[i]) for i, c in enumerate(controllers)])
        TAU[:, k] = tau
        if k == K - 1:
            break
        q, qd = step(lambda a, b, tau=tau: accel(a, b, tau), q, qd, h, sub)
        if not np.all(np.isfinite(q)):
            raise InputError(f"simulation diverged at t = {t[k + 1]:.6g} s (non-finite state)")
        if progress is not None:
            progress(k + 1, K)
    return SimulationResult(
        t=t,
        names=tuple(c.name for c in controllers),
        q_d=traj.q,
        q=Q,
        qd=QD,
        tau=TAU,
        method=method,
        dt_plant=h,
        plant_iterations=state["iters"],
    )

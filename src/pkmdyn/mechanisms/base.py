"""The mechanism contract: what a PKM's kinematics module provides to the rest of pkmdyn.

A mechanism turns generalised coordinates q into every body's motion (:class:`BodyMotion`); the
generic solver needs nothing else from it. A new machine is a new subclass of
:class:`Mechanism` in its own folder, registered by name (see :mod:`pkmdyn.mechanisms`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._checks import finite_rows, real_array
from ..errors import ConvergenceError, InputError, LimitError, ModelError, SingularityError
from ..spatial import cross, dot, rot_x, rot_y

__all__ = [
    "BodyMotion",
    "Kinematics",
    "Mechanism",
    "as_samples",
    "direction_angles",
    "universal_rotation",
]


@dataclass(frozen=True)
class BodyMotion:
    """Pose, twist and acceleration of every body's frame origin, for N samples.

    Attributes (all base frame)
    ---------------------------
    R : ndarray (N, nb, 3, 3)
        Body-frame orientation (columns are the body axes).
    r, v, a : ndarray (N, nb, 3)
        Position [m], velocity [m/s] and acceleration [m/s²] of the body-frame origin.
    w, wd : ndarray (N, nb, 3)
        Angular velocity [rad/s] and angular acceleration [rad/s²].
    """

    R: np.ndarray
    r: np.ndarray
    v: np.ndarray
    a: np.ndarray
    w: np.ndarray
    wd: np.ndarray

    def point(self, body: int, local: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration (N, 3) of a point fixed in ``body`` [m, m/s, m/s²]."""
        rho = self.R[:, body] @ np.asarray(local, float)
        w, wd = self.w[:, body], self.wd[:, body]
        vel = self.v[:, body] + cross(w, rho)
        acc = self.a[:, body] + cross(wd, rho) + cross(w, cross(w, rho))
        return self.r[:, body] + rho, vel, acc


def universal_rotation(F0, a, ad, add, b, bd, bdd):
    """Orientation and rates of a body on a universal joint, R = F0 Rx(a) Ry(b).

    Parameters
    ----------
    F0 : ndarray (3, 3) or (N, 3, 3)
        Reference frame of the joint in the base frame; its x axis is the first (fixed) axis.
    a, ad, add, b, bd, bdd : ndarray (N,)
        The two joint angles [rad] and their first and second time derivatives.

    Returns
    -------
    R : (N, 3, 3); w, wd : (N, 3) angular velocity and acceleration [rad/s, rad/s²];
    u1, u2 : (N, 3) the first and second joint axes in the base frame.
    """
    Rxa = F0 @ rot_x(a)
    R = Rxa @ rot_y(b)
    u1 = np.broadcast_to(np.asarray(F0)[..., :, 0], Rxa[..., :, 0].shape)
    u2 = Rxa[..., :, 1]
    w = ad[..., None] * u1 + bd[..., None] * u2
    wd = add[..., None] * u1 + bdd[..., None] * u2 + (ad * bd)[..., None] * cross(u1, u2)
    return R, w, wd, u1, u2


def direction_angles(F0, d, dd, ddd):
    """Universal-joint angles pointing the local z axis along a vector, with their derivatives.

    Solves F0 Rx(a) Ry(b) e_z = d / |d| for (a, b), i.e. the angles of a universal joint whose
    first axis is F0's x axis and whose carried body has its z axis along ``d``.

    Parameters
    ----------
    F0 : ndarray (3, 3) or (N, 3, 3)
    d, dd, ddd : ndarray (N, 3)
        The vector [m] and its first and second time derivatives.

    Returns
    -------
    dict with length ``l, ld, ldd`` (N,), unit vector ``e, ed, edd`` (N, 3), and the angles
    ``a, ad, add, b, bd, bdd`` (N,) [rad, rad/s, rad/s²].
    """
    l = np.sqrt(dot(d, d))
    e = d / l[:, None]
    ld = dot(e, dd)
    ed = (dd - ld[:, None] * e) / l[:, None]
    ldd = dot(e, ddd) + l * dot(ed, ed)
    edd = (ddd - ldd[:, None] * e - 2.0 * ld[:, None] * ed) / l[:, None]
    FT = np.swapaxes(np.asarray(F0), -1, -2)
    x, y, z = np.moveaxis(np.einsum("...ij,...j->...i", FT, e), -1, 0)
    xd, yd, zd = np.moveaxis(np.einsum("...ij,...j->...i", FT, ed), -1, 0)
    xdd, ydd, zdd = np.moveaxis(np.einsum("...ij,...j->...i", FT, edd), -1, 0)
    b = np.arcsin(np.clip(x, -1.0, 1.0))
    cb = np.cos(b)
    bd = xd / cb
    bdd = (xdd + np.sin(b) * bd**2) / cb
    Y, Yd, Ydd = -y, -yd, -ydd
    a = np.arctan2(Y, z)
    den = Y**2 + z**2
    num = z * Yd - Y * zd
    ad = num / den
    add = ((z * Ydd - Y * zdd) * den - num * 2.0 * (Y * Yd + z * zd)) / den**2
    return {
        "l": l,
        "ld": ld,
        "ldd": ldd,
        "e": e,
        "ed": ed,
        "edd": edd,
        "a": a,
        "ad": ad,
        "add": add,
        "b": b,
        "bd": bd,
        "bdd": bdd,
    }


def as_samples(x, name: str, width: int) -> np.ndarray:
    """``x`` as a float array (N, width); a single row (width,) becomes (1, width).

    Raises InputError naming ``name`` for any other shape or a non-finite value.
    """
    a = real_array(x, name, f"(N, {width})")
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != width:
        raise InputError(f"{name} must have shape (N, {width}), got {np.shape(x)}")
    finite_rows(a, name)
    return a


@dataclass(frozen=True)
class Kinematics:
    """Kinematics of N samples, the fields every mechanism provides (subclasses add more).

    Attributes
    ----------
    q, qd, qdd : ndarray (N, nq)
        Generalised coordinates, in the units of ``Mechanism.coordinate_units``, and their
        first and second time derivatives.
    l, ld, ldd : ndarray (N, na)
        Actuator joint coordinates (stroke of each actuated joint) [m], rates [m/s] and
        accelerations [m/s²], in the model's actuator order.
    bodies : BodyMotion
        Every body's frame motion, in the model's body order.
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    l: np.ndarray
    ld: np.ndarray
    ldd: np.ndarray
    bodies: BodyMotion

    @property
    def n(self) -> int:
        """Number of samples."""
        return self.q.shape[0]


class Mechanism:
    """Contract of a mechanism's kinematics, built once from a frozen model.

    A subclass sets the class attributes and implements the methods below, all vectorised
    over N samples (arrays with a leading sample axis). Constructing it from a model checks
    that the model has the bodies, joints and axes the kinematics need (ModelError naming the
    file and joint otherwise) and reads the geometry from the model's joints.

    Class attributes
    ----------------
    name : str
        Registry name, the model file's ``mechanism`` field.
    coordinates, coordinate_units : tuple of str
        Names and SI units of q, e.g. ``("alpha", "beta", "l4")``, ``("rad", "rad", "m")``.
    task_coordinates : tuple of str
        Alternative columns a trajectory file may give instead of q (e.g. ``("x", "y", "z")``
        of the platform centre), converted by :meth:`from_task`; empty if none.
    paths : tuple of str
        Built-in trajectories, made by :meth:`path`.
    lazy_paths : bool
        :meth:`path` accepts ``lazy=True`` and then returns a
        :class:`~pkmdyn.trajectory.LazyTrajectory` (made block by block, for runs of any
        length); False for a mechanism whose paths are sampled arrays only.

    Methods
    -------
    inverse(q, qd, qdd) -> Kinematics
        Every body's position, orientation, velocity and acceleration (analytic).
    actuator_lengths(q) -> (N, na) [m]
        Actuator joint coordinates at poses q.
    jacobian(q) -> (N, na, nq)
        d(actuator_lengths)/dq, in actuator units per unit of q.
    forward(l, q0=None, *, tol, max_iter, t) -> (N, nq)
        Poses from actuator lengths by Newton's method; ConvergenceError when it fails.
    singularity_measure(q) -> (N,)
        Inverse condition number of the (scaled) Jacobian; 0 at a singularity.
    check_limits(kin, t=None, *, source) -> None
        LimitError / SingularityError at the first sample past a stroke, angle or
        singularity limit (naming sample, time, joint and limit); nothing is clipped.
    from_task(y, yd, ydd) -> (q, qd, qdd)
        Convert task-coordinate samples (N, len(task_coordinates)) to q.
    path(name, *, dt, **params) -> (t, q, qd, qdd, params)
        A built-in trajectory with exact derivatives.
    home() -> (nq,)
        A reference pose inside the workspace (forward-kinematics start, MJCF reference).
    """

    name: ClassVar[str] = ""
    coordinates: ClassVar[tuple[str, ...]] = ()
    coordinate_units: ClassVar[tuple[str, ...]] = ()
    task_coordinates: ClassVar[tuple[str, ...]] = ()
    paths: ClassVar[tuple[str, ...]] = ()
    lazy_paths: ClassVar[bool] = False

    def __init__(self, model) -> None:
        self.model = model

    @property
    def nq(self) -> int:
        """Number of generalised coordinates."""
        return len(self.coordinates)

    @property
    def na(self) -> int:
        """Number of actuators."""
        return self.model.topology.n_act

    def inverse(self, q, qd=None, qdd=None) -> Kinematics:
        raise NotImplementedError

    def actuator_lengths(self, q) -> np.ndarray:
        raise NotImplementedError

    def jacobian(self, q) -> np.ndarray:
        raise NotImplementedError

    def forward(self, l, q0=None, *, tol: float = 1e-13, max_iter: int = 50, t=None):
        raise NotImplementedError

    def singularity_measure(self, q) -> np.ndarray:
        raise NotImplementedError

    def check_limits(self, kin: Kinematics, t=None, *, source: str = "trajectory") -> None:
        raise NotImplementedError

    def from_task(self, y, yd, ydd):
        raise InputError(f"mechanism '{self.name}' has no task coordinates; give q columns")

    def path(self, name: str, *, dt: float = 1e-3, **params):
        raise InputError(f"mechanism '{self.name}' has no built-in path '{name}'")

    def home(self) -> np.ndarray:
        raise NotImplementedError

    def joint_angles(self, kin: Kinematics) -> dict:
        """The angles the model's ``angle_max`` limits apply to, per hinge axis:
        ``{joint name: ndarray (N, k)}`` for universal (k = 2, first and second axis) and
        revolute (k = 1) joints whose angle is measured about their own axes from a zero the
        mechanism defines [rad]. Used for the MuJoCo hinge ranges; empty when the mechanism's
        limits are not per-axis angles."""
        return {}

    def kinematics_table(self, t, kin: Kinematics):
        """The columns of ``kinematics.csv``: t, q and derivatives, actuator strokes and rates
        (a mechanism may list more)."""
        from ..table import Table

        tb = Table()
        tb.add("t", t, "s", "time")
        cu = list(zip(self.coordinates, self.coordinate_units, strict=True))
        for c, (n, u) in enumerate(cu):
            tb.add(n, kin.q[:, c], u, f"generalised coordinate {n}")
        for c, (n, u) in enumerate(cu):
            tb.add(f"{n}_dot", kin.qd[:, c], f"{u}/s", f"time derivative of {n}")
            tb.add(f"{n}_ddot", kin.qdd[:, c], f"{u}/s^2", f"second time derivative of {n}")
        for i, a in enumerate(self.model.actuators):
            hinge = self.model.joint(a).type == "revolute"
            u, what = ("rad", "angle") if hinge else ("m", "stroke")
            tb.add(f"l{i + 1}", kin.l[:, i], u, f"{what} of {a}")
            tb.add(f"l{i + 1}_dot", kin.ld[:, i], f"{u}/s", f"{what} rate of {a}")
            tb.add(f"l{i + 1}_ddot", kin.ldd[:, i], f"{u}/s^2", f"{what} acceleration of {a}")
        return tb

    # ---------------------------------------------------------------- shared helpers
    @classmethod
    def check_structure(cls, model, bodies, joints) -> None:
        """ModelError unless ``model`` has exactly ``bodies`` (names) and ``joints``
        (name -> (type, parent, child)); the message names the file and the joint."""
        src, me = model.source, cls.name
        missing = [b for b in bodies if b not in set(model.body_names)]
        if missing or len(model.bodies) != len(bodies):
            raise ModelError(
                f"{src}: mechanism '{me}' needs exactly the bodies {', '.join(bodies)}"
                f" (missing: {', '.join(missing) or 'none'})"
            )
        for name, (typ, parent, child) in joints.items():
            try:
                j = model.joint(name)
            except ModelError:
                raise ModelError(f"{src}: mechanism '{me}' needs joint '{name}'") from None
            if (j.type, j.parent, j.child) != (typ, parent, child):
                raise ModelError(
                    f"{src}: joint '{name}' must be {typ} {parent} -> {child} for "
                    f"mechanism '{me}', got {j.type} {j.parent} -> {j.child}"
                )
        if len(model.joints) != len(joints):
            raise ModelError(
                f"{src}: mechanism '{me}' has exactly {len(joints)} joints "
                f"({', '.join(joints)}), got {len(model.joints)}"
            )

    def joint_centres(self, kin: Kinematics) -> np.ndarray:
        """Every joint's centre (N, nj, 3) [m], base frame, in the model's joint order."""
        topo = self.model.topology
        bm = kin.bodies
        N = bm.r.shape[0]
        R = np.concatenate([bm.R, np.broadcast_to(np.eye(3), (N, 1, 3, 3))], axis=1)
        r = np.concatenate([bm.r, np.zeros((N, 1, 3))], axis=1)
        return r[:, topo.parent] + np.einsum("njik,jk->nji", R[:, topo.parent], topo.centre_local)

    def check_path(self, q, qd, qdd, t=None, *, source: str = "trajectory", block=65_536) -> None:
        """:meth:`check_limits` along a whole path, block by block (memory set by ``block``,
        not by the path's length); the messages name the path's own sample indices."""
        N = np.shape(q)[0]
        for a in range(0, N, block):
            b = min(a + block, N)
            kin = self.inverse(q[a:b], qd[a:b], qdd[a:b])
            self.check_samples(kin, None if t is None else t[a:b], source=source, index=a)

    def check_samples(self, kin, t=None, *, source: str = "trajectory", index=0) -> None:
        """:meth:`check_limits` on some samples of a path whose kinematics are ``kin``;
        ``index`` (an offset, or the sample numbers as an int array) maps them to the path's
        own sample numbers, which the LimitError / SingularityError message names."""
        try:
            self.check_limits(kin, t, source=source)
        except (LimitError, SingularityError) as exc:
            if np.ndim(index) == 0 and index == 0:
                raise
            head, sep, tail = str(exc).partition("sample ")
            digits = re.match(r"\d+", tail)
            if not sep or digits is None:
                raise
            local = int(digits.group())
            where = index + local if np.ndim(index) == 0 else index[local]
            raise type(exc)(f"{head}sample {int(where)}{tail[digits.end() :]}") from None

    def _newton_forward(self, l, q, *, tol, max_iter, t, max_step=0.2, pass_t=False):
        """Damped Newton on ``actuator_lengths(q) = l`` from the start ``q`` (N, nq): the
        shared body of :meth:`forward`. Steps larger than ``max_step`` (in the units of q) are
        scaled down to stay in Newton's basin; with ``pass_t`` the times go on to the
        mechanism's ``actuator_lengths`` and ``jacobian`` (for their messages)."""
        q = np.array(q, dtype=float)
        kw = {"t": t} if pass_t else {}

        def at(k):
            return f"sample {k}" + (f" (t = {t[k]:.6g} s)" if t is not None else "")

        for _ in range(max_iter):
            r = self.actuator_lengths(q, **kw) - l
            if np.all(np.abs(r).max(axis=1) < tol):
                return q
            J = self.jacobian(q, **kw)
            det = np.abs(np.linalg.det(J))
            if np.any(det < 1e-12):
                k = int(np.argmax(det < 1e-12))
                raise SingularityError(
                    f"{self.name} forward kinematics: singular Jacobian at {at(k)}"
                )
            step = np.linalg.solve(J, r[..., None])[..., 0]
            scale = np.minimum(1.0, max_step / np.maximum(np.abs(step).max(axis=1), 1e-300))
            q = q - scale[:, None] * step
        r = np.abs(self.actuator_lengths(q, **kw) - l).max(axis=1)
        if np.all(r < tol):
            return q
        k = int(np.argmax(r))
        raise ConvergenceError(
            f"{self.name} forward kinematics did not converge at {at(k)}: residual "
            f"{r[k]:.3g} m after {max_iter} iterations (unreachable actuator lengths "
            f"{np.round(l[k], 6).tolist()} m?)"
        )

    @staticmethod
    def _where(k: int, t, source: str) -> str:
        return f"{source}: sample {k}" + (f" (t = {t[k]:.6g} s)" if t is not None else "")

    def _check_range(self, values, lo, hi, names, what, unit, t, source, *, scale=1.0):
        """LimitError at the first sample where a column of ``values`` (N, m) leaves [lo, hi]."""
        values = np.asarray(values)
        for c in range(values.shape[1]):
            v = values[:, c]
            bad = (v < lo[c]) | (v > hi[c]) | ~np.isfinite(v)
            if np.any(bad):
                k = int(np.argmax(bad))
                raise LimitError(
                    f"{self._where(k, t, source)}: joint {names[c]}: {what} "
                    f"{v[k] * scale:.6g} {unit} outside [{lo[c] * scale:.6g}, "
                    f"{hi[c] * scale:.6g}] {unit}"
                )

    def _check_singular(self, q, t, source, *, threshold: float = 1e-6, sm=None) -> None:
        if sm is None:
            sm = self.singularity_measure(q)
        bad = sm < threshold
        if np.any(bad):
            k = int(np.argmax(bad))
            raise SingularityError(
                f"{self._where(k, t, source)}: singular pose (inverse condition number of "
                f"the actuator Jacobian = {sm[k]:.3g} < {threshold:g})"
            )

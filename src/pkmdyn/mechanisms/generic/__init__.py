"""Any machine from its model file: generic loop-closure kinematics (``mechanism = "generic"``).

The model's ``[kinematics]`` section (:mod:`pkmdyn.model.kintree`) declares the generalised
coordinates; the tree, the loop closures, the limits, the home pose and the built-in paths all
come from the file, so a new machine needs no Python. Positions by Newton on the loop
closure (warm-started, converged to 1e-13, the assembly mode checked), velocities and
accelerations by exact linear solves (:mod:`.closure`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import ConvergenceError, InputError, ModelError, SingularityError
from ...spatial import dot
from ...trajectory import LazyTrajectory
from ..base import BodyMotion, Kinematics, Mechanism, as_samples
from . import closure as C
from .paths import file_motion

__all__ = ["MECHANISM", "Generic", "GenericKinematics"]


@dataclass(frozen=True)
class GenericKinematics(Kinematics):
    """Kinematics of N samples (fields of :class:`Kinematics` and these).

    Attributes
    ----------
    x, xd, xdd : ndarray (N, nv)
        Every tree-joint coordinate [m or rad] (reference value included; 0 for a ball's
        entries) and its first and second time derivatives.
    balls : ndarray (N, nball, 3, 3)
        Relative rotation of each spherical tree joint from its reference (parent frame).
    """

    x: np.ndarray
    xd: np.ndarray
    xdd: np.ndarray
    balls: np.ndarray


class Generic(Mechanism):
    """Generic loop-closure kinematics of a model with a ``[kinematics]`` section.

    Parameters
    ----------
    model : Model
        Built with ``[kinematics]``; its ``kintree`` holds the tree, the loop closures and the
        declared coordinates.

    Raises
    ------
    ModelError
        No ``[kinematics]`` section, or a reference configuration where the loop-closure
        Jacobian is rank deficient for the declared coordinates.
    """

    name = "generic"

    def __init__(self, model) -> None:
        kt = model.kintree
        if kt is None:
            raise ModelError(
                f"{model.source}: mechanism 'generic' needs a [kinematics] section "
                "(docs/model.md, writing your own machine)"
            )
        super().__init__(model)
        self.kt = kt
        self.coordinates = kt.q_names
        self.coordinate_units = kt.q_units
        self.paths = tuple(p["name"] for p in model.paths)
        self.rows = C.Rows(kt.q_kind, kt.q_index, kt.q_comp)
        self.act_rows = C.Rows(np.zeros(kt.act_v.size, int), kt.act_v, np.zeros(kt.act_v.size, int))
        x0, b0 = self._start(1)
        st = C.poses(kt, x0, b0)
        _, A = C.system(kt, self.rows, st, kt.q_ref[None])
        _, B = C.system(kt, self.act_rows, st, kt.act_ref[None])
        self.redundancy = rank_report(model, kt, st)
        self.redundant = bool(self.redundancy["redundant"])
        sq = A.shape[1] == A.shape[2]
        self._sign = np.sign(np.linalg.det(A[0])) if sq else 0.0
        self._fsign = np.sign(np.linalg.det(B[0])) if sq else 0.0
        if sq and (self._sign == 0 or self._fsign == 0):
            raise ModelError(
                f"{model.source}: the reference configuration is singular for the declared "
                "coordinates or the actuators (choose another reference pose)"
            )
        self._limits = _limits(model, kt)
        self._screen = None  # packed by screen_limits on first use

    # ------------------------------------------------------------------ positions
    def _start(self, N):
        kt = self.kt
        return np.zeros((N, kt.nv)), np.broadcast_to(np.eye(3), (N, kt.nball, 3, 3)).copy()

    def _solve_positions(self, rows, target, sign, what, t=None, x0=None, b0=None):
        """Newton for every sample, vectorised from the reference (or a given start); where
        that fails, continuation along the samples, each warm-started from the previous.
        A sample whose Newton matrix changed sign against the reference is kept only where
        continuation from the previous sample reaches the same solution (a singular pose
        passed on one branch), and refused otherwise (another assembly mode)."""
        N = target.shape[0]
        if x0 is None:
            x0, b0 = self._start(N)
        try:
            x, balls, A = C.newton(self.kt, rows, target, x0, b0, what=what, t=t)
        except ConvergenceError:
            x, balls, A = self._continuation(rows, target, what, t)
        x = C.unwrap_turns(self.kt, rows, x, target)
        self._check_branch(rows, target, x, balls, A, sign, what, t)
        return x, balls, A

    def _continuation(self, rows, target, what, t, start=None):
        N = target.shape[0]
        x, balls = self._start(1) if start is None else start
        xs, bs, As = [], [], []
        for k in range(N):
            tk = None if t is None else t[k : k + 1]
            x, balls, A = C.newton(
                self.kt, rows, target[k : k + 1], x, balls, what=what, t=tk, offset=k
            )
            xs.append(x)
            bs.append(balls)
            As.append(A)
        return np.concatenate(xs), np.concatenate(bs), np.concatenate(As)

    def _check_branch(self, rows, target, x, balls, A, sign, what, t):
        if A.shape[1] != A.shape[2] or sign == 0:
            return
        bad = np.flatnonzero(np.sign(np.linalg.det(A)) != sign)
        for k in bad:
            same = False
            if k > 0:
                tk = None if t is None else t[k : k + 1]
                try:
                    xc, bc, _ = C.newton(
                        self.kt, rows, target[k : k + 1], x[k - 1 : k], balls[k - 1 : k],
                        what=what, t=tk, offset=int(k),
                    )  # fmt: skip
                    xc = C.unwrap_turns(self.kt, rows, xc, target[k : k + 1])
                    same = (
                        np.abs(xc - x[k]).max() < 1e-9 and np.abs(bc - balls[k]).max() < 1e-9
                    )
                except (ConvergenceError, SingularityError):
                    same = False
            if not same:
                raise ConvergenceError(
                    f"{what}: sample {k}"
                    + (f" (t = {t[k]:.6g} s)" if t is not None else "")
                    + ": the solution is in another assembly mode than the reference "
                    "configuration (the sign of the loop-closure Jacobian changed, and "
                    "continuation from the previous sample does not reach it)"
                )

    def inverse(self, q, qd=None, qdd=None, *, t=None) -> GenericKinematics:
        """Every body's motion from (q, qd, qdd) by loop closure.

        Parameters
        ----------
        q, qd, qdd : array_like (N, nq)
            Generalised coordinates in the units of ``coordinate_units`` and their first and
            second time derivatives (qd, qdd default to zero).
        t : ndarray (N,), optional
            Sample times [s], for messages.

        Returns
        -------
        GenericKinematics
        """
        nq = self.nq
        q = as_samples(q, "q", nq)
        qd = np.zeros_like(q) if qd is None else as_samples(qd, "qd", nq)
        qdd = np.zeros_like(q) if qdd is None else as_samples(qdd, "qdd", nq)
        if qd.shape != q.shape or qdd.shape != q.shape:
            raise InputError(
                f"q, qd and qdd must have one shape, got {q.shape}, {qd.shape}, {qdd.shape}"
            )
        x, balls, A = self._solve_positions(self.rows, q, self._sign, "inverse kinematics", t)
        return self._motion(q, qd, qdd, x, balls, A)

    def _motion(self, q, qd, qdd, x, balls, A) -> GenericKinematics:
        kt = self.kt
        st = C.poses(kt, x, balls)
        xd, xdd = C.solve_rates(kt, self.rows, st, A, qd, qdd)
        V, Acc = C.twists(kt, st, xd, xdd)
        v, a, w, wd = C.classical(st, V, Acc)
        xv = x + kt.v_ref
        av = kt.act_v
        return GenericKinematics(
            q=q,
            qd=qd,
            qdd=qdd,
            l=xv[:, av],
            ld=xd[:, av],
            ldd=xdd[:, av],
            bodies=BodyMotion(R=st.R, r=st.r, v=v, a=a, w=w, wd=wd),
            x=xv,
            xd=xd,
            xdd=xdd,
            balls=balls,
        )

    def actuator_lengths(self, q, *, t=None) -> np.ndarray:
        """Actuator coordinates (N, na) [m or rad] at poses q (N, nq)."""
        q = as_samples(q, "q", self.nq)
        x, _, _ = self._solve_positions(self.rows, q, self._sign, "inverse kinematics", t)
        return x[:, self.kt.act_v] + self.kt.act_ref

    def jacobian(self, q, *, t=None) -> np.ndarray:
        """d(actuator coordinates)/dq (N, na, nq), from the exact rate solve."""
        q = as_samples(q, "q", self.nq)
        _, _, A = self._solve_positions(self.rows, q, self._sign, "inverse kinematics", t)
        nr = self.kt.nr
        rhs = np.zeros((q.shape[0], A.shape[1], self.nq))
        rhs[:, nr:, :] = np.eye(self.nq)
        X = np.linalg.solve(A, rhs) if A.shape[1] == A.shape[2] else np.linalg.pinv(A) @ rhs
        return X[:, self.kt.act_v, :]

    def forward(self, l, q0=None, *, tol: float = 1e-13, max_iter: int = 50, t=None):
        """Poses q (N, nq) from actuator coordinates l (N, na) [m or rad] by loop closure.

        ``q0`` is accepted for the contract; the start is the reference configuration, with
        continuation along the samples where that fails.
        """
        kt = self.kt
        l = as_samples(l, "l", self.na)
        x, balls, _ = self._solve_positions(self.act_rows, l, self._fsign, "forward kinematics", t)
        st = C.poses(kt, x, balls)
        g, _ = C.coordinate_rows(kt, self.rows, st)
        return g

    def singularity_measure(self, q, *, t=None, kin=None) -> np.ndarray:
        """min over the inverse and the forward problem of the inverse condition number of
        the loop-closure Jacobian (columns scaled to unit norm); 0 at a singularity (N,).
        ``kin``: the GenericKinematics of these q, whose configuration is used instead of
        solving the loop closure again."""
        kt = self.kt
        if kin is None:
            q = as_samples(q, "q", self.nq)
            x, balls, A = self._solve_positions(self.rows, q, self._sign, "inverse kinematics", t)
            st = C.poses(kt, x, balls)
        else:
            q, x = kin.q, kin.x - kt.v_ref
            st = C.poses(kt, x, kin.balls)
            _, A = C.system(kt, self.rows, st, q)
        l = x[:, kt.act_v] + kt.act_ref
        _, B = C.system(kt, self.act_rows, st, l)
        return np.minimum(_inv_cond(A), _inv_cond(B))

    def check_limits(self, kin: GenericKinematics, t=None, *, source: str = "trajectory") -> None:
        """LimitError at the first sample past a stroke, joint angle or cone limit, and
        SingularityError where the singularity measure falls below 1e-6 (nothing clipped)."""
        lim = self._limits
        if lim["stroke_v"].size:
            vals = kin.x[:, lim["stroke_v"]]
            self._check_range(
                vals,
                lim["stroke_lo"],
                lim["stroke_hi"],
                lim["stroke_names"],
                "stroke",
                "m",
                t,
                source,
            )
        if lim["angle_v"].size:
            vals = kin.x[:, lim["angle_v"]]
            self._check_range(
                vals,
                -lim["angle_max"],
                lim["angle_max"],
                lim["angle_names"],
                "angle",
                "deg",
                t,
                source,
                scale=180.0 / np.pi,
            )
        cones = self.cone_angles(kin)
        for name, (ang, amax) in cones.items():
            self._check_range(
                ang[:, None],
                [0.0],
                [amax],
                [name],
                "cone angle",
                "deg",
                t,
                source,
                scale=180.0 / np.pi,
            )
        self._check_singular(kin.q, t, source, sm=self.singularity_measure(kin.q, kin=kin))

    def screen_limits(self, q, *, threshold: float = 1e-6, margin: float = 1e-7) -> np.ndarray:
        """Which states of sequences q (C, K, nq) may fail :meth:`check_limits`, compiled.

        A conservative screen for long runs (the compiled closed loop checks its states with
        it): each sequence is solved in order, warm-started; a state is False only where
        every stroke, joint angle and cone limit holds with ``margin`` [m or rad] to spare
        and a lower bound of the singularity measure (sqrt(n) ||A^-1||_F, columns scaled) is
        above twice ``threshold``, so only the True states need the exact check. Also True
        where the loop closure does not converge or lands in another assembly mode.

        Returns
        -------
        ndarray (C, K) bool
        """
        from .kernel import params, screen

        q = np.ascontiguousarray(q, dtype=float)
        if q.ndim != 3 or q.shape[2] != self.nq:
            raise InputError(f"q must be (C, K, {self.nq}) sequences, got {q.shape}")
        if self._screen is None:
            lim = self._limits
            cones = lim["cones"]
            ci = np.zeros((len(cones), 3), np.int64)
            cf = np.zeros((len(cones), 16))
            for i, (_, p, c, ap, ac, R0, amax) in enumerate(cones):
                ci[i] = p, c, ap is not None
                if ap is not None:
                    cf[i, :6] = *ap, *ac
                else:
                    cf[i, 6:15] = np.asarray(R0).ravel()
                cf[i, 15] = amax
            lims = (
                lim["stroke_v"].astype(np.int64), lim["stroke_lo"], lim["stroke_hi"],
                lim["angle_v"].astype(np.int64), lim["angle_max"], ci, cf,
            )  # fmt: skip
            self._screen = (params(self), lims)
        (geo, idx), lims = self._screen
        flags = np.zeros(q.shape[:2], dtype=np.bool_)
        return screen(geo, idx, q, *lims, float(threshold), float(margin), flags)

    def cone_angles(self, kin) -> dict:
        """{joint: (angles (N,) [rad], limit [rad])} of the joints with a cone or a spherical
        angle limit: the angle between the cone axes, or a ball's rotation from its
        reference."""
        bm = kin.bodies
        N = bm.R.shape[0]
        out = {}
        for name, p, c, ap, ac, R0, amax in self._limits["cones"]:
            Rp = np.broadcast_to(np.eye(3), (N, 3, 3)) if p < 0 else bm.R[:, p]
            Rc = bm.R[:, c]
            if ap is not None:  # atan2: accurate near 0 and pi, unlike arccos
                a, b = Rp @ ap, Rc @ ac
                ang = np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), dot(a, b))
            else:  # rotation angle of R_p^T R_c R0^T
                E = np.swapaxes(Rp, 1, 2) @ Rc @ R0.T
                sin = 0.5 * np.linalg.norm(
                    np.stack(
                        [E[:, 2, 1] - E[:, 1, 2], E[:, 0, 2] - E[:, 2, 0], E[:, 1, 0] - E[:, 0, 1]],
                        axis=-1,
                    ),
                    axis=-1,
                )
                ang = np.arctan2(sin, 0.5 * (np.trace(E, axis1=1, axis2=2) - 1.0))
            out[name] = (ang, amax)
        return out

    def joint_angles(self, kin) -> dict:
        """Per-axis angles of the revolute and universal tree joints [rad] (MuJoCo ranges)."""
        kt = self.kt
        out = {}
        for k, j in enumerate(self.model.joints):
            if j.type in ("revolute", "universal") and self.model.topology.is_tree[k]:
                b = int(self.model.topology.child[k])
                v0, n = kt.v_first[b], kt.v_count[b]
                out[j.name] = kin.x[:, v0 : v0 + n]
        return out

    def kinematics_table(self, t, kin):
        """The base columns (t, q and derivatives, actuator coordinates) and every scalar
        tree-joint coordinate with its rate (``<joint>`` or ``<joint>_<axis>``)."""
        tb = super().kinematics_table(t, kin)
        kt = self.kt
        for k, j in enumerate(self.model.joints):
            b = int(self.model.topology.child[k])
            if not self.model.topology.is_tree[k] or kt.ball[b] >= 0 or j.actuated:
                continue
            n = kt.v_count[b]
            for i in range(n):
                v = kt.v_first[b] + i
                name = j.name if n == 1 else f"{j.name}_{i + 1}"
                u = "rad" if kt.v_rot[v] else "m"
                what = "angle" if kt.v_rot[v] else "slide"
                tb.add(name, kin.x[:, v], u, f"{what} of joint {j.name} (coordinate {i + 1})")
                tb.add(f"{name}_dot", kin.xd[:, v], f"{u}/s", f"rate of {name}")
        return tb

    def home(self) -> np.ndarray:
        """The home pose q (``[kinematics] home``, else the reference configuration)."""
        return np.array(self.kt.home)

    lazy_paths = True  # path(..., lazy=True) gives a LazyTrajectory

    def path(self, name: str, *, dt: float = 1e-3, **params):
        """A path given in the model file (``[[paths]]``) sampled every ``dt`` [s]; with
        ``lazy=True`` a :class:`~pkmdyn.trajectory.LazyTrajectory` (made block by block)."""
        for p in self.model.paths:
            if p["name"] == name:
                n, motion = file_motion(p, self.nq, dt, self.model.source)
                path = LazyTrajectory(
                    n,
                    dt,
                    (n - 1) * dt,
                    motion,
                    name=name,
                    params={**dict(p), "dt": dt},
                    mechanism=self if params.get("check", True) else None,
                    source=f"path '{name}'",
                )
                return path if params.get("lazy", False) else path.eager()
        known = ", ".join(self.paths) or "none"
        raise InputError(
            f"{self.model.source}: no built-in path '{name}' (paths in the file: {known})"
        )


def _inv_cond(A) -> np.ndarray:
    if A.shape[1] != A.shape[2]:
        return np.ones(A.shape[0])
    n = np.linalg.norm(A, axis=1)
    s = np.linalg.svd(A / np.maximum(n, 1e-300)[:, None, :], compute_uv=False)
    return s[:, -1] / s[:, 0]


def _limits(model, kt) -> dict:
    """Limit data from the file: strokes and angles on tree-joint coordinates, cones."""
    topo = model.topology
    sv, slo, shi, sn, av, amax, an, cones = [], [], [], [], [], [], [], []
    for k, j in enumerate(model.joints):
        p = int(topo.parent[k])
        p = -1 if p == topo.nb else p
        c = int(topo.child[k])
        tree = bool(topo.is_tree[k])
        v0 = kt.v_first[c]
        if (
            tree
            and j.type in ("prismatic", "cylindrical")
            and (j.stroke_min is not None or j.stroke_max is not None)
        ):
            sv.append(v0)
            slo.append(-np.inf if j.stroke_min is None else j.stroke_min)
            shi.append(np.inf if j.stroke_max is None else j.stroke_max)
            sn.append(j.name)
        if j.angle_max is None:
            continue
        if j.cone_parent is not None:
            cones.append((j.name, p, c, j.cone_parent, j.cone_child, None, j.angle_max))
        elif j.type == "spherical":
            Rp = np.eye(3) if p < 0 else kt.ref_R[p]
            R0 = Rp.T @ kt.ref_R[c]
            cones.append((j.name, p, c, None, None, R0, j.angle_max))
        elif tree and j.type in ("revolute", "universal", "cylindrical"):
            first = 1 if j.type == "cylindrical" else 0
            for i in range(first, kt.v_count[c]):
                av.append(v0 + i)
                amax.append(j.angle_max)
                an.append(j.name if kt.v_count[c] - first == 1 else f"{j.name} axis {i + 1}")
    return {
        "stroke_v": np.array(sv, int),
        "stroke_lo": np.array(slo),
        "stroke_hi": np.array(shi),
        "stroke_names": sn,
        "angle_v": np.array(av, int),
        "angle_max": np.array(amax),
        "angle_names": an,
        "cones": cones,
    }


def rank_report(model, kt, st) -> dict:
    """Rank of the loop-closure rows at a configuration (SVD, relative tolerance 1e-9) and
    the statically indeterminate directions: each dependent row's cut joint and the base-frame
    direction of the force or moment it would carry."""
    _, Jc = C.closure_rows(kt, st)
    Jc = Jc[0]
    nr = Jc.shape[0]
    if nr == 0:
        return {"rows": 0, "rank": 0, "redundant": []}
    s = np.linalg.svd(Jc, compute_uv=False)
    tol = 1e-9 * max(s[0], 1e-300)
    rank = int(np.sum(s > tol))
    redundant = []
    if rank < nr:
        kept: list[int] = []
        for i in range(nr):  # greedy: a row that does not raise the rank is dependent
            if np.linalg.matrix_rank(Jc[kept + [i]], tol=tol) > len(kept):
                kept.append(i)
                continue
            c = kt.row_cut[i]
            j = model.joints[kt.cut_joint[c]]
            p = kt.cut_parent[c]
            Rp = np.eye(3) if p < 0 else st.R[0, p]
            n = Rp @ kt.row_n[i]
            if kt.row_rot[i]:
                m = st.R[0, kt.cut_child[c]] @ kt.row_m[i]
                d, kind = np.cross(m, n), "moment about"
            else:
                d, kind = n, "force along"
            d = np.where(np.abs(d) < 1e-12, 0.0, d)
            redundant.append(f"{j.name}: {kind} {np.round(d, 6).tolist()} (base frame)")
    return {"rows": nr, "rank": rank, "redundant": redundant}


MECHANISM = Generic


def check_report(model) -> dict:
    """What ``pkmdyn model check`` prints: mobility by Grübler-Kutzbach and by the rank of
    the loop closure at the reference configuration, the cut joints, the statically
    indeterminate directions, the closure residual at the reference [m or -] and the Newton
    steps from the reference to home.

    Returns
    -------
    dict with keys ``grubler``, ``dof``, ``closure_rows``, ``closure_rank``, ``cut_joints``,
    ``redundant``, ``reference_residual``, ``coordinates``, ``actuators``, ``solver``.
    """
    kt = model.kintree
    mech = Generic(model)
    x0, b0 = mech._start(1)
    st = C.poses(kt, x0, b0)
    F, _ = C.closure_rows(kt, st)
    rank = mech.redundancy["rank"]
    return {
        "model": model.name,
        "source": model.source,
        "bodies": kt.nb,
        "tree_coordinates": kt.nv,
        "grubler": kt.grubler,
        "dof": int(kt.nv - rank),
        "closure_rows": kt.nr,
        "closure_rank": rank,
        "cut_joints": [model.joints[k].name for k in kt.cut_joint],
        "redundant": mech.redundancy["redundant"],
        "reference_residual": float(np.abs(F).max()) if F.size else 0.0,
        "coordinates": [f"{n} [{u}]" for n, u in zip(kt.q_names, kt.q_units, strict=True)],
        "actuators": list(model.actuators),
        "solver": model.topology.problem or "tree method: every reaction determined",
    }

"""A reusable solver object with a choice of backend: ``Solver(model, backend="numba")``.

``Solver.inverse(q, qd, qdd, wrench_ext)`` returns the friction-converged actuator forces (and,
with ``outputs="all"``, every joint's whole wrench) for one pose (1-D arrays) or for N poses
((N, nq) arrays). The ``"numpy"`` backend is the reference (:func:`inverse_dynamics`); the
``"numba"`` backend runs the compiled kernels of :mod:`pkmdyn.solver.compiled` — the model is
lowered once into flat arrays, a workspace is preallocated for single poses, and batches run in
parallel over samples. Mechanisms with a compiled kinematics kernel (:data:`KINEMATICS`: the
3-UPS/UP and the 6-UPS) run kinematics and reactions in one compiled loop; the others compute
the body motion with their numpy kinematics in chunks and feed it to the compiled solve.
Results agree with the numpy backend to round-off (tests/test_compiled.py).

For a servo loop, :meth:`Solver.workspace` makes a :class:`Workspace` once and
:meth:`Solver.inverse_into` / :meth:`Solver.forward_into` fill it without validating or
allocating, bit-identical to the checked calls (tests/test_prepared.py).
"""

from __future__ import annotations

import numpy as np

from .._checks import finite_rows, flag, real_array
from ..errors import ConvergenceError, InputError, SingularityError
from ..mechanisms import BodyMotion, mechanism_for
from ..solver import SolverOptions
from ..solver.reactions import _check_wrench
from .reference import (
    _check_tau_rows,
    _com_jacobian,
    _raise_if_massless,
    _stack_unit_velocities,
    forward_dynamics,
    inverse_dynamics,
)
from .reference import _states as _check_states

__all__ = ["BACKENDS", "Solver", "Workspace"]

BACKENDS = ("numpy", "numba")
OUTPUTS = ("tau", "all")

# _FAILED_POSE: after a pose whose reaction system is singular (info[1] == 1, also set for a
# non-finite result) the loop-closure warm start is cleared: such a pose is where assembly
# branches meet, and continuing from it could stay on the other branch. A friction iteration
# that did not converge (info[1] == 2) keeps it: the kinematics there are sound. Failed
# kinematics (info[1] >= 10) are cleared by the kinematics kernel itself.


try:  # the compiled backend is optional: without numba only backend="numpy" works
    from .._jit import get_num_threads, njit, prange, view
    from ..mechanisms.generic import kernel as _generic_k
    from ..mechanisms.six_ups import kernels as _six_ups_k
    from ..mechanisms.ups_up import kernels as _ups_up_k
    from ..solver.compiled import kernels as _ck

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    HAVE_NUMBA = False


if HAVE_NUMBA:
    _solve_sample = _ck.solve_sample

    #: mechanisms with a compiled kinematics kernel (``mechanisms/<name>/kernels.py``: params,
    #: motion, com_jacobian): name -> (kind code of :func:`_kin_motion`, params)
    KINEMATICS = {
        "ups_up": (0, _ups_up_k.params),
        "six_ups": (1, _six_ups_k.params),
        "generic": (2, _generic_k.params),
    }
    #: info[:, 1] of a kinematics failure: KIN_STATUS + the generic kernel's status code
    KIN_STATUS = 10

    @njit(cache=True)
    def _ks_size(kind, idx):
        """Floats of the kinematics state (warm start) of mechanism ``kind``."""
        if kind == 2:
            return _generic_k.state_size(idx)
        return 1

    @njit(cache=True, inline="always")
    def _motion_views(mot, nb):
        """One sample's body motion Rm (nb, 3, 3), r, v, a, w, wd (nb, 3) as views of the
        first nb 24 entries of ``mot``."""
        return (
            view(mot, 0, (nb, 3, 3)), view(mot, nb * 9, (nb, 3)), view(mot, nb * 12, (nb, 3)),
            view(mot, nb * 15, (nb, 3)), view(mot, nb * 18, (nb, 3)), view(mot, nb * 21, (nb, 3)),
        )  # fmt: skip

    @njit(cache=True)
    def _kin_motion(kind, geo, idx, q, qd, qdd, Rm, r, v, a, w, wd, ks):
        """The ``motion`` kernel of mechanism ``kind`` (:data:`KINEMATICS`): every body's
        motion for one sample into Rm (nb, 3, 3), r, v, a, w, wd (nb, 3), base frame, SI;
        ``ks`` (:func:`_ks_size`) is the warm start. Returns 0 or a kinematics status."""
        if kind == 0:
            _ups_up_k.motion(geo, idx, q, qd, qdd, Rm, r, v, a, w, wd)
        elif kind == 1:
            _six_ups_k.motion(geo, idx, q, qd, qdd, Rm, r, v, a, w, wd)
        else:
            return _generic_k.motion(geo, idx, q, qd, qdd, Rm, r, v, a, w, wd, ks)
        return 0

    @njit(cache=True)
    def _kin_jacobian(kind, geo, idx, q, body, Jcom, ks):
        """The ``com_jacobian`` kernel of mechanism ``kind``: Jcom (nb, 6, nq) at q (the
        generic kernel's at the configuration of the last ``_kin_motion`` call)."""
        if kind == 0:
            _ups_up_k.com_jacobian(geo, idx, q, body, Jcom)
        elif kind == 1:
            _six_ups_k.com_jacobian(geo, idx, q, body, Jcom)
        else:
            _generic_k.com_jacobian(geo, idx, q, body, Jcom, ks)

    @njit(cache=True, parallel=True)
    def _batch_composed(
        dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local, fric_i, fric_local,
        law, cut_i, cut_local, body, gravity, opts, kind, geo, idx,
        q, qd, qdd, wext, has_ext, friction, tau_out, W_out, want_W, info, nchunk,
    ):  # fmt: skip
        """Compiled kinematics (mechanism ``kind``) and the reaction solve of N samples, in
        parallel blocks."""
        N = q.shape[0]
        nb = dims[0]
        nchunk = max(1, min(N, nchunk))
        ext_all = wext.shape[0] == N
        for ci in prange(nchunk):
            wk = np.zeros(dims[7])
            Rm = np.zeros((nb, 3, 3))
            r = np.zeros((nb, 3))
            v = np.zeros((nb, 3))
            a = np.zeros((nb, 3))
            w = np.zeros((nb, 3))
            wd = np.zeros((nb, 3))
            ks = np.zeros(_ks_size(kind, idx))
            lo = ci * N // nchunk
            hi = (ci + 1) * N // nchunk
            for i in range(lo, hi):
                st = _kin_motion(kind, geo, idx, q[i], qd[i], qdd[i], Rm, r, v, a, w, wd, ks)
                if st != 0:
                    info[i, 1] = KIN_STATUS + st
                    continue
                _solve_sample(
                    dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local, fric_i,
                    fric_local, law, cut_i, cut_local, body, gravity, opts,
                    Rm, r, v, a, w, wd, wext[i if ext_all else 0], has_ext, friction, wk,
                    tau_out[i], W_out[i if want_W else 0], want_W, info[i],
                )  # fmt: skip
                if info[i, 1] != 0 and info[i, 1] != 2:  # see _FAILED_POSE
                    ks[0] = 0.0

else:  # pragma: no cover
    KINEMATICS = {}


if HAVE_NUMBA:  # forward dynamics: kinematics at (q, qd, 0) and at the nq unit velocities
    from ..solver.compiled import forward as _cf

    @njit(cache=True)
    def fd_composed(
        dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local, fric_i, fric_local,
        law, cut_i, cut_local, body, gravity, opts, cmat, gsel, fopts, kind, geo, idx,
        q, qd, tau, wext, has_ext, friction, s, mot, Jcom, wk, qdd_out, info,
    ):  # fmt: skip
        """Forward dynamics of one sample (compiled kinematics of mechanism ``kind``): the body
        motion at (q, qd, qdd = 0), the COM Jacobians from the velocity part of the kinematics
        at the nq unit velocities, the compiled forward solve. ``mot`` (2 nb 24 + 2 nq + the
        kinematics state) scratch; s (nf,) warm start in, solution out."""
        nb = dims[0]
        n = q.shape[0]
        Rm, r, v, a, w, wd = _motion_views(mot, nb)
        zero = mot[nb * 24 : nb * 24 + n]
        for i in range(n):
            zero[i] = 0.0
        ks = mot[nb * 48 + 2 * n :]
        st = _kin_motion(kind, geo, idx, q, qd, zero, Rm, r, v, a, w, wd, ks)
        if st != 0:
            info[1] = KIN_STATUS + st
            return
        # COM Jacobians: the velocity part of the kinematics at the nq unit velocities
        _kin_jacobian(kind, geo, idx, q, body, Jcom, ks)
        _cf.forward_sample(
            dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local, fric_i,
            fric_local, law, cut_i, cut_local, body, gravity, opts, cmat, gsel, fopts,
            Rm, r, v, a, w, wd, Jcom, tau, wext, has_ext, friction, s, wk, qdd_out, info,
        )  # fmt: skip

    @njit(cache=True, parallel=True)
    def _fd_batch_composed(
        dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local, fric_i, fric_local,
        law, cut_i, cut_local, body, gravity, opts, cmat, gsel, fopts, kind, geo, idx,
        q, qd, tau, wext, has_ext, friction, s, qdd_out, info, ws, nchunk,
    ):  # fmt: skip
        """:func:`fd_composed` over N samples in parallel blocks (tau, wext (N or 1, ...))."""
        N = q.shape[0]
        nb = dims[0]
        n = q.shape[1]
        nchunk = max(1, min(N, nchunk))
        tau_all = tau.shape[0] == N
        ext_all = wext.shape[0] == N
        for ci in prange(nchunk):
            wk = np.zeros(ws)
            mot = np.zeros(nb * 48 + 2 * n + _ks_size(kind, idx))
            Jcom = np.zeros((nb, 6, n))
            lo = ci * N // nchunk
            hi = (ci + 1) * N // nchunk
            for i in range(lo, hi):
                it = i if tau_all else 0
                ie = i if ext_all else 0
                fd_composed(
                    dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local, fric_i,
                    fric_local, law, cut_i, cut_local, body, gravity, opts, cmat, gsel, fopts,
                    kind, geo, idx, q[i], qd[i], tau[it], wext[ie], has_ext, friction, s[i],
                    mot,
                    Jcom, wk, qdd_out[i], info[i],
                )  # fmt: skip
                if info[i, 1] != 0 and info[i, 1] != 2:  # see _FAILED_POSE
                    mot[nb * 48 + 2 * n] = 0.0

    # ---- single-pose entry points on the packed model (lower.pack): a dozen arguments
    # instead of ~40, so that a servo-loop call is not dominated by numba's dispatch

    @njit(cache=True)
    def _inv_single_packed(fb, ib, kind, q, qd, qdd, wext, flags, work, tau_out, W_out, info):
        """Compiled kinematics (mechanism ``kind``) and the reaction solve of one sample on
        the blobs; flags: 1 external wrench, 2 friction, 4 all wrenches; ``work`` = motion
        (nb 24) + solver workspace. A non-finite tau sets status 1."""
        (
            dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local, fric_i,
            fric_local, law, cut_i, cut_local, body, gravity, opts,
        ) = _ck.unpack(fb, ib)  # fmt: skip
        geo, idx = _ck.unpack_kin(fb, ib)
        nb = dims[0]
        ml = nb * 24 + _ks_size(kind, idx)
        mot = work[:ml]
        Rm, r, v, a, w, wd = _motion_views(mot, nb)
        st = _kin_motion(kind, geo, idx, q, qd, qdd, Rm, r, v, a, w, wd, mot[nb * 24 :])
        if st != 0:
            info[1] = KIN_STATUS + st
        else:
            _solve_sample(
                dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local, fric_i,
                fric_local, law, cut_i, cut_local, body, gravity, opts, Rm, r, v, a, w, wd,
                wext, (flags & 1) != 0, (flags & 2) != 0, work[ml:], tau_out, W_out,
                (flags & 4) != 0, info,
            )  # fmt: skip
        if info[1] == 0:
            for i in range(tau_out.shape[0]):
                if not np.isfinite(tau_out[i]):
                    info[1] = 1
        if info[1] != 0 and info[1] != 2:  # see _FAILED_POSE
            mot[nb * 24] = 0.0

    @njit(cache=True)
    def _fd_single_packed(fb, ib, kind, q, qd, tau, wext, flags, s, work, qdd_out, info):
        """:func:`fd_composed` on the blobs; flags: 1 external wrench, 2 friction, 8 start the
        friction scalars s from zero; ``work`` = motion + COM Jacobians + workspace. A
        non-finite qdd sets status 1."""
        (
            dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local, fric_i,
            fric_local, law, cut_i, cut_local, body, gravity, opts,
        ) = _ck.unpack(fb, ib)  # fmt: skip
        cmat, gsel, fopts = _ck.unpack_fd(fb, ib)
        geo, idx = _ck.unpack_kin(fb, ib)
        nb = dims[0]
        n = q.shape[0]
        ml = nb * 48 + 2 * n + _ks_size(kind, idx)
        mot = work[:ml]
        Jcom = view(work, ml, (nb, 6, n))
        wk = work[ml + nb * 6 * n :]
        if flags & 8:
            for i in range(s.shape[0]):
                s[i] = 0.0
        fd_composed(
            dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local, fric_i,
            fric_local, law, cut_i, cut_local, body, gravity, opts, cmat, gsel, fopts, kind,
            geo, idx, q, qd, tau, wext, (flags & 1) != 0, (flags & 2) != 0, s, mot, Jcom, wk,
            qdd_out, info,
        )  # fmt: skip
        if info[1] == 0:
            for i in range(qdd_out.shape[0]):
                if not np.isfinite(qdd_out[i]):
                    info[1] = 1
        if info[1] != 0 and info[1] != 2:  # see _FAILED_POSE
            mot[nb * 48 + 2 * n] = 0.0
        if info[1] != 0:  # a warm-started next call starts from zero
            for i in range(s.shape[0]):
                s[i] = 0.0

    # ---- the prepared calls (Solver.inverse_into / forward_into): the packed entry points
    # behind a length check that costs nanoseconds and keeps a wrong-length array from being
    # read past its end; their dispatchers are closed to new types after the first call
    # (Workspace), so a call never compiles in a servo loop

    @njit(cache=True)
    def _inv_prepared(fb, ib, q, qd, qdd, wext, flags, work, tau_out, W_out, info):
        """:func:`_inv_single_packed` if q, qd, qdd have nq entries and wext 6, else status
        :data:`STATUS_SHAPE`; returns the status. The kinematics' kind and nq are read from
        the blob's header (:func:`~pkmdyn.solver.compiled.pack`): each argument of a call from
        Python costs numba's dispatch about 50 ns."""
        kind, nq = ib[14], ib[15]
        if q.shape[0] != nq or qd.shape[0] != nq or qdd.shape[0] != nq or wext.shape[0] != 6:
            info[1] = STATUS_SHAPE
            return info[1]
        _inv_single_packed(fb, ib, kind, q, qd, qdd, wext, flags, work, tau_out, W_out, info)
        return info[1]

    @njit(cache=True)
    def _fd_prepared(fb, ib, q, qd, tau, wext, flags, s, work, qdd_out, info):
        """:func:`_fd_single_packed` if q, qd have nq entries, tau na and wext 6, else status
        :data:`STATUS_SHAPE`; returns the status (as :func:`_inv_prepared`)."""
        kind, nq = ib[14], ib[15]
        if (
            q.shape[0] != nq or qd.shape[0] != nq or tau.shape[0] != ib[5]
            or wext.shape[0] != 6
        ):  # fmt: skip
            info[1] = STATUS_SHAPE
            return info[1]
        _fd_single_packed(fb, ib, kind, q, qd, tau, wext, flags, s, work, qdd_out, info)
        return info[1]

else:  # pragma: no cover
    KINEMATICS = {}

#: info[1] of a prepared call whose input arrays have the wrong length
STATUS_SHAPE = 9


class Solver:
    """Inverse dynamics of one model with a chosen backend, built once and reused.

    Parameters
    ----------
    model : Model
    backend : {"numpy", "numba"}
        ``"numpy"``: the reference :func:`pkmdyn.inverse_dynamics`. ``"numba"``: the compiled
        kernels (needs numba; the first call of a new process loads them from the on-disk
        cache, or compiles them once, ~20 s, if there is none).
    options : SolverOptions, optional
        Tolerances (``atol_tau`` [N], ``rtol``, ``max_iter``, ``eps``); the compiled backend
        always uses the spanning-tree elimination (the same solution as ``method="full"``).
    laws : dict joint name -> FrictionLaw, optional
        Friction laws (default: the model's). The compiled backend supports CoulombViscous and
        Stribeck with the whole-force load; anything else raises InputError at construction.
    newton : bool
        Compiled backend: solve the friction fixed point by Newton's method on the friction
        scalars instead of substitution (same fixed point).
    chunk : int
        Samples per block for mechanisms without a compiled kinematics kernel and for the
        numpy backend.
    kinematics : {"auto", "numpy"}
        Compiled backend: ``"auto"`` uses the mechanism's compiled kinematics kernel when it
        has one; ``"numpy"`` always computes the body motion with the numpy mechanism (in
        blocks of ``chunk``) and feeds it to the compiled solve.

    Raises
    ------
    InputError
        Unknown backend; numba missing; a law or option the compiled kernel does not support.
    """

    def __init__(
        self,
        model,
        backend: str = "numpy",
        options: SolverOptions | None = None,
        *,
        laws=None,
        newton: bool = False,
        chunk: int = 4096,
        kinematics: str = "auto",
    ) -> None:
        if backend not in BACKENDS:
            raise InputError(f"unknown backend '{backend}' (known: {', '.join(BACKENDS)})")
        if options is not None and not isinstance(options, SolverOptions):
            raise InputError(f"options must be a SolverOptions, got {type(options).__name__}")
        if not (isinstance(chunk, int) and not isinstance(chunk, bool) and chunk >= 1):
            raise InputError(f"chunk must be an integer >= 1, got {chunk!r}")
        newton = flag(newton, "newton")
        if kinematics not in ("auto", "numpy"):
            raise InputError(f"kinematics must be 'auto' or 'numpy', got {kinematics!r}")
        self.model = model
        self.backend = backend
        self.options = options
        self.laws = laws
        self.chunk = chunk
        self.mech = mechanism_for(model)
        self.nq, self.na, self.nj = self.mech.nq, model.topology.n_act, model.topology.nj
        self._zero6 = np.zeros(6)
        if backend == "numba":
            from ..solver import compiled

            if model.forces:
                raise InputError(
                    f"model '{model.name}' has force elements ({len(model.forces)}): force "
                    "elements run on backend='numpy'"
                )

            if not HAVE_NUMBA:
                raise InputError(
                    "backend 'numba' needs numba (pip install 'numba>=0.59'); use backend='numpy'"
                )
            low = compiled.with_newton(compiled.lower(model, options, laws), newton)
            self._low = low
            self._args = low.args()
            self._k = _ck
            comp = KINEMATICS.get(model.mechanism) if kinematics == "auto" else None
            #: compiled kinematics (kind, geo, idx) of the mechanism, or None (numpy kinematics)
            self._kin = None
            self._packed = None
            if comp is not None:
                kind, params = comp
                geo, idx = params(self.mech)
                self._kin = (np.int64(kind), geo, idx)
                self._packed = compiled.pack(low, kin=(geo, idx), kind=kind, nq=self.nq)
            nb = low.nb
            # single-pose workspace: motion, solver scratch, info, a zero wrench
            nks = 1 if self._kin is None else int(_ks_size(self._kin[0], self._kin[2]))
            self._nks = nks
            self._mot = np.zeros(nb * 24 + nks)
            self._wk = np.zeros(int(low.dims[7]))
            self._work = np.zeros(nb * 24 + nks + int(low.dims[7]))
            self._info = np.zeros(3, dtype=np.int64)
            self._Wdummy = np.zeros((self.nj, 6))
            self._Wdummy_b = np.zeros((1, self.nj, 6))
            self._nchunk = 8 * get_num_threads()

    @property
    def nbytes_model(self) -> int:
        """Bytes of the lowered model arrays (compiled backend) [B]."""
        return self._low.nbytes if self.backend == "numba" else 0

    # ------------------------------------------------------------------------------------
    def inverse(self, q, qd, qdd, wrench_ext=None, *, friction: bool = True, outputs="tau"):
        """Friction-converged actuator forces (and every joint's whole wrench).

        Parameters
        ----------
        q, qd, qdd : array_like (nq,) or (N, nq)
            Generalised coordinates in the mechanism's units and their first and second time
            derivatives; 1-D for one pose.
        wrench_ext : array_like (6,) or (N, 6), optional
            External wrench on the model's load body at its origin, base frame [N, N·m].
        friction : bool
            Iterate the load-dependent friction (False: frictionless).
        outputs : {"tau", "all"}
            ``"tau"``: actuator forces only; ``"all"``: also every joint's whole wrench.

        Returns
        -------
        tau : ndarray (na,) or (N, na) [N]
            With ``outputs="all"`` the tuple (tau, wrench), wrench (nj, 6) or (N, nj, 6)
            [N, N·m] (parent on child at the joint centre, base frame, friction included).

        Raises
        ------
        InputError, SingularityError, ConvergenceError
        """
        if outputs not in OUTPUTS:
            raise InputError(f"outputs must be one of {OUTPUTS}, got {outputs!r}")
        want_W = outputs == "all"
        friction = flag(friction, "friction")
        q = real_array(q, "q")
        if q.ndim == 1:
            return self._single_pose(q, qd, qdd, wrench_ext, friction, want_W)
        return self._batch_poses(q, qd, qdd, wrench_ext, friction, want_W)

    # ------------------------------------------------------------------------------------
    def _check_pose(self, name, x):
        a = real_array(x, name)
        if a.shape != (self.nq,):
            like = "" if name == "q" else " (q is one pose)"
            raise InputError(
                f"{name} must have shape ({self.nq},) for one pose of mechanism "
                f"'{self.mech.name}'{like}, got {a.shape}"
            )
        return a

    def _single_pose(self, q, qd, qdd, wrench_ext, friction, want_W):
        q = self._check_pose("q", q)
        qd = self._check_pose("qd", qd)
        qdd = self._check_pose("qdd", qdd)
        has_ext = wrench_ext is not None
        we = self._zero6 if not has_ext else real_array(wrench_ext, "wrench_ext")
        if we.shape != (6,):
            raise InputError(f"wrench_ext must have shape (6,) for one pose, got {we.shape}")
        if self.backend == "numpy":
            res = self._numpy(q[None], qd[None], qdd[None], we if has_ext else None, friction)
            return (res.tau[0], res.wrench[0]) if want_W else res.tau[0]
        tau = np.empty(self.na)
        W = np.empty((self.nj, 6)) if want_W else self._Wdummy
        info = self._info
        if self._packed is not None:
            flags = (1 if has_ext else 0) | (2 if friction else 0) | (4 if want_W else 0)
            fb, ib = self._packed
            _inv_single_packed(
                fb, ib, self._kin[0], q, qd, qdd, we, flags, self._work, tau, W, info
            )
            if info[1] != 0:
                self._raise(info[None], np.array([0]), q[None], qd[None], qdd[None], we[None])
            return (tau, W) if want_W else tau
        else:
            bm = self.mech.inverse(q[None], qd[None], qdd[None]).bodies
            self._k.solve_sample(
                *self._args, bm.R[0], bm.r[0], bm.v[0], bm.a[0], bm.w[0], bm.wd[0], we,
                has_ext, bool(friction), self._wk, tau, W, want_W, info,
            )  # fmt: skip
        if info[1] != 0 or not np.isfinite(tau).all():
            self._raise(info[None], np.array([0]), q[None], qd[None], qdd[None], we[None])
        return (tau, W) if want_W else tau

    def _states(self, **named):
        """The batch states, checked as the numpy backend checks them (the same messages)."""
        return _check_states(self.mech, named)

    def _numpy(self, q, qd, qdd, we, friction):
        return inverse_dynamics(
            self.model,
            q,
            qd,
            qdd,
            wrench_ext=we,
            friction=friction,
            laws=self.laws,
            options=self.options,
            chunk=min(self.chunk, 256),
        )

    def _batch_poses(self, q, qd, qdd, wrench_ext, friction, want_W):
        q, qd, qdd = self._states(q=q, qd=qd, qdd=qdd)
        N = q.shape[0]
        has_ext = wrench_ext is not None
        if has_ext:
            we = _check_wrench(wrench_ext, N)
            we2 = we[None] if we.ndim == 1 else we
        else:
            we2 = self._zero6[None]
        if self.backend == "numpy":
            res = self._numpy(q, qd, qdd, we if has_ext else None, friction)
            return (res.tau, res.wrench) if want_W else res.tau
        tau = np.empty((N, self.na))
        W = np.empty((N, self.nj, 6)) if want_W else self._Wdummy_b
        info = np.zeros((N, 3), dtype=np.int64)
        if self._kin is not None:
            _batch_composed(
                *self._args, *self._kin, q, qd, qdd, we2, has_ext, bool(friction), tau, W,
                want_W, info, self._nchunk,
            )  # fmt: skip
        else:
            step = self.chunk
            for a in range(0, N, step):
                b = min(a + step, N)
                bm = self.mech.inverse(q[a:b], qd[a:b], qdd[a:b]).bodies
                self._k.batch_motion(
                    *self._args, bm.R, bm.r, bm.v, bm.a, bm.w, bm.wd,
                    we2 if we2.shape[0] == 1 else we2[a:b], has_ext, bool(friction), tau[a:b],
                    W[a:b] if want_W else W, want_W, info[a:b], self._nchunk,
                )  # fmt: skip
        bad = info[:, 1] != 0
        if bad.any() or not np.isfinite(tau).all():
            self._raise(info, np.flatnonzero(bad | ~np.isfinite(tau).all(axis=1)), q, qd, qdd, we2)
        return (tau, W) if want_W else tau

    # ------------------------------------------------------------------------------------
    def forward(self, q, qd, tau, wrench_ext=None, *, friction: bool = True, out=None):
        """Generalised accelerations from the actuator forces (forward dynamics, friction
        converged), one pose or N poses.

        The friction fixed point is solved as in :func:`pkmdyn.forward_dynamics` (Newton's
        method unless ``options.newton`` is False; tolerances ``options.atol_qdd`` and
        ``options.rtol`` on qdd), starting from zero friction.

        Parameters
        ----------
        q, qd : array_like (nq,) or (N, nq)
            State in the mechanism's units (e.g. [rad, rad, m]) and its rate (per s).
        tau : array_like (na,) or (N, na)
            Actuator forces [N] (one row for all poses, or one per pose).
        wrench_ext : array_like (6,) or (N, 6), optional
            External wrench on the model's load body at its origin, base frame [N, N·m].
        friction : bool
            Include the load-dependent friction (the Solver's laws, e.g. a plant's).
        out : ndarray (nq,), optional
            One pose: write qdd here and return it (float64, C-contiguous, writeable; no
            allocation on the compiled backend).

        Returns
        -------
        qdd : ndarray (nq,) or (N, nq)
            Generalised accelerations [units of q per s²].

        Raises
        ------
        InputError, SingularityError, ConvergenceError
            Bad arguments; a singular reaction system or loop closure; a friction iteration
            that does not converge.
        ModelError
            The mass matrix is singular at the failing pose (a model without mass).
        """
        friction = flag(friction, "friction")
        q = real_array(q, "q")
        if out is not None:
            if q.ndim != 1:
                raise InputError("out: for one pose only (q of shape (nq,)); a batch allocates")
            if not (
                isinstance(out, np.ndarray)
                and out.dtype == np.float64
                and out.shape == (self.nq,)
                and out.flags.c_contiguous
                and out.flags.writeable
            ):
                raise InputError(
                    f"out must be a writeable C-contiguous float64 ndarray of shape ({self.nq},), "
                    f"got {type(out).__name__} {getattr(out, 'dtype', '')} "
                    f"{getattr(out, 'shape', '')}"
                )
        if self.backend == "numpy":
            qdd = self._forward_numpy(q, qd, tau, wrench_ext, friction)
            if out is None:
                return qdd
            out[:] = qdd
            return out
        self._fd_setup()
        if q.ndim == 1:
            return self._forward_single(q, qd, tau, wrench_ext, friction, out)
        return self._forward_batch(q, qd, tau, wrench_ext, friction)

    def _forward_numpy(self, q, qd, tau, wrench_ext, friction):
        single = q.ndim == 1
        if single:
            q = self._check_pose("q", q)
            qd = self._check_pose("qd", qd)[None]
            tau = self._check_tau(tau)
            if wrench_ext is not None:
                wrench_ext = self._check_we(wrench_ext)
        fwd = forward_dynamics(
            self.model,
            q[None] if single else q,
            qd,
            tau,
            wrench_ext=wrench_ext,
            friction=friction,
            laws=self.laws,
            options=self.options,
        )
        return fwd.qdd[0] if single else fwd.qdd

    def _fd_setup(self) -> None:
        if getattr(self, "_fd", None) is not None:
            return
        from ..solver.compiled import forward as cf
        from ..solver.compiled import pack as compiled_pack

        opt = self.options or SolverOptions()
        self._fd_extra = cf.forward_arrays(self._low, opt)
        ws = cf.forward_workspace_size(self._low.dims)
        nb, n = self._low.nb, self.nq
        comp = (fd_composed, _fd_batch_composed) if self._kin is not None else None
        self._fd = (cf, comp, ws)
        self._fd_wk = np.zeros(ws)
        self._fd_mot = np.zeros(nb * 48 + 2 * n + self._nks)
        self._fd_J = np.zeros((nb, 6, n))
        self._fd_s = np.zeros(self._low.nf)
        self._fd_info = np.zeros(2, dtype=np.int64)
        self._fd_packed = self._fd_keep = None
        if comp is not None:
            kind, kin = int(self._kin[0]), self._kin[1:]
            self._fd_packed = compiled_pack(self._low, self._fd_extra, kin, kind=kind, nq=self.nq)
            # the warm-started workspaces': Newton's factorisation kept from call to call
            extra = cf.forward_arrays(self._low, opt, keep=True)
            self._fd_keep = compiled_pack(self._low, extra, kin, kind=kind, nq=self.nq)
            self._fd_work = np.zeros(nb * 48 + 2 * n + self._nks + nb * 6 * n + ws)

    def _forward_single(self, q, qd, tau, wrench_ext, friction, out):
        # finiteness is checked only when the kernel fails (a NaN input makes qdd NaN, which
        # fails): the same errors, without two isfinite passes on every servo-loop call
        q = self._check_pose("q", q)
        qd = self._check_pose("qd", qd)
        tau = self._check_tau(tau, finite=False)
        has_ext = wrench_ext is not None
        we = self._zero6 if not has_ext else self._check_we(wrench_ext, finite=False)
        qdd = np.empty(self.nq) if out is None else out
        info = self._fd_info
        if self._fd_packed is not None:
            fb, ib = self._fd_packed
            flags = (1 if has_ext else 0) | (2 if friction else 0) | 8
            _fd_single_packed(
                fb, ib, self._kin[0], q, qd, tau, we, flags, self._fd_s, self._fd_work, qdd, info
            )
            if info[1] != 0:
                self._fd_inputs_finite(tau, we)
                self._raise_fd(info[None], np.array([0]), q[None], qd[None], we[None])
            return qdd
        cf, comp, _ = self._fd
        s = self._fd_s
        s[:] = 0.0
        info = self._fd_info
        if comp is not None:
            comp[0](
                *self._args, *self._fd_extra, *self._kin, q, qd, tau, we, has_ext,
                bool(friction), s, self._fd_mot, self._fd_J, self._fd_wk, qdd, info,
            )  # fmt: skip
        else:
            bias, J = self._fd_motion(q[None], qd[None])
            cf.forward_sample(
                *self._args, *self._fd_extra, bias.R[0], bias.r[0], bias.v[0], bias.a[0],
                bias.w[0], bias.wd[0], J[0], tau, we, has_ext, bool(friction), s, self._fd_wk,
                qdd, info,
            )  # fmt: skip
        if info[1] != 0 or not np.isfinite(qdd).all():
            self._fd_inputs_finite(tau, we)
            self._raise_fd(info[None], np.array([0]), q[None], qd[None], we[None])
        return qdd

    def _check_tau(self, tau, finite=True):
        """Actuator forces (na,) of one pose [N], finite unless ``finite`` is False."""
        tau = real_array(tau, "tau", f"({self.na},) [N]")
        if tau.shape != (self.na,):
            raise InputError(f"tau must have shape ({self.na},) for one pose, got {tau.shape}")
        if finite:
            self._fd_inputs_finite(tau, None)
        return tau

    def _check_we(self, wrench_ext, finite=True):
        """External wrench (6,) of one pose [N, N·m], finite unless ``finite`` is False."""
        we = real_array(wrench_ext, "wrench_ext")
        if we.shape != (6,):
            raise InputError(f"wrench_ext must have shape (6,) for one pose, got {we.shape}")
        if finite:
            self._fd_inputs_finite(None, we)
        return we

    @staticmethod
    def _fd_inputs_finite(tau, we) -> None:
        """InputError naming ``tau`` or ``wrench_ext`` (one pose) if it is not finite."""
        for name, x in (("tau", tau), ("wrench_ext", we)):
            if x is not None and not np.isfinite(x).all():
                raise InputError(f"{name}: values must be finite, got {np.asarray(x).tolist()}")

    def _fd_motion(self, q, qd):
        """Numpy kinematics of N poses: body motion at (q, qd, 0) and COM Jacobians."""
        N, n = q.shape
        qs, qds = _stack_unit_velocities(q)
        bm = self.mech.inverse(
            np.vstack([q, qs]), np.vstack([qd, qds]), np.zeros((N * (n + 1), n))
        ).bodies
        fields = ("R", "r", "v", "a", "w", "wd")
        bias = BodyMotion(*(np.ascontiguousarray(getattr(bm, f)[:N]) for f in fields))
        unit = BodyMotion(*(getattr(bm, f)[N:] for f in fields))
        J = np.ascontiguousarray(_com_jacobian(self.model, unit, N, n))
        return bias, J

    def _forward_batch(self, q, qd, tau, wrench_ext, friction):
        q, qd = self._states(q=q, qd=qd)
        N = q.shape[0]
        tau = _check_tau_rows(tau, N, self.na)
        tau2 = tau[None] if tau.ndim == 1 else tau
        has_ext = wrench_ext is not None
        if has_ext:
            we = _check_wrench(wrench_ext, N)
            we2 = we[None] if we.ndim == 1 else we
        else:
            we2 = self._zero6[None]
        cf, comp, ws = self._fd
        qdd = np.empty((N, self.nq))
        s = np.zeros((N, self._low.nf))
        info = np.zeros((N, 2), dtype=np.int64)
        if comp is not None:
            comp[1](
                *self._args, *self._fd_extra, *self._kin, q, qd, tau2, we2, has_ext,
                bool(friction), s, qdd, info, ws, self._nchunk,
            )  # fmt: skip
        else:
            for a in range(0, N, self.chunk):
                b = min(a + self.chunk, N)
                bias, J = self._fd_motion(q[a:b], qd[a:b])
                cf.forward_batch(
                    *self._args, *self._fd_extra, bias.R, bias.r, bias.v, bias.a, bias.w,
                    bias.wd, J, tau2 if tau2.shape[0] == 1 else tau2[a:b],
                    we2 if we2.shape[0] == 1 else we2[a:b], has_ext, bool(friction), s[a:b],
                    qdd[a:b], info[a:b], ws, self._nchunk,
                )  # fmt: skip
        bad = (info[:, 1] != 0) | ~np.isfinite(qdd).all(axis=1)
        if bad.any():
            self._raise_fd(info, np.flatnonzero(bad), q, qd, we2)
        return qdd

    def _raise_fd(self, info, where, q, qd, we):
        for name, x in (("q", q), ("qd", qd), ("wrench_ext", we)):
            finite_rows(x, name)
        k = int(where[0]) if where.size else 0
        _raise_kinematics(info[k, 1], f"forward dynamics at sample {k}")
        if info[k, 1] == 2:
            opt = self.options or SolverOptions()
            raise ConvergenceError(
                f"forward dynamics: friction iteration did not converge at sample {k} after "
                f"{opt.max_iter} iterations (tolerance {opt.atol_qdd:g} + {opt.rtol:g} "
                "relative); friction coefficients too large?"
            )
        _raise_if_massless(self.model, q[k : k + 1], "forward dynamics", k0=k)
        raise SingularityError(f"forward dynamics: reaction system singular at sample {k}")

    def _raise(self, info, where, q, qd, qdd, we):
        for name, x in (("q", q), ("qd", qd), ("qdd", qdd), ("wrench_ext", we)):
            finite_rows(x, name)
        k = int(where[0]) if where.size else 0
        _raise_kinematics(info[k, 1], f"inverse dynamics at sample {k}")
        if info[k, 1] == 2:
            opt = self.options or SolverOptions()
            raise ConvergenceError(
                f"friction iteration did not converge at sample {k} after {opt.max_iter} "
                f"iterations (tolerance {opt.atol_tau:g} + {opt.rtol:g} relative); friction "
                "coefficients too large?"
            )
        raise SingularityError(f"reaction system singular at sample {k}")

    # ------------------------------------------------------------------------------------
    # the prepared calls (a servo loop's: no allocation, no validation per call)
    def workspace(
        self, *, friction: bool = True, outputs: str = "all", warm_start: bool = False
    ) -> Workspace:
        """A workspace for :meth:`inverse_into` and :meth:`forward_into`, made once.

        Like MuJoCo's ``MjData``: the packed model, every buffer and the result arrays are
        allocated here, the options checked here, and the compiled entry points loaded (from
        the disk cache, or compiled once), so that the calls do not allocate, validate or
        compile. The workspace keeps its own warm start (the loop-closure configuration of
        the generic kinematics), separate from the checked calls' and from other workspaces';
        use one workspace per loop.

        Parameters
        ----------
        friction : bool
            Iterate the load-dependent friction in both calls (False: frictionless).
        outputs : {"tau", "all"}
            :meth:`inverse_into` fills ``ws.wrench`` too with ``"all"``.
        warm_start : bool
            :meth:`forward_into` starts the friction iteration from the previous call's
            friction scalars and Newton factorisation, as MuJoCo's ``mj_forward`` starts from
            ``qacc_warmstart`` (the compiled closed loop does the same): fewer Newton steps
            along a path (lomp 6 -> 4), and its results equal :meth:`forward`'s to the friction
            tolerance (``atol_qdd + rtol |qdd|`` of :class:`~pkmdyn.solver.SolverOptions`)
            instead of bit for bit. After a failing call the next one starts from zero.
            :meth:`inverse_into` is not affected, nor a workspace that is not ``compiled``
            (it runs the checked calls).

        Returns
        -------
        Workspace

        Raises
        ------
        InputError
            An unknown ``outputs``.
        """
        if outputs not in OUTPUTS:
            raise InputError(f"outputs must be one of {OUTPUTS}, got {outputs!r}")
        return Workspace(
            self, flag(friction, "friction"), outputs == "all", flag(warm_start, "warm_start")
        )

    def inverse_into(self, ws, q, qd, qdd, wrench_ext=None) -> None:
        """:meth:`inverse` for one pose into ``ws.tau`` [N] (and ``ws.wrench`` [N, N·m]).

        The prepared call of a servo loop: no allocation and no input validation. It does not
        check finiteness or dtypes, and arrays are not converted: pass float64 C-contiguous
        arrays (a length other than nq or 6, the one thing checked, in compiled code, raises
        InputError; anything else is converted on each call, which allocates). The results
        are bit-identical to ``inverse(q, qd, qdd, wrench_ext, friction=ws.friction,
        outputs=ws.outputs)`` after the same sequence of calls, and a failing pose raises the
        same errors. ``ws.tau`` and ``ws.wrench`` are overwritten by the next call: copy what
        you keep. With the numpy backend, or a mechanism without compiled kinematics, the call
        runs the checked :meth:`inverse` and copies (same results, no speed gain).

        Parameters
        ----------
        ws : Workspace
            From :meth:`workspace` of this Solver.
        q, qd, qdd : ndarray (nq,) float64
            State in the mechanism's units (e.g. [rad, rad, m]) and its first and second time
            derivatives (per s, per s²).
        wrench_ext : ndarray (6,) float64, optional
            External wrench on the model's load body at its origin, base frame [N, N·m].

        Raises
        ------
        InputError, SingularityError, ConvergenceError
            As :meth:`inverse` (only when the pose fails).
        """
        if getattr(ws, "_solver", None) is not self:
            self._check_ws(ws)
        if not ws._fast:
            res = self.inverse(q, qd, qdd, wrench_ext, friction=ws.friction, outputs=ws.outputs)
            if ws._want_W:
                ws.tau[:] = res[0]
                ws.wrench[:] = res[1]
            else:
                ws.tau[:] = res
            return
        if wrench_ext is None:
            we, flags = ws._zero6, ws._flags
        else:
            we, flags = wrench_ext, ws._flags | 1
        try:
            st = _inv_prepared(
                ws._fb, ws._ib, q, qd, qdd, we, flags, ws._work, ws.tau, ws.wrench, ws.info
            )
        except TypeError:  # not float64 C-contiguous arrays: converted (allocates)
            n = self.nq
            q, qd, qdd, we = _as_float_arrays(
                ("q", q, n), ("qd", qd, n), ("qdd", qdd, n), ("wrench_ext", we, 6)
            )
            self.inverse_into(ws, q, qd, qdd, None if wrench_ext is None else we)
            return
        if st:
            self._prepared_fail(ws, "inverse", (q, qd, qdd), we)

    def forward_into(self, ws, q, qd, tau, wrench_ext=None) -> None:
        """:meth:`forward` for one pose into ``ws.qdd`` [units of q per s²].

        The prepared call of a servo loop (a simulator's plant step), on the same terms as
        :meth:`inverse_into`: no allocation, no validation (float64 C-contiguous arrays; a
        wrong length raises InputError), results bit-identical to ``forward(q, qd, tau,
        wrench_ext, friction=ws.friction)`` after the same sequence of calls, the same errors.
        The friction scalars start from zero on every call, as in :meth:`forward`, unless the
        workspace was made with ``warm_start=True`` (see :meth:`workspace`).

        Parameters
        ----------
        ws : Workspace
            From :meth:`workspace` of this Solver.
        q, qd : ndarray (nq,) float64
            State in the mechanism's units and its rate (per s).
        tau : ndarray (na,) float64
            Actuator forces [N] (or torques [N·m] of rotary actuators).
        wrench_ext : ndarray (6,) float64, optional
            External wrench on the model's load body at its origin, base frame [N, N·m].

        Raises
        ------
        InputError, SingularityError, ConvergenceError
            As :meth:`forward` (only when the pose fails).
        """
        if getattr(ws, "_solver", None) is not self:
            self._check_ws(ws)
        if not ws._fast:
            ws.qdd[:] = self.forward(q, qd, tau, wrench_ext, friction=ws.friction)
            return
        if wrench_ext is None:
            we, flags = ws._zero6, ws._fd_flags
        else:
            we, flags = wrench_ext, ws._fd_flags | 1
        try:
            st = _fd_prepared(
                ws._fd_fb, ws._fd_ib, q, qd, tau, we, flags, ws._s, ws._fd_work, ws.qdd,
                ws.fd_info,
            )  # fmt: skip
        except TypeError:
            n = self.nq
            q, qd, tau, we = _as_float_arrays(
                ("q", q, n), ("qd", qd, n), ("tau", tau, self.na), ("wrench_ext", we, 6)
            )
            self.forward_into(ws, q, qd, tau, None if wrench_ext is None else we)
            return
        if st:
            self._prepared_fail(ws, "forward", (q, qd, tau), we)

    def _check_ws(self, ws) -> None:
        if getattr(ws, "_solver", None) is not self:
            raise InputError(
                "ws must be a Workspace of this Solver (make it with this .workspace()), got "
                f"{type(ws).__name__}"
            )

    def _prepared_fail(self, ws, which, x, we):
        """The checked call's error for a prepared call that failed (info[1] != 0)."""
        info = ws.info if which == "inverse" else ws.fd_info
        if info[1] == STATUS_SHAPE:
            last = ("qdd", self.nq) if which == "inverse" else ("tau", self.na)
            _as_float_arrays(
                ("q", x[0], self.nq),
                ("qd", x[1], self.nq),
                (*last[:1], x[2], last[1]),
                ("wrench_ext", we, 6),
            )  # raises the shape error
        a = [np.asarray(v, dtype=np.float64)[None] for v in (*x, we)]
        if which == "inverse":
            self._raise(info[None], np.array([0]), *a)
        self._fd_inputs_finite(a[2][0], None if we is ws._zero6 else a[3][0])
        self._raise_fd(info[None], np.array([0]), a[0], a[1], a[3])


def _raise_kinematics(status, where: str) -> None:
    """The error of a compiled-kinematics status (info[:, 1] >= KIN_STATUS), else nothing."""
    if status < 10:
        return
    from ..mechanisms.generic.kernel import STATUS

    code = int(status) - 10
    cls = SingularityError if code == 2 else ConvergenceError
    raise cls(f"{where}: loop-closure kinematics: {STATUS.get(code, f'status {code}')}")


class Workspace:
    """The packed model and preallocated buffers of one :class:`Solver` for its prepared calls
    (:meth:`Solver.inverse_into`, :meth:`Solver.forward_into`); made by
    :meth:`Solver.workspace`, which checks once what can be checked.

    Attributes
    ----------
    tau : ndarray (na,)
        Actuator forces of the last :meth:`~Solver.inverse_into` [N] (torques [N·m] for rotary
        actuators).
    wrench : ndarray (nj, 6)
        With ``outputs="all"``: every joint's whole wrench of the last call, parent on child at
        the joint centre, base frame [N, N·m] (friction included); zeros otherwise.
    qdd : ndarray (nq,)
        Generalised accelerations of the last :meth:`~Solver.forward_into` [units of q per s²].
    info : ndarray (3,) int
        Inverse call: friction iterations, status (0 ok), iterations to the engineering
        tolerance.
    fd_info : ndarray (2,) int
        Forward call: friction iterations, status (0 ok).
    friction : bool
    outputs : {"tau", "all"}
    warm_start : bool
        :meth:`~Solver.forward_into` starts from the last call's friction solution.
    compiled : bool
        True when the calls run the compiled entry points (numba backend, compiled
        kinematics); False: they run the checked calls and copy.
    """

    def __init__(
        self, solver: Solver, friction: bool, want_W: bool, warm_start: bool = False
    ) -> None:
        self._solver = solver
        self.friction = friction
        self.outputs = "all" if want_W else "tau"
        self.warm_start = warm_start
        self._want_W = want_W
        nq, na, nj = solver.nq, solver.na, solver.nj
        self.tau = np.zeros(na)
        self.wrench = np.zeros((nj, 6))
        self.qdd = np.zeros(nq)
        self.info = np.zeros(3, dtype=np.int64)
        self.fd_info = np.zeros(2, dtype=np.int64)
        self._fast = solver.backend == "numba" and solver._packed is not None
        self.compiled = self._fast
        if not self._fast:
            return
        solver._fd_setup()
        self._nq = int(nq)
        self._fb, self._ib = solver._packed
        self._fd_fb, self._fd_ib = solver._fd_keep if warm_start else solver._fd_packed
        self._work = np.zeros_like(solver._work)
        self._fd_work = np.zeros_like(solver._fd_work)
        self._s = np.zeros_like(solver._fd_s)
        self._zero6 = np.zeros(6)
        self._flags = (2 if friction else 0) | (4 if want_W else 0)
        self._fd_flags = (2 if friction else 0) | (0 if warm_start else 8)
        _load_prepared(self)


def _load_prepared(ws: Workspace) -> None:
    """Load (or compile) the prepared entry points for float64 arrays on a throw-away copy of
    the buffers (the warm start stays untouched), then close them to other argument types so
    that a call with other types raises TypeError (converted by the caller) instead of
    compiling in a loop."""
    if _inv_prepared.signatures and _fd_prepared.signatures:
        return
    z = np.zeros(ws._nq)
    info = np.zeros(3, dtype=np.int64)
    _inv_prepared(
        ws._fb, ws._ib, z[:0], z, z, ws._zero6, ws._flags, ws._work.copy(), ws.tau.copy(),
        ws.wrench.copy(), info,
    )  # fmt: skip
    _fd_prepared(
        ws._fd_fb, ws._fd_ib, z[:0], z, np.zeros_like(ws.tau), ws._zero6, ws._fd_flags,
        ws._s.copy(), ws._fd_work.copy(), ws.qdd.copy(), info[:2].copy(),
    )  # fmt: skip
    _inv_prepared.disable_compile()
    _fd_prepared.disable_compile()


def _as_float_arrays(*named):
    """C-contiguous float64 copies of (name, array_like, length) triples (the prepared calls'
    slow path); InputError for anything that is not a 1-D array of that many numbers."""
    out = []
    for name, x, n in named:
        try:
            a = np.array(x, dtype=np.float64, order="C")
        except (TypeError, ValueError) as e:
            raise InputError(f"{name}: not an array of numbers ({e})") from None
        if a.shape != (n,):
            raise InputError(f"{name} must have shape ({n},) for one pose, got {a.shape}")
        out.append(a)
    return out

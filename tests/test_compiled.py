"""The compiled (numba) backend against the numpy reference (docs/model.md §4, §6).

Both backends solve the same member equations with the same friction iteration, so they must
agree to round-off: 1e-12 relative on the actuator forces and on every joint's whole wrench
(relative to the largest force, resp. moment, of any joint over the samples). Independently of
the numpy backend, the compiled wrenches must close every body's six Newton-Euler equations.
Small N throughout; the kernels are cached on disk (the first run compiles them, ~20 s).
"""

from types import SimpleNamespace

import numpy as np
import pytest

import pkmdyn
from pkmdyn.errors import InputError
from pkmdyn.mechanisms import mechanism_for
from pkmdyn.model import preset_names
from pkmdyn.solver import CoulombViscous, FrictionLaw, SolverOptions, equilibrium_residual

numba = pytest.importorskip("numba", reason="numba is not installed: compiled backend untested")

from pkmdyn.dynamics import Solver  # noqa: E402

RTOL = 1e-12


def _close_tau(a, b):
    scale = np.abs(b).max()
    assert np.abs(a - b).max() <= RTOL * scale, np.abs(a - b).max() / scale


def _close_wrench(a, b):
    """Forces and moments separately, relative to the largest force (moment) of any joint at
    any sample: the round-off reference of the equations (a joint's own small moment, e.g. a
    U joint's constraint torque, is a near-cancellation of large lever-arm terms)."""
    for blk in (slice(0, 3), slice(3, 6)):
        scale = np.abs(b[..., blk]).max()
        err = np.abs(a[..., blk] - b[..., blk]).max()
        assert err <= RTOL * scale, err / scale


@pytest.fixture(scope="module")
def lomp():
    model = pkmdyn.load_model("lomp")
    tr = pkmdyn.paper_circle(model, dt=1e-2)
    return model, tr, model.wrench_ext


@pytest.mark.parametrize("friction", [False, True])
@pytest.mark.parametrize("kinematics", ["auto", "numpy"])
def test_lomp_backends_agree(lomp, friction, kinematics):
    model, tr, we = lomp
    ref_tau, ref_W = Solver(model, "numpy").inverse(
        tr.q, tr.qd, tr.qdd, we, friction=friction, outputs="all"
    )
    fast = Solver(model, "numba", kinematics=kinematics)
    tau, W = fast.inverse(tr.q, tr.qd, tr.qdd, we, friction=friction, outputs="all")
    assert tau.shape == ref_tau.shape and W.shape == ref_W.shape
    _close_tau(tau, ref_tau)
    _close_wrench(W, ref_W)
    # tau-only output is the same
    np.testing.assert_array_equal(fast.inverse(tr.q, tr.qd, tr.qdd, we, friction=friction), tau)
    # the paper case: friction changes the actuator forces by tens of newtons (not a no-op)
    if friction:
        tau0 = fast.inverse(tr.q, tr.qd, tr.qdd, we, friction=False)
        assert np.abs(tau - tau0).max() > 10.0


def test_lomp_single_pose_matches_batch(lomp):
    model, tr, we = lomp
    fast = Solver(model, "numba")
    tau_b, W_b = fast.inverse(tr.q, tr.qd, tr.qdd, we, outputs="all")
    for k in (0, 37, 100):
        tau, W = fast.inverse(tr.q[k], tr.qd[k], tr.qdd[k], we, outputs="all")
        assert tau.shape == (3,) and W.shape == (12, 6)
        np.testing.assert_allclose(tau, tau_b[k], rtol=0, atol=1e-12 * np.abs(tau_b).max())
        np.testing.assert_allclose(W, W_b[k], rtol=0, atol=1e-12 * np.abs(W_b).max())
        tau_np = Solver(model).inverse(tr.q[k], tr.qd[k], tr.qdd[k], we)
        _close_tau(tau, tau_np)


def test_lomp_equilibrium_closes(lomp):
    """Independent of the numpy backend: every body's Newton-Euler equations close to
    round-off (1e-9 of the largest wrench) with the compiled wrenches, friction included."""
    model, tr, we = lomp
    tau, W = Solver(model, "numba").inverse(tr.q, tr.qd, tr.qdd, we, outputs="all")
    mech = mechanism_for(model)
    kin = mech.inverse(tr.q, tr.qd, tr.qdd)
    res = SimpleNamespace(wrench=W, centre=mech.joint_centres(kin))
    r = equilibrium_residual(model, kin.bodies, res, wrench_ext=we)
    assert np.abs(r).max() <= 1e-9 * np.abs(W).max()
    # the actuated joints' axial force is tau + friction: P1's axial component ~ tau1
    assert np.abs(tau).max() > 1e3


def test_newton_reaches_the_same_fixed_point(lomp):
    model, tr, we = lomp
    a = Solver(model, "numba").inverse(tr.q, tr.qd, tr.qdd, we)
    b = Solver(model, "numba", newton=True).inverse(tr.q, tr.qd, tr.qdd, we)
    _close_tau(b, a)


@pytest.mark.parametrize("name", [n for n in preset_names() if n != "lomp"])
def test_other_presets_agree(name):
    model = pkmdyn.load_model(name)
    tr = pkmdyn.default_path(model, dt=5e-2)
    we = model.wrench_ext
    for friction in (False, True):
        ref_tau, ref_W = Solver(model).inverse(
            tr.q, tr.qd, tr.qdd, we, friction=friction, outputs="all"
        )
        tau, W = Solver(model, "numba").inverse(
            tr.q, tr.qd, tr.qdd, we, friction=friction, outputs="all"
        )
        _close_tau(tau, ref_tau)
        _close_wrench(W, ref_W)


def test_per_sample_wrench_and_no_wrench(lomp):
    model, tr, we = lomp
    wes = np.outer(np.linspace(0.0, 1.0, tr.q.shape[0]), we)
    for w in (wes, None):
        ref = Solver(model).inverse(tr.q, tr.qd, tr.qdd, w)
        _close_tau(Solver(model, "numba").inverse(tr.q, tr.qd, tr.qdd, w), ref)


def test_stribeck_and_regularised_laws(lomp):
    model, tr, we = lomp
    laws = pkmdyn.laws_from_model(model, v_r=1e-3, mu_scale=1.1, stribeck_ratio=1.3, v_s=5e-3)
    ref = Solver(model, laws=laws).inverse(tr.q, tr.qd, tr.qdd, we)
    _close_tau(Solver(model, "numba", laws=laws).inverse(tr.q, tr.qd, tr.qdd, we), ref)


def test_unsupported_inputs_fail_clearly(lomp):
    model, tr, we = lomp

    class Odd(FrictionLaw):
        def __call__(self, load, rate):
            return -0.1 * load * np.sign(rate)

    with pytest.raises(InputError, match="not supported by the numba backend"):
        Solver(model, "numba", laws={"U1": Odd(radius=0.03)})
    with pytest.raises(InputError, match="unknown backend"):
        Solver(model, "fortran")
    s = Solver(model, "numba", options=SolverOptions(max_iter=50))
    with pytest.raises(InputError, match="shape"):
        s.inverse(tr.q[:, :2], tr.qd, tr.qdd)
    with pytest.raises(InputError, match="shape"):
        s.inverse(tr.q[0], tr.qd[0], tr.qdd[0], np.zeros(5))
    q = tr.q.copy()
    q[4, 1] = np.nan
    with pytest.raises(InputError, match="sample 4"):
        s.inverse(q, tr.qd, tr.qdd)
    # a supported law object passed explicitly is accepted
    Solver(model, "numba", laws={"U1": CoulombViscous(radius=0.03)})


def test_nonconvergence_is_reported(lomp):
    model, tr, we = lomp
    s = Solver(model, "numba", options=SolverOptions(max_iter=2))
    with pytest.raises(pkmdyn.ConvergenceError, match="did not converge at sample"):
        s.inverse(tr.q, tr.qd, tr.qdd, we)


def test_packed_model_round_trip(lomp):
    """The two blobs of lower.pack give back every lowered array exactly (views by dims)."""
    from pkmdyn.mechanisms.ups_up.kernels import params
    from pkmdyn.solver.compiled import forward as cf
    from pkmdyn.solver.compiled import kernels as ck
    from pkmdyn.solver.compiled import lower, pack

    model = lomp[0]
    low = lower(model)
    extra = cf.forward_arrays(low, SolverOptions())
    kin = params(mechanism_for(model))
    fb, ib = pack(low, extra, kin)
    for got, want in zip(ck.unpack(fb, ib), low.args(), strict=True):
        np.testing.assert_array_equal(got, want)
    for got, want in zip(ck.unpack_fd(fb, ib), extra, strict=True):
        np.testing.assert_array_equal(got, want)
    for got, want in zip(ck.unpack_kin(fb, ib), kin, strict=True):
        np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("name", [*preset_names(), "toy"])
def test_lowered_joint_lists_are_the_nonzero_cut_coefficients(name):
    """joint_i[j, 3:] lists exactly the m with coef[j, m] != 0, in increasing order, -1 after:
    the kernels sum the cut multipliers' wrenches over these lists only."""
    from pkmdyn.solver.compiled import lower
    from toy.slider import MODEL_FILE

    low = lower(pkmdyn.load_model(MODEL_FILE if name == "toy" else name))
    nl = low.coef.shape[1]
    assert low.joint_i.shape == (low.nj, 4 + nl)
    for j in range(low.nj):
        want = np.flatnonzero(low.coef[j])
        n = low.joint_i[j, 3]
        np.testing.assert_array_equal(low.joint_i[j, 4 : 4 + n], want)
        assert (low.joint_i[j, 4 + n :] == -1).all()


@pytest.mark.parametrize("name", [*preset_names(), "toy"])
def test_lowered_friction_lists_are_the_free_directions_each_scalar_enters(name):
    """The friction incidence cmat is -1 on a scalar's own tree joint, -kappa[j, jf] on the
    tree joints above its cut joint and 0 elsewhere (the elimination rule, element by
    element), and fric_i[f, 4:] lists exactly the free directions k whose joint it enters and
    on which it can do work (the twist of a sliding direction, (u, 0), has an exactly zero
    product with a friction moment, (0, d)), in increasing order, with the kernel's
    coefficient (-1 on the scalar's own joint, else -kappa) equal to cmat, and each k's row
    among the non-actuated free directions (-1 for an actuated one): the inverse kernel
    builds its friction map over these lists only."""
    from pkmdyn.solver.compiled import forward as cf
    from pkmdyn.solver.compiled import lower
    from toy.slider import MODEL_FILE

    low = lower(pkmdyn.load_model(MODEL_FILE if name == "toy" else name))
    cmat, _, _ = cf.forward_arrays(low, SolverOptions())
    nf, nfree = low.nf, low.free_i.shape[0]
    assert low.fric_i.shape == (nf, 5 + 2 * nfree)
    free_joint, free_rot, act = low.free_i[:, 0], low.free_i[:, 2], low.free_i[:, 3]
    assert nf > 0
    tree = low.joint_i[:, 2] != 0
    for f in range(nf):
        jf = low.fric_i[f, 0]
        for j in range(low.nj):
            if j == jf:
                want = -1.0 if tree[j] else 0.0
            else:
                want = -low.kappa[j, jf] if (tree[j] and not tree[jf]) else 0.0
            assert cmat[j, f] == want, (f, j)
    for f in range(nf):
        moment = low.fric_i[f, 2] != 0
        want = [
            k
            for k in range(nfree)
            if cmat[free_joint[k], f] != 0.0 and (free_rot[k] != 0 or not moment)
        ]
        n = low.fric_i[f, 4]
        ks = low.fric_i[f, 5 : 5 + n]
        np.testing.assert_array_equal(ks, want)
        assert (low.fric_i[f, 5 + n : 5 + nfree] == -1).all()
        jf = low.fric_i[f, 0]
        for k in ks:
            j = free_joint[k]
            ck = -1.0 if j == jf else -low.kappa[j, jf]
            assert ck == cmat[j, f]
        rows = low.fric_i[f, 5 + nfree : 5 + nfree + n]
        np.testing.assert_array_equal(
            rows, [-1 if act[k] >= 0 else int((act[:k] < 0).sum()) for k in ks]
        )
        assert (low.fric_i[f, 5 + nfree + n :] == -1).all()


def test_ups_up_com_jacobian_matches_unit_velocity_motion(lomp):
    """The velocity-only COM Jacobian equals the full kinematics at the unit velocities e_i
    (1e-13 relative), and a central finite difference of the COM positions (1e-6 relative,
    step 1e-6 in q)."""
    from pkmdyn.mechanisms.ups_up.kernels import com_jacobian, motion, params
    from pkmdyn.solver.compiled import forward as cf
    from pkmdyn.solver.compiled import lower

    model, tr, _ = lomp
    low = lower(model)
    geo, idx = params(mechanism_for(model))
    nb = low.nb
    q = tr.q[len(tr.q) // 3].copy()
    J = np.zeros((nb, 6, 3))
    com_jacobian(geo, idx, q, low.body, J)
    ref = np.zeros((nb, 6, 3))
    mot = [np.zeros((nb, 3, 3))] + [np.zeros((nb, 3)) for _ in range(5)]
    for i in range(3):
        motion(geo, idx, q, np.eye(3)[i], np.zeros(3), *mot)
        cf.jcom_column(low.body, mot[0], mot[2], mot[4], ref, i)
    assert np.abs(J - ref).max() <= 1e-13 * np.abs(ref).max()

    def com(x):
        motion(geo, idx, x, np.zeros(3), np.zeros(3), *mot)
        return mot[1] + np.einsum("bij,bj->bi", mot[0], low.body[:, 1:4])

    h = 1e-6
    fd = np.stack([(com(q + h * e) - com(q - h * e)) / (2 * h) for e in np.eye(3)], axis=-1)
    assert np.abs(J[:, :3] - fd).max() <= 1e-6 * np.abs(fd).max()


# ---- the 6-UPS (stewart) compiled kinematics kernel -------------------------------------


@pytest.fixture(scope="module")
def stewart():
    """The stewart preset on Tsai's path (pure translation) with 12 extra random states that
    also rotate: q = home + U(±0.1 m, ±0.15 rad), qd ~ U(±0.5), qdd ~ U(±2) [SI]."""
    model = pkmdyn.load_model("stewart")
    mech = mechanism_for(model)
    tr = mech.path("tsai", dt=5e-2)
    rng = np.random.default_rng(10)
    n = 12
    lim = np.array([0.1, 0.1, 0.1, 0.15, 0.15, 0.15])
    q = np.vstack([tr.q, mech.home() + rng.uniform(-1, 1, (n, 6)) * lim])
    qd = np.vstack([tr.qd, rng.uniform(-0.5, 0.5, (n, 6))])
    qdd = np.vstack([tr.qdd, rng.uniform(-2.0, 2.0, (n, 6))])
    return model, mech, SimpleNamespace(q=q, qd=qd, qdd=qdd), model.wrench_ext


def test_six_ups_motion_matches_numpy_mechanism(stewart):
    """Every body's R, r, v, a, w, wd from the compiled kernel equals SixUps.inverse on the
    tsai path and the rotating states to 1e-12 relative (per field, to its largest magnitude
    over bodies and samples)."""
    from pkmdyn.mechanisms.six_ups.kernels import motion, params

    model, mech, tr, _ = stewart
    geo, idx = params(mech)
    nb = len(model.bodies)
    assert sorted(idx.tolist()) == list(range(nb))
    ref = mech.inverse(tr.q, tr.qd, tr.qdd).bodies
    N = tr.q.shape[0]
    got = [np.zeros((N, nb, 3, 3))] + [np.zeros((N, nb, 3)) for _ in range(5)]
    for k in range(N):
        motion(geo, idx, tr.q[k], tr.qd[k], tr.qdd[k], *(g[k] for g in got))
    for name, g in zip(("R", "r", "v", "a", "w", "wd"), got, strict=True):
        want = getattr(ref, name)
        scale = np.abs(want).max()
        assert scale > 0.0, name
        assert np.abs(g - want).max() <= 1e-12 * scale, (name, np.abs(g - want).max() / scale)


def test_six_ups_com_jacobian_matches_unit_velocity_motion(stewart):
    """The velocity-only COM Jacobian equals the full kernel at the six unit velocities e_i
    (1e-13 relative) and a central finite difference of the COM positions (1e-6 relative,
    step 1e-6 in q)."""
    from pkmdyn.mechanisms.six_ups.kernels import com_jacobian, motion, params
    from pkmdyn.solver.compiled import forward as cf
    from pkmdyn.solver.compiled import lower

    model, mech, tr, _ = stewart
    low = lower(model)
    geo, idx = params(mech)
    nb = low.nb
    q = tr.q[-1].copy()  # a rotating state (gamma != 0)
    J = np.zeros((nb, 6, 6))
    com_jacobian(geo, idx, q, low.body, J)
    ref = np.zeros((nb, 6, 6))
    mot = [np.zeros((nb, 3, 3))] + [np.zeros((nb, 3)) for _ in range(5)]
    for i in range(6):
        motion(geo, idx, q, np.eye(6)[i], np.zeros(6), *mot)
        cf.jcom_column(low.body, mot[0], mot[2], mot[4], ref, i)
    assert np.abs(J - ref).max() <= 1e-13 * np.abs(ref).max()

    def com(x):
        motion(geo, idx, x, np.zeros(6), np.zeros(6), *mot)
        return mot[1] + np.einsum("bij,bj->bi", mot[0], low.body[:, 1:4])

    h = 1e-6
    fd = np.stack([(com(q + h * e) - com(q - h * e)) / (2 * h) for e in np.eye(6)], axis=-1)
    assert np.abs(J[:, :3] - fd).max() <= 1e-6 * np.abs(fd).max()


@pytest.mark.parametrize("friction", [False, True])
def test_stewart_compiled_kinematics_agree(stewart, friction):
    """Solver numba with the compiled 6-UPS kinematics against the numpy backend on tsai and
    the rotating states: actuator forces and every joint wrench to 1e-12 relative, batch and
    single pose, and forward dynamics (batch and single) recovering the numpy qdd to 1e-12
    relative and the path's qdd to 1e-9."""
    model, _, tr, we = stewart
    fast = Solver(model, "numba")
    assert fast._kin is not None  # the compiled kernel is used, not the numpy kinematics
    ref_tau, ref_W = Solver(model).inverse(
        tr.q, tr.qd, tr.qdd, we, friction=friction, outputs="all"
    )
    tau, W = fast.inverse(tr.q, tr.qd, tr.qdd, we, friction=friction, outputs="all")
    _close_tau(tau, ref_tau)
    _close_wrench(W, ref_W)
    for k in (0, len(tr.q) // 2, len(tr.q) - 1):
        _close_tau(fast.inverse(tr.q[k], tr.qd[k], tr.qdd[k], we, friction=friction), ref_tau[k])
    # the compiled-kinematics path equals the numpy-kinematics path of the same backend
    slow = Solver(model, "numba", kinematics="numpy")
    _close_tau(tau, slow.inverse(tr.q, tr.qd, tr.qdd, we, friction=friction))
    ref_qdd = Solver(model).forward(tr.q, tr.qd, ref_tau, we, friction=friction)
    qdd = fast.forward(tr.q, tr.qd, ref_tau, we, friction=friction)
    _close_tau(qdd, ref_qdd)
    for k in (3, len(tr.q) - 1):
        _close_tau(fast.forward(tr.q[k], tr.qd[k], ref_tau[k], we, friction=friction), ref_qdd[k])
    # independent of the numpy forward path: the forward solve inverts the inverse one
    assert np.abs(qdd - tr.qdd).max() <= 1e-9 * np.abs(tr.qdd).max()


def test_workspace_view_is_the_reshaped_slice_and_refuses_outside_its_buffer():
    """pkmdyn._jit.view (the kernels' cheap reshape): the same elements, shape and strides as
    ``a[o : o + n].reshape(shape)``, sharing memory, for float and int buffers; IndexError for a
    view past the end or before the start."""
    from pkmdyn._jit import njit, view

    @njit(nrt=True)  # it allocates (the copies)
    def views(a, b):
        x = view(a, 3, (2, 4))
        y = view(a, 11, (2, 3, 2))
        z = view(b, 1, (3, 2))
        x[1, 2] = -1.0
        return x.copy(), y.copy(), z.copy(), x.strides, y.strides, z.strides

    @njit
    def past(a, o, n):
        return view(a, o, (n, 2)).shape[0]

    a = np.arange(30.0)
    b = np.arange(10, dtype=np.int64)
    ref = a.copy()
    x, y, z, sx, sy, sz = views(a, b)
    ref[3 + 6] = -1.0
    np.testing.assert_array_equal(a, ref)  # the write went to a[3 + 1 * 4 + 2]
    np.testing.assert_array_equal(x, ref[3:11].reshape(2, 4))
    np.testing.assert_array_equal(y, ref[11:23].reshape(2, 3, 2))
    np.testing.assert_array_equal(z, b[1:7].reshape(3, 2))
    assert (sx, sy, sz) == ((32, 8), (48, 16, 8), (16, 8))
    assert past(a, 26, 2) == 2  # ends exactly at the end
    for o, n in ((27, 2), (-1, 1), (0, 16)):
        with pytest.raises(IndexError, match="outside its buffer"):
            past(a, o, n)


def _arrays_in(t):
    from numba.core import types

    if isinstance(t, types.Array):
        return True
    return isinstance(t, types.BaseTuple) and any(_arrays_in(x) for x in t.types)


def test_kernels_without_reference_counting_return_no_array(lomp):
    """pkmdyn._jit.njit compiles a kernel without numba's reference counting unless it runs in
    parallel, is inlined or asks for it. Such a kernel must not return an array: its caller (or
    Python) would release a reference it was never given. numba refuses to compile one that
    returns an array it made; this checks the rest: no such kernel returns one of its
    parameters (the source of every pkmdyn kernel), and no compiled signature of the entry
    points (inverse, forward, one pose, prepared, batch, on a closed-form and a loop-closure
    machine) returns an array."""
    import ast
    import importlib
    import sys
    from pathlib import Path

    from numba.core.registry import CPUDispatcher

    def uncounted(disp):
        return isinstance(disp, CPUDispatcher) and not disp.targetoptions.get("_nrt", True)

    root = Path(pkmdyn.__file__).parent
    kernels = 0
    for path in sorted(root.rglob("*.py")):
        if "njit" not in path.read_text():  # (and __main__, which runs the CLI on import)
            continue
        name = ".".join(("pkmdyn", *path.relative_to(root).with_suffix("").parts))
        mod = importlib.import_module(name.removesuffix(".__init__"))
        for fn in ast.walk(ast.parse(path.read_text())):
            if not (isinstance(fn, ast.FunctionDef) and uncounted(getattr(mod, fn.name, None))):
                continue
            kernels += 1
            params = {a.arg for a in fn.args.args}
            for node in ast.walk(fn):
                if isinstance(node, ast.Return) and node.value is not None:
                    elts = node.value.elts if isinstance(node.value, ast.Tuple) else [node.value]
                    bare = {e.id for e in elts if isinstance(e, ast.Name)} & params
                    assert not bare, (path.name, fn.name, bare)
    assert kernels >= 40, kernels  # the scan found the kernels
    for name in ("lomp", "fivebar"):
        model = pkmdyn.load_model(name)
        tr = pkmdyn.default_path(model)
        s = Solver(model, "numba")
        we = model.wrench_ext
        tau = s.inverse(tr.q[:4], tr.qd[:4], tr.qdd[:4], we, outputs="all")[0]
        s.forward(tr.q[:4], tr.qd[:4], tau, we)
        s.inverse(tr.q[0], tr.qd[0], tr.qdd[0], we)
        s.forward(tr.q[0], tr.qd[0], tau[0], we)
        ws = s.workspace()
        s.inverse_into(ws, tr.q[1], tr.qd[1], tr.qdd[1], we)
        s.forward_into(ws, tr.q[1], tr.qd[1], tau[1], we)
    checked = 0
    for mod in [m for n, m in list(sys.modules.items()) if n.startswith("pkmdyn")]:
        for disp in vars(mod).values():
            if uncounted(disp):
                for sig in disp.nopython_signatures:
                    checked += 1
                    assert not _arrays_in(sig.return_type), (disp.py_func.__qualname__, sig)
    assert checked >= 2, checked  # at least the prepared calls were seen


@pytest.mark.parametrize(("nf", "nJ", "seed"), [(15, 11, 0), (24, 18, 1), (9, 9, 2), (6, 1, 3)])
def test_forward_newton_step_is_the_dense_solve(nf, nJ, seed):
    """The compiled forward's Newton step through the friction joints' K = I - V diag(slope) P
    (Woodbury) equals the dense solve with Newton's matrix I - diag(slope) P V (nf x nf) to
    round-off; scalars of a joint need not be adjacent."""
    from pkmdyn._linalg import lu_factor
    from pkmdyn.solver.compiled.forward import _newton_step

    rng = np.random.default_rng(seed)
    slot = np.r_[np.arange(nJ), rng.integers(0, nJ, nf - nJ)]
    rng.shuffle(slot)
    V = np.zeros((nf, nf))
    V[:nJ] = 0.3 * rng.standard_normal((nJ, nf))
    slope = rng.uniform(0.0, 0.4, nf)
    P = np.zeros((nf, nJ))
    P[np.arange(nf), slot] = 1.0
    r = rng.standard_normal(nf)
    want = np.linalg.solve(np.eye(nf) - np.diag(slope) @ P @ V[:nJ], r)
    K = np.zeros((nf, nf))
    K[:nJ, :nJ] = np.eye(nJ) - V[:nJ] @ np.diag(slope) @ P
    piv = np.zeros(nf)
    assert lu_factor(K, piv, nJ)[0] != 0.0
    got = r.copy()
    _newton_step(V, K, piv, slope, slot.astype(float), got, np.zeros(nf), nJ, nf)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-13 * np.abs(want).max())

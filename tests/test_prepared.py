"""The prepared calls (Solver.workspace, inverse_into, forward_into) against the checked calls.

The prepared calls run the same compiled kernels on their own buffers, so their results must
be bit-identical (np.array_equal, no tolerance) to the checked calls' after the same sequence
of calls: along each preset's default path (the generic kinematics warm-starts from the last
pose), through failing poses (the warm start is reset the same way) and back. A failing pose
must raise the same class with the same message; a singular pose is a SingularityError, never
a ZeroDivisionError or SystemError from the compiled kinematics (lomp's zero pose has legs of
zero length: it divided by zero, and in a batch left later rows unwritten).
"""

import numpy as np
import pytest

import pkmdyn
from pkmdyn.errors import ConvergenceError, InputError, PkmdynError, SingularityError
from pkmdyn.model import preset_names

pytest.importorskip("numba", reason="numba is not installed: compiled backend untested")

from pkmdyn.dynamics import Solver
from toy.slider import MODEL_FILE

#: poses where each preset's checked call fails (found by sampling; asserted below to fail):
#: the class they must raise
BAD = {
    "lomp": [([0.0, 0.0, 0.0], SingularityError), ([-1.967, 1.5034, 1.027], SingularityError)],
    "rps3": [([0.0, 0.0, 0.0], SingularityError)],
    "prs3": [([0.6219, -0.966, 0.3811], SingularityError)],
    "delta": [([0.0, 0.0, 0.0], ConvergenceError)],
    "fivebar": [([0.0, 0.0], ConvergenceError)],
    "stewart": [([-0.7614, 2.3811, 0.3429, 0.0141, -0.1058, -0.1764], ConvergenceError)],
}


def _path(name, n=40):
    model = pkmdyn.load_model(name)
    tr = pkmdyn.default_path(model)
    ks = np.linspace(0, tr.t.size - 1, n).astype(int)
    we = None if model.wrench_ext is None else np.asarray(model.wrench_ext, float)
    return model, [(tr.q[k].copy(), tr.qd[k].copy(), tr.qdd[k].copy()) for k in ks], we


def _same(a, b):
    assert np.array_equal(a, b), np.abs(np.asarray(a) - np.asarray(b)).max()


def _raised(f, *args, **kw):
    """(class, message) of what f(*args, **kw) raises, or None."""
    try:
        f(*args, **kw)
    except Exception as e:
        return type(e), str(e)
    return None


@pytest.mark.parametrize("name", preset_names())
def test_bit_identical_along_the_path_and_through_failures(name):
    model, poses, we = _path(name)
    s = Solver(model, "numba")
    ws = s.workspace()
    assert ws.compiled
    bad = [np.array(q, float) for q, _ in BAD[name]]
    seq = poses[:20] + [(bad[0], *poses[20][1:])] + poses[20:] + poses[::-1]
    for i, (q, qd, qdd) in enumerate(seq):
        chk = _raised(s.inverse, q, qd, qdd, we, outputs="all")
        assert (chk is not None) == (i == 20), (i, chk)  # the bad pose fails, only it
        if chk is not None:
            assert _raised(s.inverse_into, ws, q, qd, qdd, we) == chk
            continue
        tau, W = s.inverse(q, qd, qdd, we, outputs="all")
        s.inverse_into(ws, q, qd, qdd, we)
        _same(ws.tau, tau)
        _same(ws.wrench, W)
        qdd_f = s.forward(q, qd, tau, we)
        s.forward_into(ws, q, qd, tau, we)
        _same(ws.qdd, qdd_f)
    # forward dynamics inverts inverse dynamics (the same equations solved for qdd)
    np.testing.assert_allclose(ws.qdd, seq[-1][2], rtol=1e-7, atol=1e-7)


@pytest.mark.parametrize("name", preset_names())
def test_failing_poses_raise_the_checked_calls_errors(name):
    model, poses, we = _path(name, n=3)
    s = Solver(model, "numba")
    ws = s.workspace()
    q0, qd, qdd = poses[1]
    tau = s.inverse(q0, qd, qdd, we)
    nan_q = q0 * np.nan
    cases = [(np.array(q, float), cls) for q, cls in BAD[name]] + [(nan_q, InputError)]
    for q, cls in cases:
        pairs = (
            ((s.inverse, q, qd, qdd, we), (s.inverse_into, ws, q, qd, qdd, we)),
            ((s.forward, q, qd, tau, we), (s.forward_into, ws, q, qd, tau, we)),
        )
        for a, b in pairs:
            want = _raised(*a)
            if want is None:  # forward dynamics may well be regular where inverse is not
                assert _raised(*b) is None
                continue
            assert issubclass(want[0], PkmdynError), want
            assert _raised(*b) == want
        assert _raised(s.inverse, q, qd, qdd, we)[0] is cls
    # the batch calls name the failing sample, and every row is written
    if name == "lomp":
        Q = np.array([q0, q0, np.zeros(3), q0, q0])
        Z = np.zeros((5, 3))
        with pytest.raises(SingularityError, match="singular at sample 2"):
            s.inverse(Q, Z, Z)
        with pytest.raises(SingularityError, match="singular at sample 2"):
            s.forward(Q, Z, tau)


@pytest.mark.parametrize("name", preset_names())
def test_warm_started_forward_agrees_to_the_friction_tolerance(name):
    """workspace(warm_start=True): forward_into starts from the last call's friction solution
    and Newton factorisation. On consecutive samples (a servo loop's, 1 ms apart) and across
    the whole path, qdd equals the checked forward's to the friction tolerance (|dqdd| <= 10
    (atol_qdd + rtol |qdd|)), and the iteration differs from the cold one (on lomp: fewer
    steps in all); a failing call (NaN tau, which poisons the friction scalars and would poison
    a kept factorisation) raises the checked call's error, and the next call starts afresh."""
    model, spread, we = _path(name)
    tr = pkmdyn.default_path(model)
    k = tr.t.size // 3
    servo = [(tr.q[i].copy(), tr.qd[i].copy(), tr.qdd[i].copy()) for i in range(k, k + 30)]
    seq = servo + servo[::-1] + spread
    s = Solver(model, "numba")
    opt = pkmdyn.SolverOptions()
    cold, warm = s.workspace(outputs="tau"), s.workspace(outputs="tau", warm_start=True)
    assert warm.warm_start and not cold.warm_start
    steps = {"cold": [], "warm": []}
    for i, (q, qd, qdd) in enumerate(seq):
        tau = s.inverse(q, qd, qdd, we)
        if i in (0, 45):  # a fresh workspace's first call factorises, a later one does not
            with pytest.raises(InputError, match=r"^tau: values must be finite"):
                s.forward_into(warm, q, qd, tau * np.nan, we)
        want = s.forward(q, qd, tau, we)
        s.forward_into(cold, q, qd, tau, we)
        _same(cold.qdd, want)
        s.forward_into(warm, q, qd, tau, we)
        for key, ws in (("cold", cold), ("warm", warm)):
            steps[key].append(int(ws.fd_info[0]))
        tol = 10 * (opt.atol_qdd + opt.rtol * np.abs(want).max())
        assert np.abs(warm.qdd - want).max() <= tol, (i, np.abs(warm.qdd - want).max(), tol)
    assert steps["warm"] != steps["cold"]
    if name == "lomp":
        assert sum(steps["warm"][:60]) < sum(steps["cold"][:60]), steps
    with pytest.raises(InputError, match="warm_start"):
        s.workspace(warm_start=1)


def test_options_conversions_and_misuse():
    model, poses, we = _path("prs3", n=5)
    s = Solver(model, "numba")
    q, qd, qdd = poses[2]
    for friction in (False, True):
        ws = s.workspace(friction=friction, outputs="tau")
        s.inverse_into(ws, q, qd, qdd)
        _same(ws.tau, s.inverse(q, qd, qdd, friction=friction))
        assert not ws.wrench.any()
        s.forward_into(ws, q, qd, ws.tau)
        _same(ws.qdd, s.forward(q, qd, ws.tau, friction=friction))
    # anything but float64 C-contiguous arrays is converted (same result), never compiled
    ws = s.workspace()
    s.inverse_into(ws, q.tolist(), np.stack([qd, qd], axis=1)[:, 0], qdd, we.tolist())
    _same(ws.tau, s.inverse(q, qd, qdd, we))
    ro = q.copy()
    ro.flags.writeable = False
    s.inverse_into(ws, ro, qd, qdd, we)
    _same(ws.tau, s.inverse(q, qd, qdd, we))
    with pytest.raises(InputError, match=r"qd must have shape \(3,\) for one pose, got \(2,\)"):
        s.inverse_into(ws, q, qd[:2], qdd)
    with pytest.raises(InputError, match=r"tau must have shape \(3,\) for one pose, got \(4,\)"):
        s.forward_into(ws, q, qd, np.zeros(4))
    with pytest.raises(InputError, match=r"wrench_ext must have shape \(6,\)"):
        s.inverse_into(ws, q, qd, qdd, np.zeros((2, 6)))
    with pytest.raises(InputError, match="q: not an array of numbers"):
        s.inverse_into(ws, ["a", "b", "c"], qd, qdd)
    with pytest.raises(InputError, match="Workspace of this Solver"):
        Solver(model, "numba").inverse_into(ws, q, qd, qdd)
    with pytest.raises(InputError, match=r"ws must be a Workspace of this Solver .*got NoneType"):
        s.forward_into(None, q, qd, np.zeros(3))
    with pytest.raises(InputError, match="friction"):
        s.workspace(friction="no")
    with pytest.raises(InputError, match="outputs must be one of"):
        s.workspace(outputs="wrench")


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_without_compiled_kinematics_the_checked_call_runs(backend):
    """The toy slider (numpy kinematics only) and the numpy backend: same results, copied."""
    model = pkmdyn.load_model(MODEL_FILE)
    s = Solver(model, backend)
    ws = s.workspace()
    assert not ws.compiled
    q, qd, qdd = np.array([0.1]), np.array([0.3]), np.array([-2.0])
    s.inverse_into(ws, q, qd, qdd)
    tau, W = s.inverse(q, qd, qdd, outputs="all")
    _same(ws.tau, tau)
    _same(ws.wrench, W)
    s.forward_into(ws, q, qd, tau)
    _same(ws.qdd, s.forward(q, qd, tau))
    np.testing.assert_allclose(ws.qdd, qdd, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_forward_out_is_checked_and_honoured(backend):
    """``Solver.forward(..., out=)`` writes qdd into ``out`` on both backends, and refuses a
    buffer the compiled code could write past (too short, float32, read-only, a batch)."""
    model = pkmdyn.load_model("lomp")
    s = Solver(model, backend)
    _, poses, we = _path("lomp", n=3)
    q, qd, qdd = poses[1]
    tau = s.inverse(q, qd, qdd, we)
    out = np.zeros(3)
    got = s.forward(q, qd, tau, we, out=out)
    assert got is out
    _same(out, s.forward(q, qd, tau, we))
    ro = np.zeros(3)
    ro.flags.writeable = False
    for bad in (np.zeros(2), np.zeros(3, np.float32), ro, [0.0, 0.0, 0.0], np.zeros((3, 1))):
        with pytest.raises(InputError, match=r"out must be a writeable C-contiguous float64"):
            s.forward(q, qd, tau, we, out=bad)
    # a non-finite tau or wrench: the same one-line error from the checked and prepared call
    ws = s.workspace()
    for bad_tau, bad_we, name in ((tau * np.nan, we, "tau"), (tau, we * np.inf, "wrench_ext")):
        for call, args in ((s.forward, ()), (s.forward_into, (ws,))):
            with pytest.raises(InputError, match=rf"^{name}: values must be finite, got \["):
                call(*args, q, qd, bad_tau, bad_we)
    with pytest.raises(InputError, match="out: for one pose only"):
        s.forward(np.tile(q, (2, 1)), np.tile(qd, (2, 1)), tau, we, out=out)
    with pytest.raises(InputError, match="chunk must be an integer"):
        pkmdyn.inverse_dynamics(model, q, qd, qdd, chunk=True)

"""Compiled forward dynamics (``Solver.forward``) and the compiled closed loop
(:func:`pkmdyn.sim.compiled.simulate_compiled`) against the numpy reference.

Tolerances: forward dynamics 1e-10 relative to the largest |qdd| (both solve the same equations,
round-off is ~1e-15); the inverse -> forward round trip returns the trajectory's qdd to 1e-9
relative (the friction fixed point is converged to 1e-12 on both sides); the closed loop equals
:func:`pkmdyn.sim.simulate` to 1e-9 relative on q, qd and tau (the brief's contract). Small N.
"""

import numpy as np
import pytest

import pkmdyn
from pkmdyn import sim
from pkmdyn.errors import InputError
from pkmdyn.studies.lomp_paper import paper_gains

numba = pytest.importorskip("numba", reason="numba is not installed: compiled backend untested")

from pkmdyn.dynamics import Solver  # noqa: E402
from pkmdyn.sim.compiled import simulate_compiled  # noqa: E402

RTOL_FD = 1e-10
RTOL_SIM = 1e-9
#: the paper study's three controllers (FeedforwardPD)
PAPER_CONTROLLERS = ("pd", "feedforward_pd", "feedforward_pd_friction")


@pytest.fixture(scope="module")
def lomp():
    model = pkmdyn.load_model("lomp")
    tr = pkmdyn.paper_circle(model, dt=2e-2)
    return model, tr, model.wrench_ext, sim.true_friction_plant(model).laws


def _rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


@pytest.mark.parametrize("friction", [False, True])
@pytest.mark.parametrize("kinematics", ["auto", "numpy"])
def test_forward_matches_numpy(lomp, friction, kinematics):
    model, tr, we, laws = lomp
    fast = Solver(model, "numba", laws=laws, kinematics=kinematics)
    # actuator forces off the trajectory's own: a PD-like perturbation, so qdd != traj.qdd
    tau = Solver(model, "numpy", laws=laws).inverse(tr.q, tr.qd, tr.qdd, we) + 25.0 * np.sin(
        np.arange(tr.q.shape[0])[:, None] + np.arange(3)
    )
    ref = pkmdyn.forward_dynamics(
        model, tr.q, tr.qd, tau, wrench_ext=we, friction=friction, laws=laws
    )
    qdd = fast.forward(tr.q, tr.qd, tau, we, friction=friction)
    assert qdd.shape == ref.qdd.shape
    assert _rel(qdd, ref.qdd) <= RTOL_FD
    for k in (0, 17, 40):  # one pose: the same numbers
        one = fast.forward(tr.q[k], tr.qd[k], tau[k], we, friction=friction)
        assert one.shape == (3,)
        assert np.abs(one - ref.qdd[k]).max() <= RTOL_FD * np.abs(ref.qdd).max()
    if friction:  # the plant's friction matters here (not a no-op)
        qdd0 = fast.forward(tr.q, tr.qd, tau, we, friction=False)
        assert np.abs(qdd - qdd0).max() > 1e-3 * np.abs(qdd).max()


def test_inverse_forward_round_trip(lomp):
    """Forces of the inverse dynamics (same friction laws) accelerate the plant along the
    trajectory: forward(q, qd, inverse(q, qd, qdd)) = qdd, an independent closed form."""
    model, tr, we, laws = lomp
    fast = Solver(model, "numba", laws=laws)
    tau = fast.inverse(tr.q, tr.qd, tr.qdd, we)
    qdd = fast.forward(tr.q, tr.qd, tau, we)
    assert _rel(qdd, tr.qdd) <= 1e-9
    k = 25
    assert np.abs(fast.forward(tr.q[k], tr.qd[k], tau[k], we) - tr.qdd[k]).max() <= 1e-9 * (
        np.abs(tr.qdd).max()
    )


def test_forward_bad_input(lomp):
    model, tr, we, laws = lomp
    fast = Solver(model, "numba", laws=laws)
    with pytest.raises(InputError, match="tau"):
        fast.forward(tr.q[0], tr.qd[0], np.zeros(2), we)
    with pytest.raises(InputError, match="q"):
        fast.forward(np.zeros(2), tr.qd[0], np.zeros(3), we)


@pytest.fixture(scope="module")
def closed_loop():
    model = pkmdyn.load_model("lomp")
    tr = pkmdyn.paper_circle(model, duration=0.05, dt=1e-3)
    we = model.wrench_ext
    gains = paper_gains(model)
    ctrls = [
        sim.make_controller(n, model, tr, gains=gains, wrench_ext=we) for n in PAPER_CONTROLLERS
    ]
    return model, tr, we, ctrls


@pytest.mark.parametrize(("method", "noise"), [("verlet", 0.0), ("heun", 0.0), ("verlet", 2e-4)])
def test_simulate_compiled_matches_numpy(closed_loop, method, noise):
    model, tr, we, ctrls = closed_loop
    plant = sim.true_friction_plant(model, noise=noise, quantisation=noise / 4, seed=5)
    kw = {"wrench_ext": we, "dt_plant": 1e-4, "method": method}
    ref = sim.simulate(plant, ctrls, tr, **kw)
    got = simulate_compiled(plant, ctrls, tr, **kw)
    assert got.names == ref.names and got.q.shape == ref.q.shape == (3, tr.t.size, 3)
    for f in ("q", "qd", "tau"):
        assert _rel(getattr(got, f), getattr(ref, f)) <= RTOL_SIM, f
    assert got.dt_plant == ref.dt_plant and got.method == method
    # the compiled Newton keeps its factorisation for cheaper chord steps while they contract
    # fast, so it may take a few more (never many more, nor fewer) steps than the numpy path's
    assert ref.plant_iterations - 1 <= got.plant_iterations <= 2 * ref.plant_iterations
    # the loop is closed (feedback acts): tau differs between the controllers
    assert np.abs(got.tau[0] - got.tau[2]).max() > 1.0


def test_simulate_compiled_limit_error_as_numpy(closed_loop):
    """A plant pushed out of its workspace stops with the numpy path's error and instant."""
    model, tr, we, ctrls = closed_loop
    plant = sim.Plant(model, None)
    big = [
        sim.FeedforwardPD(c.name, c.t, c.q_d, c.qd_d, c.tau_ff + 4e4, c.JinvT, c.gains)
        for c in ctrls[:1]
    ]
    with pytest.raises(Exception) as ref:
        sim.simulate(plant, big, tr, wrench_ext=we, method="verlet")
    with pytest.raises(type(ref.value)) as got:
        simulate_compiled(plant, big, tr, wrench_ext=we, method="verlet")
    assert str(got.value) == str(ref.value)


def test_simulate_compiled_rejects_other_controllers(closed_loop):
    model, tr, we, ctrls = closed_loop

    class Odd(sim.Controller):
        name = "odd"

        def command(self, k, q, qd):
            return np.zeros(3)

    with pytest.raises(InputError, match="FeedforwardPD"):
        simulate_compiled(sim.Plant(model, None), [Odd()], tr)


@pytest.mark.parametrize("name", ["stewart", "delta", "fivebar"])
def test_every_machine_has_a_compiled_closed_loop(name):
    """The closed loop compiled on a closed form (stewart) and on the generic kinematics (delta,
    fivebar: no code of their own) equals the numpy loop (q, qd, tau to RTOL_SIM)."""
    model = pkmdyn.load_model(name)
    tr = pkmdyn.mechanisms.default_path(model, dt=1e-3).until(0.03)
    gains = sim.Gains.from_model(model)
    ctrls = [
        sim.make_controller(n, model, tr, gains=gains, wrench_ext=model.wrench_ext)
        for n in PAPER_CONTROLLERS
    ]
    plant = sim.true_friction_plant(model, seed=3)
    kw = {"wrench_ext": model.wrench_ext, "dt_plant": 2.5e-4, "method": "verlet"}
    ref = sim.simulate(plant, ctrls, tr, **kw)
    got = sim.simulate(plant, ctrls, tr, backend="numba", **kw)
    for f in ("q", "qd", "tau"):
        assert _rel(getattr(got, f), getattr(ref, f)) <= RTOL_SIM, f


@pytest.mark.parametrize(("name", "push"), [("delta", 3e4), ("prs3", 1e5)])
def test_generic_closed_loop_limit_error_as_numpy(name, push):
    """A generic machine pushed out of its workspace (delta: a crank angle, prs3: a ball's cone)
    stops with the numpy path's error and instant: the compiled screen clears the states far
    from every limit and the exact check runs on the rest."""
    model = pkmdyn.load_model(name)
    tr = pkmdyn.mechanisms.default_path(model, dt=1e-3).until(0.05)
    gains = sim.Gains.from_model(model)
    c = sim.make_controller("pd", model, tr, gains=gains, wrench_ext=model.wrench_ext)
    big = [sim.FeedforwardPD(c.name, c.t, c.q_d, c.qd_d, c.tau_ff + push * np.array([1, -1, 1]),
                             c.JinvT, c.gains)]  # fmt: skip
    kw = {"wrench_ext": model.wrench_ext, "dt_plant": 2.5e-4, "method": "verlet"}
    plant = sim.Plant(model, None)
    with pytest.raises(pkmdyn.errors.LimitError) as ref:
        sim.simulate(plant, big, tr, **kw)
    with pytest.raises(pkmdyn.errors.LimitError) as got:
        simulate_compiled(plant, big, tr, **kw)
    assert str(got.value) == str(ref.value)


def test_unreachable_plant_pose_is_located_in_time_on_both_backends():
    """A five-bar driven where its loop cannot close stops with a ConvergenceError naming the
    control period's start time and the controller, on the numpy loop (it named a 'sample 0'
    of an internal array before) as on the compiled one."""
    model = pkmdyn.load_model("fivebar")
    tr = pkmdyn.mechanisms.default_path(model, dt=1e-3).until(0.05)
    gains = sim.Gains.from_model(model)
    c = sim.make_controller("pd", model, tr, gains=gains, wrench_ext=model.wrench_ext)
    big = [sim.FeedforwardPD(c.name, c.t, c.q_d, c.qd_d, c.tau_ff + [3e3, -3e3], c.JinvT,
                             c.gains)]  # fmt: skip
    kw = {"wrench_ext": model.wrench_ext, "dt_plant": 2.5e-4, "method": "verlet"}
    for backend in ("numpy", "numba"):
        with pytest.raises(pkmdyn.errors.ConvergenceError) as err:
            sim.simulate(sim.Plant(model, None), big, tr, backend=backend, **kw)
        msg = str(err.value)
        assert msg.startswith("simulation stopped in the control period from t = 0.011 s"), msg
        assert "'pd'" in msg and "sample" not in msg and "did not converge" in msg, msg

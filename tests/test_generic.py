"""Generic loop-closure kinematics against the hand-written closed forms, finite differences
and the solver, on every preset (in the generic form) and on the machines that have no code.

Tolerances: body poses, rates and accelerations 1e-12 (absolute, SI) against the closed forms;
actuator forces and every reaction 1e-9 relative through the solver; finite differences of
the exact rates at a step h = 1e-5 s, so 1e-6 relative to the signal's size.
"""

import tomllib
from importlib import resources

import numpy as np
import pytest

from pkmdyn.dynamics import inverse_dynamics
from pkmdyn.errors import ConvergenceError, ModelError
from pkmdyn.mechanisms import MECHANISMS, default_path, mechanism_for
from pkmdyn.mechanisms.generic import Generic
from pkmdyn.model import build_model, load_model
from reference.prs3 import Prs3

#: preset -> its hand-written closed form (prs3's is retired to tests/reference)
HAND_WRITTEN = {"lomp": "ups_up", "stewart": "six_ups", "prs3": "prs3"}


@pytest.fixture(autouse=True)
def _oracles(monkeypatch):
    """The retired prs3 closed form, registered for these tests only."""
    monkeypatch.setitem(MECHANISMS, "prs3", Prs3)


def preset_data(name: str) -> dict:
    text = resources.files("pkmdyn.model.presets").joinpath(f"{name}.toml").read_text()
    return tomllib.loads(text)


def variant(name: str, mechanism: str):
    """The preset with the given mechanism (``generic`` or its closed form)."""
    data = preset_data(name)
    data["mechanism"] = mechanism
    return build_model(data, f"preset:{name}({mechanism})")


def generic_variant(name: str):
    return variant(name, "generic")


def hand_variant(name: str):
    return variant(name, HAND_WRITTEN[name])


def _path(model, step):
    tr = default_path(model)
    sl = slice(0, None, step)
    return tr.t[sl], tr.q[sl], tr.qd[sl], tr.qdd[sl]


@pytest.mark.parametrize("name", HAND_WRITTEN)
def test_generic_equals_hand_written_kinematics(name):
    model = hand_variant(name)
    hand, gen = mechanism_for(model), Generic(model)
    assert hand.name == HAND_WRITTEN[name]
    t, q, qd, qdd = _path(model, 20 if name == "stewart" else 5)
    a, b = hand.inverse(q, qd, qdd), gen.inverse(q, qd, qdd)
    for field in ("R", "r", "v", "a", "w", "wd"):
        err = np.abs(getattr(a.bodies, field) - getattr(b.bodies, field)).max()
        assert err < 1e-12, (field, err)
    for field in ("l", "ld", "ldd"):
        assert np.abs(getattr(a, field) - getattr(b, field)).max() < 1e-12, field
    assert np.abs(hand.jacobian(q[:20]) - gen.jacobian(q[:20])).max() < 1e-12
    assert np.abs(gen.forward(a.l) - q).max() < 1e-12
    gen.check_path(q, qd, qdd, t)  # the default path is inside the limits read from the file


@pytest.mark.parametrize("name", HAND_WRITTEN)
@pytest.mark.parametrize("friction", [False, True])
def test_generic_equals_hand_written_dynamics(name, friction):
    hand_model, gen_model = hand_variant(name), generic_variant(name)
    _, q, qd, qdd = _path(hand_model, 25 if name == "stewart" else 10)
    a = inverse_dynamics(hand_model, q, qd, qdd, friction=friction)
    b = inverse_dynamics(gen_model, q, qd, qdd, friction=friction)
    assert np.abs(a.tau - b.tau).max() <= 1e-9 * np.abs(a.tau).max()
    assert np.abs(a.wrench - b.wrench).max() <= 1e-9 * np.abs(a.wrench).max()
    assert np.array_equal(a.iterations, b.iterations)


@pytest.mark.parametrize("name", HAND_WRITTEN)
def test_generic_limits_are_the_hand_written_ones(name):
    """Joint angles and cones read from the file equal the closed forms' definitions."""
    model = hand_variant(name)
    hand, gen = mechanism_for(model), Generic(model)
    _, q, qd, qdd = _path(model, 25)
    a, b = hand.inverse(q, qd, qdd), gen.inverse(q, qd, qdd)
    jb = gen.joint_angles(b)
    if name == "prs3":
        ja = {f"R{i + 1}": a.theta[:, i : i + 1] for i in range(3)}
    else:
        ja = {f"U{i + 1}": a.u_angles[:, i] for i in range(a.u_angles.shape[1])}
    for joint, ang in ja.items():
        assert np.abs(ang - jb[joint]).max() < 1e-12, joint
    cones = gen.cone_angles(b)
    fields = {"lomp": {"S": "s_tilt"}, "stewart": {"U": "u_cone", "S": "s_cone"}}
    fields["prs3"] = {"S": "s_cone"}
    for kind, field in fields[name].items():
        ref = getattr(a, field)
        for i in range(ref.shape[1]):
            diff = np.cos(cones[f"{kind}{i + 1}"][0]) - np.cos(
                ref[:, i]
            )  # arccos loses digits at 0
            assert np.abs(diff).max() < 1e-12


def _fd_check(mech, q_of_t, t0, h=1e-5):
    """Exact rates and accelerations of every body against central differences."""
    q, qd, qdd = q_of_t(np.array([t0 - h, t0, t0 + h]))
    kin = mech.inverse(q, qd, qdd)
    bm = kin.bodies
    for pos, vel in (("r", "v"), ("v", "a"), ("w", "wd")):
        fd = (getattr(bm, pos)[2] - getattr(bm, pos)[0]) / (2 * h)
        ex = getattr(bm, vel)[1]
        assert np.abs(fd - ex).max() <= 1e-6 * max(1.0, np.abs(ex).max()), (pos, vel)
    Rd = (bm.R[2] - bm.R[0]) / (2 * h)  # dR/dt = [w]x R
    W = np.einsum("bij,bkj->bik", Rd, bm.R[1])
    w = np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], axis=1)
    assert np.abs(w - bm.w[1]).max() <= 1e-6 * max(1.0, np.abs(w).max())


def _wobble(home, amp):
    def q_of_t(t):
        ph = np.arange(home.size)
        s = np.sin(3.0 * t[:, None] + ph)
        c = np.cos(3.0 * t[:, None] + ph)
        return home + amp * s, 3 * amp * c, -9 * amp * s

    return q_of_t


@pytest.mark.parametrize("name", HAND_WRITTEN)
def test_generic_rates_match_finite_differences(name):
    model = generic_variant(name)
    mech = mechanism_for(model)
    amp = np.where(np.array(mech.coordinate_units) == "m", 0.01, 0.02)
    _fd_check(mech, _wobble(mech.home(), amp), 0.3)


def test_weld_that_cannot_close_is_refused():
    data = preset_data("lomp")
    w4 = next(j for j in data["joints"] if j["name"] == "W4")
    w4["centre_child"] = [0.2, 0.0, 0.0]
    with pytest.raises(ModelError, match=r"joint 'W4'.*0\.2 m apart.*reference"):
        build_model(data, "lomp-bad.toml")


def test_unreachable_pose_is_a_clear_error():
    mech = Generic(load_model("prs3"))
    with pytest.raises(ConvergenceError, match="forward kinematics.*sample 1"):
        mech.forward([[0.1, 0.1, 0.1], [0.0, 3.0, 0.0]])


@pytest.mark.parametrize("name", ["lomp", "stewart", "prs3", "delta", "fivebar", "rps3"])
def test_singularity_measure_from_the_solved_kinematics(name):
    """The limit check's singularity measure from an inverse-kinematics result's configuration
    (no second loop-closure solve) equals the one solved afresh, to round-off, along the
    default path of every preset in the generic form."""
    model = generic_variant(name)
    mech = mechanism_for(model)
    paths = hand_variant(name) if name in HAND_WRITTEN else model
    _, q, qd, _ = _path(paths, 7)
    kin = mech.inverse(q, qd)
    direct = mech.singularity_measure(q)
    reused = mech.singularity_measure(q, kin=kin)
    assert direct.min() > 0.0
    np.testing.assert_allclose(reused, direct, rtol=1e-10, atol=1e-14)

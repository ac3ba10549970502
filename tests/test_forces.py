"""Force elements ([[forces]]): spring-dampers and joint forces, checked against hand
computations (signs, reactions, power), the model-file validation and the backend refusal."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from pkmdyn.dynamics import forward_dynamics, inverse_dynamics, joint_space
from pkmdyn.errors import InputError, ModelError
from pkmdyn.mechanisms import mechanism_for
from pkmdyn.model import build_model, load_model
from pkmdyn.solver import equilibrium_residual

DATA = Path(__file__).parent / "data"


def _crank(forces, *, mass=0.0) -> dict:
    """One crank on a hinge about z at O, along +x to (1, 0, 0) at q = 0, no gravity."""
    return {
        "name": "crank",
        "gravity": [0.0, 0.0, 0.0],
        "kinematics": {"coordinates": [{"name": "theta", "joint": "M"}]},
        "load": {"body": "crank"},
        "bodies": [
            {
                "name": "crank",
                "parts": [{"kind": "rod", "mass": mass, "start": [0.0, 0, 0], "end": [1.0, 0, 0]}],
            }
        ],
        "joints": [
            {
                "name": "M",
                "type": "revolute",
                "parent": "base",
                "child": "crank",
                "centre_parent": [0.0, 0.0, 0.0],
                "centre_child": [0.0, 0.0, 0.0],
                "axis": [0.0, 0.0, 1.0],
                "actuated": True,
            }
        ],
        "forces": forces,
    }


SPRING = {
    "kind": "spring_damper",
    "name": "s",
    "body_a": "base",
    "point_a": [1.0, -1.0, 0.0],
    "body_b": "crank",
    "point_b": [1.0, 0.0, 0.0],
    "stiffness": 100.0,
    "free_length": 0.5,
}


def test_spring_sign_and_reaction_by_hand():
    # stretched 0.5 m: tension 50 N pulls the tip (1, 0) down towards (1, -1); holding it
    # needs +50 N*m about z, and the hinge pushes up with 50 N
    m = build_model(_crank([SPRING]))
    res = inverse_dynamics(m, [[0.0]], [[0.0]], [[0.0]], friction=False)
    assert res.tau[0, 0] == pytest.approx(50.0, rel=1e-12)
    assert np.allclose(res.joint("M")[0], [0.0, 50.0, 0.0, 0.0, 0.0, 50.0], atol=1e-12)
    assert res.element_power[0, 0] == 0.0


def test_damper_tension_and_power_by_hand():
    # turning at 2 rad/s the tip moves at (0, 2, 0), away from (1, -1): dL/dt = 2 m/s,
    # tension 100 * 0.5 + 30 * 2 = 110 N, power -110 * 2 = -220 W
    m = build_model(_crank([{**SPRING, "damping": 30.0}]))
    res = inverse_dynamics(m, [[0.0]], [[2.0]], [[0.0]], friction=False)
    assert res.tau[0, 0] == pytest.approx(110.0, rel=1e-12)
    assert res.element_power[0, 0] == pytest.approx(-220.0, rel=1e-12)
    assert res.drive_power[0, 0] == pytest.approx(220.0, rel=1e-12)


def test_spring_between_two_bodies_is_equal_and_opposite():
    # the same spring with its ends swapped (A the crank, B the base) gives the same answer
    m = build_model(
        _crank(
            [
                {
                    **SPRING,
                    "body_a": "crank",
                    "point_a": [1.0, 0.0, 0.0],
                    "body_b": "base",
                    "point_b": [1.0, -1.0, 0.0],
                }
            ]
        )
    )
    res = inverse_dynamics(m, [[0.0]], [[0.0]], [[0.0]], friction=False)
    assert res.tau[0, 0] == pytest.approx(50.0, rel=1e-12)


def test_joint_force_constant_and_from_csv(tmp_path):
    # a +5 N*m joint torque helps the motor: 50 - 5 = 45 N*m; from a file, interpolated
    const = {"kind": "joint_force", "name": "tq", "joint": "M", "value": 5.0}
    m = build_model(_crank([SPRING, const]))
    res = inverse_dynamics(m, [[0.0]], [[3.0]], [[0.0]], friction=False)
    assert res.tau[0, 0] == pytest.approx(45.0, rel=1e-12)
    assert res.element_power[0, 1] == pytest.approx(15.0, rel=1e-12)
    f = tmp_path / "tq.csv"
    f.write_text("t,torque_Nm\n0.0,0.0\n1.0,10.0\n2.0,10.0\n")
    data = _crank([SPRING, {"kind": "joint_force", "name": "tq", "joint": "M", "csv": "tq.csv"}])
    toml = tmp_path / "m.toml"
    _write_toml(toml, data)
    m = load_model(toml)
    t = np.array([0.0, 0.25, 1.5, 3.0])
    z = np.zeros((4, 1))
    res = inverse_dynamics(m, z, z, z, friction=False, t=t)
    assert np.allclose(res.tau[:, 0], 50.0 - np.array([0.0, 2.5, 10.0, 10.0]), rtol=1e-12)
    with pytest.raises(InputError, match="give the sample times"):
        inverse_dynamics(m, z, z, z, friction=False)


def _write_toml(path: Path, data: dict) -> None:
    """A minimal TOML writer for the dicts of these tests (tables, arrays of tables)."""

    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return f'"{v}"'
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {val(x)}" for k, x in v.items()) + " }"
        return repr(float(v)) if isinstance(v, float) else str(v)

    top, tables = [], []
    for k, v in data.items():
        if isinstance(v, list) and v and isinstance(v[0], dict) and k != "coordinates":
            for item in v:
                tables.append(f"[[{k}]]\n" + "".join(f"{a} = {val(b)}\n" for a, b in item.items()))
        elif isinstance(v, dict):
            tables.append(f"[{k}]\n" + "".join(f"{a} = {val(b)}\n" for a, b in v.items()))
        else:
            top.append(f"{k} = {val(v)}\n")
    path.write_text("".join(top) + "\n".join(tables))
    tomllib.loads(path.read_text())  # the writer's own check


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("t,v\n0,1\n0,2\n", "line 3: times must increase"),
        ("time,v\n0,1\n1,2\n", "header 't,<value>'"),
        ("t,v\n0,1\n", "at least two rows"),
        ("t,v\n0,1\n1,x\n", "line 3: expected two finite numbers"),
    ],
)
def test_bad_csv_is_a_one_line_error_naming_the_file(tmp_path, text, match):
    (tmp_path / "f.csv").write_text(text)
    toml = tmp_path / "m.toml"
    _write_toml(toml, _crank([{"kind": "joint_force", "name": "f", "joint": "M", "csv": "f.csv"}]))
    with pytest.raises(ModelError, match=match) as err:
        load_model(toml)
    msg = str(err.value)
    assert "\n" not in msg and str(tmp_path / "f.csv") in msg


@pytest.mark.parametrize(
    ("force", "match"),
    [
        ({**SPRING, "stiffnes": 1.0}, "unknown field"),
        ({**SPRING, "body_b": "nope"}, "unknown body 'nope'"),
        ({**SPRING, "stiffness": -1.0}, "greater than or equal"),
        ({"kind": "joint_force", "name": "f", "joint": "M"}, "either 'value' or 'csv'"),
        ({"kind": "joint_force", "name": "f", "joint": "M", "value": 1.0, "axis": 2}, "no coord"),
        ({"kind": "joint_force", "name": "f", "joint": "X", "value": 1.0}, "unknown joint"),
        ({"kind": "gravity_spring", "name": "f"}, "forces"),
    ],
)
def test_schema_refuses_bad_force_elements(force, match):
    with pytest.raises(ModelError, match=match):
        build_model(_crank([force]))


def test_fourbar_spring_power_balance_with_friction():
    """d(kinetic energy)/dt = drive + friction + gravity + spring-damper power along a path,
    with friction (friction power <= 0), on the four-bar of tests/data with masses added."""
    data = tomllib.loads((DATA / "fourbar_static.toml").read_text())
    for b in data["bodies"]:
        for p in b["parts"]:
            p["mass"] = 1.5 if b["name"] != "coupler" else p["mass"]
    data["forces"][0]["damping"] = 20.0
    m = build_model(data)
    t = np.linspace(0.0, 1.0, 41)
    th0 = np.pi / 3
    w = 2 * np.pi
    q = (th0 + 0.4 * np.sin(w * t))[:, None]
    qd = (0.4 * w * np.cos(w * t))[:, None]
    qdd = (-0.4 * w * w * np.sin(w * t))[:, None]
    res = inverse_dynamics(m, q, qd, qdd, friction=True, t=t)
    bm = mechanism_for(m).inverse(q, qd, qdd).bodies
    ke_rate = np.zeros(t.size)
    p_grav = np.zeros(t.size)
    for k, b in enumerate(m.bodies):
        rho = bm.R[:, k] @ b.com
        vc = bm.v[:, k] + np.cross(bm.w[:, k], rho)
        ac = (
            bm.a[:, k]
            + np.cross(bm.wd[:, k], rho)
            + np.cross(bm.w[:, k], np.cross(bm.w[:, k], rho))
        )
        I = bm.R[:, k] @ b.inertia @ np.swapaxes(bm.R[:, k], 1, 2)
        ke_rate += b.mass * np.einsum("ni,ni->n", vc, ac)
        ke_rate += np.einsum("ni,nij,nj->n", bm.w[:, k], I, bm.wd[:, k])
        p_grav += b.mass * vc @ m.gravity
    supplied = (
        res.drive_power.sum(1) + res.friction_power.sum(1) + res.element_power.sum(1) + p_grav
    )
    scale = np.abs(res.drive_power).max()
    assert np.abs(supplied - ke_rate).max() < 1e-9 * scale
    assert np.all(res.friction_power <= 0.0) and res.friction_power.min() < -1e-3
    assert np.abs(res.element_power).max() > 1.0  # the spring-damper does work here
    # the members' equilibrium with the spring in the applied loads
    assert np.abs(equilibrium_residual(m, bm, res, t=t)).max() < 1e-9 * scale
    # forward dynamics from these torques gives the accelerations back (spring included)
    fwd = forward_dynamics(m, q, qd, res.tau, friction=True, t=t)
    assert np.allclose(fwd.qdd, qdd, rtol=1e-8, atol=1e-8 * np.abs(qdd).max())
    # joint space (frictionless): M qdd + h + g = J^T tau + Q_ext, Q_ext holding the spring
    r0 = inverse_dynamics(m, q, qd, qdd, friction=False, t=t)
    js = joint_space(m, q, qd, t=t)
    lhs = np.einsum("nij,nj->ni", js.M, qdd) + js.h + js.g
    rhs = np.einsum("nai,na->ni", js.J, r0.tau) + js.Q_ext
    assert np.abs(lhs - rhs).max() < 1e-9 * np.abs(r0.tau).max()


def test_model_json_lists_the_force_elements():
    from pkmdyn.model import model_to_dict

    d = model_to_dict(build_model(_crank([SPRING])))
    assert d["forces"][0]["stiffness_N_per_m"] == 100.0 and d["forces"][0]["body_a"] == "base"


def test_compiled_backend_refuses_force_elements():
    pytest.importorskip("numba")
    from pkmdyn.dynamics import Solver

    with pytest.raises(InputError, match="force elements run on backend='numpy'"):
        Solver(build_model(_crank([SPRING], mass=1.0)), backend="numba")


def test_massless_crank_with_a_csv_force_names_the_mass_not_the_times(tmp_path):
    """The mass check on a failed forward dynamics needs only M(q): a force read from a file
    (which needs t) must not replace the real reason with an unrelated error. (The compiled
    backend refuses force elements up front.)"""
    (tmp_path / "tq.csv").write_text("t,torque_Nm\n0.0,0.0\n1.0,10.0\n")
    toml = tmp_path / "m.toml"
    force = {"kind": "joint_force", "name": "tq", "joint": "M", "csv": "tq.csv"}
    _write_toml(toml, _crank([force]))
    m = load_model(toml)
    t = np.array([0.0, 0.5, 1.0])
    z = np.zeros((3, 1))
    with pytest.raises(ModelError, match=r"sample 0: the mass matrix M\(q\) is singular"):
        forward_dynamics(m, z, z, z, friction=False, t=t)

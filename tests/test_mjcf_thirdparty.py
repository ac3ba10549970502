"""Third-party closed-chain MJCF files (tests/data/, with their licences) against MuJoCo.

For each file: import, assemble at the keyframe (closure residual <= 1e-10 m), and compare
pkmdyn's frictionless forward dynamics with MuJoCo's on the same file, MuJoCo's springs,
damping, armature, frictionloss, limits, contacts and actuators switched off and the actuator
forces applied as generalised forces:

* **rigid, from MuJoCo's own quantities** at rest (qvel = 0): qacc and the loop forces from
  MuJoCo's mass matrix, bias forces and equality Jacobian, M qacc + c = tau + J^T lambda,
  J qacc = 0 — agreement 1e-9 relative (joint accelerations of every tree hinge by name, the
  cut joints' forces = -lambda);
* **MuJoCo's own soft solver** (mj_forward, solref 2e-5 s, solimp 0.9999) in motion: joint
  accelerations and efc_force within 1e-3 relative, the accuracy the constraint softness allows
  (its regularisation is (1 - 0.9999)/0.9999 = 1e-4 of the constraint-space inertia).

Loop forces are compared where MuJoCo's rigid problem determines them: lambda's component in
the row space of J (J^T lambda is unique; along the null space of J^T — a planar loop closed by
a connect, whose out-of-plane row is zero — MuJoCo's lambda is any value). pkmdyn determines
that component through the relief the importer applies (``universal_hinges``).

The Menagerie files are vendored without their meshes (binary STL/OBJ): the importer and
:func:`compile_mjcf` remove the mesh geoms before MuJoCo compiles (``meshes="auto"``), which
is exact where every moving body has an ``<inertial>``. In ``2f85.xml`` the two
``*_silicone_pad`` bodies have none — MuJoCo computes their mass from the silicone pad mesh —
so the importer refuses the file as it is (tested), and the comparison runs on a copy with
those two bodies removed (:func:`_robotiq_without_silicone_pads`; the pads' mass, a few grams
of the finger tips, is then absent on both sides).
"""

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

import pkmdyn  # noqa: E402
from pkmdyn.errors import ModelError  # noqa: E402
from pkmdyn.io.mjcf_import import compile_mjcf, import_mjcf, mjcf_spec  # noqa: E402
from pkmdyn.mechanisms.generic import check_report  # noqa: E402
from pkmdyn.model import build_model  # noqa: E402

DATA = Path(__file__).parent / "data"
GEPETTO = DATA / "gepetto_5bar_iso3d" / "5bar_iso3d.xml"
ROBOTIQ = DATA / "menagerie_robotiq_2f85" / "2f85.xml"
CASSIE = DATA / "menagerie_agility_cassie" / "cassie.xml"
SIDES = ("left", "right")


def _robotiq_without_silicone_pads(tmp_path):
    """``2f85.xml`` with its two ``*_silicone_pad`` bodies removed (each holds only the visual
    silicone mesh, the source of its mass): the documented modified copy."""
    text, n = re.subn(
        r'\n *<body name="(left|right)_silicone_pad">\n.*?</body>',
        "",
        ROBOTIQ.read_text(),
        flags=re.S,
    )
    assert n == 2
    out = tmp_path / "2f85_without_silicone_pads.xml"
    out.write_text(text)
    return out


#: file (or a maker of a modified copy) -> importer options that make it a determinate machine
CASES = {
    "gepetto_5bar_iso3d": (GEPETTO, {}),
    # each finger is a planar five-bar (base, driver, coupler, follower, spring link) closed by
    # a connect: its out-of-plane closure row is redundant, released by making the coupler
    # hinges universal; the joint equality mirroring the two drivers has no pkmdyn element
    # (dropped, listed) and the file's one actuator drives a tendon (listed): the drivers and
    # the spring links (springs switched off, as in MuJoCo here) are zero-torque actuated
    "menagerie_robotiq_2f85": (
        _robotiq_without_silicone_pads,
        {
            "drop_couplings": True,
            "universal_hinges": tuple(f"{s}_coupler_joint" for s in ("right", "left")),
            "actuate": tuple(
                f"{s}_{j}_joint" for s in ("right", "left") for j in ("driver", "spring_link")
            ),
        },
    ),
    # a floating base welded to the world at the keyframe (a test of the legs' closed chains);
    # per leg: the plantar rod closes a planar four-bar by a connect (its out-of-plane row is
    # redundant: the plantar-rod hinge made universal), the achilles rod is spherical at both
    # ends (its spin about its own line is a coordinate: spin_balls), and the shin and heel
    # springs are free hinges (springs off): zero-torque actuated
    "menagerie_agility_cassie": (
        CASSIE,
        {
            "fix_base": True,
            "universal_hinges": tuple(f"{s}-plantar-rod" for s in SIDES),
            "spin_balls": tuple(f"{s}-achilles-rod" for s in SIDES),
            "actuate": tuple(f"{s}-{j}" for s in SIDES for j in ("shin", "heel-spring")),
        },
    ),
}


def _mujoco_plain(path, imp, options):
    """The same file in MuJoCo (meshes removed as the importer does), everything pkmdyn does
    not model switched off; with ``fix_base`` the free root joints are deleted and their bodies
    placed at the imported reference pose (MuJoCo's form of a base welded to the world)."""
    full = compile_mjcf(path, meshes=options.get("meshes", "auto"))
    spec = mjcf_spec(path, meshes=options.get("meshes", "auto"))
    if options.get("fix_base"):
        for b in spec.worldbody.bodies:
            for j in b.joints:
                if j.type == mujoco.mjtJoint.mjJNT_FREE:
                    a = full.jnt_qposadr[full.body_jntadr[full.body(b.name).id]]
                    b.pos, b.quat = imp.qpos[a : a + 3], imp.qpos[a + 3 : a + 7]
                    spec.delete(j)
        for k in list(spec.keys):
            spec.delete(k)
    mm = spec.compile()
    D = mujoco.mjtDisableBit
    for flag in (
        "mjDSBL_CONTACT",
        "mjDSBL_LIMIT",
        "mjDSBL_ACTUATION",
        "mjDSBL_SPRING",
        "mjDSBL_DAMPER",
        "mjDSBL_FRICTIONLOSS",
        "mjDSBL_REFSAFE",
    ):
        mm.opt.disableflags |= int(getattr(D, flag))
    mm.dof_armature[:] = 0.0
    mm.opt.jacobian = int(mujoco.mjtJacobian.mjJAC_DENSE)
    mm.opt.tolerance = 1e-14
    mm.opt.iterations = 1000
    mm.eq_solref[:] = [2e-5, 1.0]
    mm.eq_solimp[:] = [0.9999, 0.9999, 0.001, 0.5, 2.0]
    d = mujoco.MjData(mm)
    keep = np.zeros(mm.neq, np.uint8)
    for e in range(mm.neq):
        keep[e] = mm.eq_type[e] in (0, 1) and mm.eq_active0[e]  # connect, weld
    d.eq_active[:] = keep
    for j in range(mm.njnt):  # qpos joint by joint (the fixed model has fewer)
        a, n = mm.jnt_qposadr[j], {0: 7, 1: 4}.get(int(mm.jnt_type[j]), 1)
        af = full.jnt_qposadr[full.joint(mujoco.mj_id2name(mm, mujoco.mjtObj.mjOBJ_JOINT, j)).id]
        d.qpos[a : a + n] = imp.qpos[af : af + n]
    return mm, d


def _bodies_jac(mm, d, model):
    """Stacked MuJoCo Jacobians (6 nb, nv) of pkmdyn's bodies that are MuJoCo bodies: origin
    velocity, angular (and their indices)."""
    rows, which = [], []
    for k, b in enumerate(model.bodies):
        if not b.frame.startswith("MuJoCo body"):
            continue
        i = mujoco.mj_name2id(mm, mujoco.mjtObj.mjOBJ_BODY, b.frame.split("'")[1])
        jp, jr = np.zeros((3, mm.nv)), np.zeros((3, mm.nv))
        mujoco.mj_jac(mm, d, jp, jr, d.xpos[i], i)
        rows += [jp, jr]
        which.append(k)
    return np.vstack(rows), which


def _tree_dof(mm, model):
    """(MuJoCo dof, pkmdyn tree coordinate, name) of every hinge/slide that is a pkmdyn
    revolute or prismatic tree joint of the same name, or the first axis of a universal one
    (a hinge relieved by universal_hinges); and the tree coordinates of those second axes."""
    kt = model.kintree
    out, second = [], []
    for j in range(mm.njnt):
        n = mujoco.mj_id2name(mm, mujoco.mjtObj.mjOBJ_JOINT, j)
        if mm.jnt_type[j] not in (2, 3) or n not in model.joint_ids:
            continue
        k = model.joint_index(n)
        typ = model.joints[k].type
        if model.topology.is_tree[k] and typ in ("revolute", "prismatic", "universal"):
            b = int(model.topology.child[k])
            out.append((int(mm.jnt_dofadr[j]), int(kt.v_first[b]), n))
            if typ == "universal":
                second.append(int(kt.v_first[b]) + 1)
    return out, second


def _cut_rows(mm, d, model):
    """{pkmdyn cut joint: rows of d.efc_*} for the connect equalities (3 rows each)."""
    eq_rows = np.flatnonzero(d.efc_type == int(mujoco.mjtConstraint.mjCNSTR_EQUALITY))
    out, at = {}, 0
    for e in range(mm.neq):
        if not d.eq_active[e]:
            continue
        n = 3 if mm.eq_type[e] == 0 else 6
        name = mujoco.mj_id2name(mm, mujoco.mjtObj.mjOBJ_EQUALITY, e)
        if name is None:
            name = f"connect{e}" if mm.eq_type[e] == 0 else f"weld{e}"
        if name in model.joint_ids:
            out[name] = eq_rows[at : at + n]
        at += n
    return out


def _loop_force_err(J, cut, lam, fd):
    """Relative difference of the loop forces (pkmdyn's cut joints' -force vs lambda) in the row
    space of J (both projected: the null space of J^T is not determined by MuJoCo's problem)."""
    if not cut:
        return 0.0, 0
    U, sv, _ = np.linalg.svd(J)
    rank = int(np.sum(sv > 1e-9 * sv[0]))
    N = U[:, rank:]
    lam_pk = np.zeros(J.shape[0])
    rows_of = {}
    base = min(int(r[0]) for r in cut.values())
    for n, rows in cut.items():
        rows_of[n] = rows - base
        lam_pk[rows - base] = -fd.reactions.joint(n)[0, :3]
    P = np.eye(J.shape[0]) - N @ N.T
    scale = np.abs(lam_pk).max()
    return float(np.abs(P @ lam_pk - P @ lam).max() / scale), N.shape[1]


def _compare(path, options, seed=0):
    imp = import_mjcf(path, **options)
    model = build_model(imp.data, imp.source)
    mech = pkmdyn.mechanism_for(model)
    res = check_report(model)["reference_residual"]
    assert res <= 1e-10
    mm, d = _mujoco_plain(path, imp, options)
    rng = np.random.default_rng(seed)
    q = model.kintree.q_ref[None]
    na = len(model.actuators)
    out = {"closure residual [m]": res}
    # --- at rest: rigid equations from MuJoCo's M, c, J
    tau = rng.normal(0.0, 1.0, (1, na)) * _tau_scale(model)
    spins = [i for i, a in enumerate(model.actuators) if a.endswith("_spin")]
    tau[0, spins] = 0.0  # a ball's spin: zero torque (MuJoCo has no actuator there)
    fd = pkmdyn.forward_dynamics(model, q, np.zeros((1, na)), tau, friction=False)
    kin = mech.inverse(q, np.zeros((1, na)), fd.qdd)
    mujoco.mj_forward(mm, d)
    eqr = d.efc_type == int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)
    J = d.efc_J.reshape(d.nefc, mm.nv)[eqr]
    M = np.zeros((mm.nv, mm.nv))
    mujoco.mj_fullM(mm, d, M)
    qf = np.zeros(mm.nv)
    act_dof = {}
    for i, a in enumerate(model.actuators):
        if i in spins:
            continue
        jid = mujoco.mj_name2id(mm, mujoco.mjtObj.mjOBJ_JOINT, a)
        act_dof[a] = int(mm.jnt_dofadr[jid])
        qf[act_dof[a]] = tau[0, i]
    K = np.block([[M, -J.T], [J, np.zeros((J.shape[0], J.shape[0]))]])
    sol = np.linalg.lstsq(K, np.r_[qf - d.qfrc_bias, np.zeros(J.shape[0])], rcond=None)[0]
    qacc, lam = sol[: mm.nv], sol[mm.nv :]
    pairs, second = _tree_dof(mm, model)
    scale = np.abs(qacc).max()
    out["rest: qacc rel err"] = max(abs(qacc[a] - kin.xdd[0, v]) for a, v, _ in pairs) / scale
    out["rest: relieved axes qdd rel"] = (
        max(abs(kin.xdd[0, v]) for v in second) / scale if second else 0.0
    )
    # a ball's spin: MuJoCo's relative angular acceleration (child frame) along the spin axis
    spin_err = 0.0
    for i in spins:
        ball = model.actuators[i][: -len("_spin")]
        jb = mm.joint(ball)
        e = np.array(model.joint(model.actuators[i]).axis)  # rod frame = MuJoCo body frame
        a = int(jb.dofadr[0])
        v = int(model.kintree.v_first[model.topology.child[model.joint_index(model.actuators[i])]])
        spin_err = max(spin_err, abs(qacc[a : a + 3] @ e - kin.xdd[0, v]) / scale)
    out["rest: spin qacc rel err"] = spin_err
    cut = _cut_rows(mm, d, model)
    out["rest: loop force rel err"], out["redundant rows"] = _loop_force_err(J, cut, lam, fd)
    # --- in motion: MuJoCo's soft solver
    qd = rng.normal(0.0, 0.5, (1, na))
    fd = pkmdyn.forward_dynamics(model, q, qd, tau, friction=False)
    kin = mech.inverse(q, qd, fd.qdd)
    mujoco.mj_kinematics(mm, d)
    mujoco.mj_comPos(mm, d)
    Jb, which = _bodies_jac(mm, d, model)
    V = np.concatenate([np.r_[kin.bodies.v[0, b], kin.bodies.w[0, b]] for b in which])
    d.qvel[:] = np.linalg.lstsq(Jb, V, rcond=None)[0]
    assert np.abs(Jb @ d.qvel - V).max() < 1e-9 * max(1.0, np.abs(V).max())
    d.qfrc_applied[:] = 0.0
    for i, a in enumerate(model.actuators):
        if a in act_dof:
            d.qfrc_applied[act_dof[a]] = tau[0, i]
    mujoco.mj_forward(mm, d)
    scale = np.abs(d.qacc).max()
    out["motion: qacc rel err (soft)"] = (
        max(abs(d.qacc[a] - kin.xdd[0, v]) for a, v, _ in pairs) / scale
    )
    cut = _cut_rows(mm, d, model)
    if cut:
        eqr = d.efc_type == int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)
        J = d.efc_J.reshape(d.nefc, mm.nv)[eqr]
        out["motion: loop force rel err (soft)"] = _loop_force_err(J, cut, d.efc_force[eqr], fd)[0]
    return imp, model, out


def _tau_scale(model):
    """Actuator forces of the machine's size [N·m]: its weight times 0.1 m."""
    return 0.1 * 9.81 * sum(b.mass for b in model.bodies)


@pytest.mark.parametrize("case", sorted(CASES))
def test_against_mujoco(case, tmp_path):
    path, options = CASES[case]
    path = path(tmp_path) if callable(path) else path
    imp, model, out = _compare(path, options)
    print(case, {k: f"{v:.2e}" for k, v in out.items()})
    assert out["closure residual [m]"] <= 1e-10
    assert out["rest: qacc rel err"] < 1e-9
    assert out["rest: relieved axes qdd rel"] < 1e-9
    assert out["rest: spin qacc rel err"] < 1e-9
    assert out["rest: loop force rel err"] < 1e-9
    assert out["motion: qacc rel err (soft)"] < 1e-3
    if "motion: loop force rel err (soft)" in out:
        assert out["motion: loop force rel err (soft)"] < 1e-3
    assert out["redundant rows"] == len(options.get("universal_hinges", ()))


def test_frictionless_model_solves_with_friction_on():
    """A model without any friction law (no friction scalar at all): the friction-converged
    solve is the frictionless one (the tree solver's empty-scalar case)."""
    imp = import_mjcf(GEPETTO)
    model = build_model(imp.data, imp.source)
    assert all(j.friction is None for j in model.joints)
    q = model.kintree.q_ref[None]
    na = len(model.actuators)
    qd = np.full((1, na), 0.3)
    tau = np.array([[0.7, -0.4]])
    f0 = pkmdyn.forward_dynamics(model, q, qd, tau, friction=False)
    f1 = pkmdyn.forward_dynamics(model, q, qd, tau, friction=True)
    np.testing.assert_array_equal(f1.qdd, f0.qdd)
    r0 = pkmdyn.inverse_dynamics(model, q, qd, f0.qdd, friction=False)
    r1 = pkmdyn.inverse_dynamics(model, q, qd, f0.qdd, friction=True)
    np.testing.assert_allclose(r1.tau, tau, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(r1.tau, r0.tau)


def test_robotiq_as_vendored_is_refused_naming_the_mesh_mass_body():
    """The silicone pads take their mass from meshes that are not vendored: refused, naming the
    body and its line; the vendored bytes stay Menagerie's."""
    with pytest.raises(ModelError, match=r"body 'right_silicone_pad' \(line 106\).*mesh") as e:
        import_mjcf(ROBOTIQ, drop_couplings=True, check=False)
    assert "\n" not in str(e.value) and "left_silicone_pad" in str(e.value)
    with pytest.raises(ModelError, match="cannot read it"):
        import_mjcf(ROBOTIQ, meshes="keep")


def test_reliefs_and_couplings_are_listed():
    imp = import_mjcf(CASSIE, **CASES["menagerie_agility_cassie"][1])
    w = "\n".join(imp.warnings)
    assert "hinge 'left-plantar-rod' made a universal joint" in w
    assert "meshes removed" in w and "textures removed" in w
    assert "joint springs (stiffness): left-shin, left-heel-spring" in w
    assert any("ball 'right-achilles-rod' (spin_balls)" in n for n in imp.notes)
    assert [j["type"] for j in imp.data["joints"] if j["name"] == "left-achilles-rod"] == [
        "universal"
    ]
    with pytest.raises(ModelError, match="not a determinate.*redundant.*universal-hinge"):
        import_mjcf(CASSIE, **{**CASES["menagerie_agility_cassie"][1], "universal_hinges": ()})
    with pytest.raises(ModelError, match="spin_balls 'left-knee': not a ball"):
        import_mjcf(CASSIE, fix_base=True, spin_balls=("left-knee",), check=False)


def test_cli_imports_cassie_with_the_reliefs(tmp_path):
    out = tmp_path / "cassie.toml"
    opts = CASES["menagerie_agility_cassie"][1]
    cmd = [sys.executable, "-m", "pkmdyn.cli", "import", "mjcf", str(CASSIE), "-o", str(out)]
    cmd += ["--fix-base"] + [f"--universal-hinge={n}" for n in opts["universal_hinges"]]
    cmd += [f"--spin-ball={n}" for n in opts["spin_balls"]]
    cmd += [f"--actuate={n}" for n in opts["actuate"]]
    p = subprocess.run(cmd, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert "degrees of freedom 16 = actuators 16" in p.stdout
    m = pkmdyn.load_model(out)
    assert m.joint("left-plantar-rod").type == "universal"
    assert "left-achilles-rod_spin" in m.actuators


def test_gepetto_converter_reproduces_the_vendored_file():
    spec = importlib.util.spec_from_file_location("convert", GEPETTO.parent / "convert.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    text = mod.convert(
        (GEPETTO.parent / "robot.urdf").read_text(), (GEPETTO.parent / "robot.yaml").read_text()
    )
    assert text == GEPETTO.read_text()

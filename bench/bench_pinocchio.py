"""Third-party anchor: Pinocchio's closed-chain inverse dynamics, per preset, next to pkmdyn's
frictionless inverse dynamics (numpy and numba backends) in the same run. Run with `make bench`
or `python bench/bench_pinocchio.py [--quick]`; skips (exit 0) with the reason when
``import pinocchio`` fails (``pip install pin``).

The Pinocchio model is built by hand from pkmdyn's MJCF layout (``pkmdyn.io.mjcf.mjcf_layout``):
the same spanning tree, bodies, joint axes and anchors, and pkmdyn's exact masses, COMs and
inertias (no MuJoCo padding of massless or planar bodies). MuJoCo joints map to Pinocchio joints:
hinge -> JointModelRevoluteUnaligned, slide -> JointModelPrismaticUnaligned (axes in the child
frame at the reference pose, joint frame at the anchor), ball -> JointModelSpherical, free ->
JointModelFreeFlyer; a weld tree joint appends its body to the parent's joint. States come from
``pkmdyn.io.mjcf.mujoco_state`` (quaternions reordered to (x, y, z, w); a free joint's linear
velocity and acceleration turned into Pinocchio's local spatial form).

Per pose the closed-chain inverse dynamics is assembled as

    rnea(q, v, a) - J_load^T w_ext = B tau + G^T lambda,

with rnea = M a + h (one RNEA call, gravity included), J_load the LOCAL_WORLD_ALIGNED Jacobian of
the load body's frame (w_ext = [f; m] at its origin, base frame [N, N·m]), B the actuated slide
columns, G = J_site_parent - J_site_child (translation rows for a spherical cut joint, all six for a
weld) of every loop-closing joint, and one small dense solve (least squares if not square) for
(tau, lambda). The timed loop is a Python loop over poses (computeJointJacobians +
updateFramePlacements + getFrameJacobian per site + rnea + solve), the honest "loop over
Pinocchio" anchor; it is *given* the full tree state (the loop-closure kinematics is done once by
pkmdyn, outside the timing), whereas pkmdyn's timings include the kinematics from the mechanism's
coordinates. Merges into bench/out/bench.json, per preset: pinocchio_id_samples_per_s,
pinocchio_id_single_pose_us, pinocchio_agreement_rel (max |tau_pin - tau_pkmdyn| / max |tau| over
~50 samples of the default path, frictionless). Wall time on this machine; best of a few runs.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent / "out" / "bench.json"
AGREE_TOL = 1e-8


def best(f, repeat=5):
    t = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        t.append(time.perf_counter() - t0)
    return min(t)


def build_pinocchio(pin, model):
    """Pinocchio model of ``model``'s MJCF tree, its site frames and index maps.

    Returns
    -------
    pm : pinocchio.Model
    info : dict
        ``joints``: per MuJoCo joint (layout order) the Pinocchio (idx_q, idx_v, kind);
        ``sites``: per loop-closing joint (layout ``cut`` order) (frame_parent, frame_child, rows);
        ``load``: frame id of the load body's origin; ``act``: velocity indices of the actuated
        slides in the model's actuator order.
    """
    from pkmdyn.io.mjcf import mjcf_layout

    lay = mjcf_layout(model)
    topo = model.topology
    nb = topo.nb
    Rg = np.concatenate([lay.R_ref, np.eye(3)[None]])
    rg = np.concatenate([lay.r_ref, np.zeros((1, 3))])
    tree_of = {int(topo.child[k]): int(k) for k in np.flatnonzero(topo.is_tree)}
    by_body: dict[int, list] = {}
    for mj in lay.joints:
        by_body.setdefault(mj.body, []).append(mj)
    pm = pin.Model()
    pm.gravity = pin.Motion(np.asarray(model.gravity, float), np.zeros(3))
    # attach[b] = (pinocchio joint id, placement of body b's frame in that joint's frame)
    attach = {nb: (0, pin.SE3.Identity())}
    jid_of: dict[str, int] = {}
    for b in lay.bodies:
        k = tree_of[b]
        j = model.joints[k]
        mp = lay.mj_parent[b]
        pj, X_pj_mp = attach[mp]
        X_mp_b = pin.SE3(Rg[mp].T @ Rg[b], Rg[mp].T @ (rg[b] - rg[mp]))
        mjs = by_body.get(b, [])
        if not mjs:  # weld: rigidly on the parent's joint
            attach[b] = (pj, X_pj_mp * X_mp_b)
        else:
            anchor = np.zeros(3) if j.centre_child is None else np.asarray(j.centre_child, float)
            if mjs[0].kind == "free":
                anchor = np.zeros(3)
                place = pin.SE3.Identity()  # free joint: absolute pose in the base frame
            else:
                place = X_pj_mp * X_mp_b * pin.SE3(np.eye(3), anchor)
            jid = pj
            for i, mj in enumerate(mjs):
                if mj.kind == "hinge":
                    jm = pin.JointModelRevoluteUnaligned(*mj.axis_child)
                elif mj.kind == "slide":
                    jm = pin.JointModelPrismaticUnaligned(*mj.axis_child)
                elif mj.kind == "ball":
                    jm = pin.JointModelSpherical()
                else:
                    jm = pin.JointModelFreeFlyer()
                jid = pm.addJoint(jid, jm, place if i == 0 else pin.SE3.Identity(), mj.name)
                jid_of[mj.name] = jid
            attach[b] = (jid, pin.SE3(np.eye(3), -anchor))
        body = model.bodies[b]
        jid, X = attach[b]
        inertia = pin.Inertia(
            float(body.mass), np.asarray(body.com, float), np.asarray(body.inertia, float)
        )
        pm.appendBodyToJoint(jid, inertia, X)
        pm.addFrame(pin.Frame(body.name, jid, 0, X, pin.FrameType.BODY))

    def site(b, point, name):
        jid, X = attach[b]
        return pm.addFrame(
            pin.Frame(
                name,
                jid,
                0,
                X * pin.SE3(np.eye(3), np.asarray(point, float)),
                pin.FrameType.OP_FRAME,
            )
        )

    sites = []
    for k in lay.cut:
        j = model.joints[k]
        p, c = int(topo.parent[k]), int(topo.child[k])
        fp = site(p, j.centre_parent, f"{j.name}_parent")
        fc = site(c, np.zeros(3) if j.centre_child is None else j.centre_child, f"{j.name}_child")
        sites.append((fp, fc, 3 if j.type == "spherical" else 6))
    joints = [
        (pm.joints[jid_of[mj.name]].idx_q, pm.joints[jid_of[mj.name]].idx_v, mj.kind)
        for mj in lay.joints
    ]
    act_name = {}  # an actuated joint's one slide (prismatic) or hinge (revolute)
    for mj in lay.joints:
        if mj.kind in ("slide", "hinge"):
            act_name.setdefault(mj.joint, mj.name)
    act = [pm.joints[jid_of[act_name[k]]].idx_v for k, j in enumerate(model.joints) if j.actuated]
    load = pm.getFrameId(model.load_body)
    return pm, {"joints": joints, "sites": sites, "load": load, "act": act, "layout": lay}


def pin_states(pm, info, model, kin):
    """Pinocchio (q, v, a) (N, nq), (N, nv), (N, nv) from pkmdyn kinematics."""
    from pkmdyn.io.mjcf import mujoco_state

    qpos, qvel, qacc = mujoco_state(model, kin)
    N = qpos.shape[0]
    q, v, a = np.zeros((N, pm.nq)), np.zeros((N, pm.nv)), np.zeros((N, pm.nv))
    for mj, (iq, iv, kind) in zip(info["layout"].joints, info["joints"], strict=True):
        i, d = mj.qposadr, mj.dofadr
        if kind in ("hinge", "slide"):
            q[:, iq], v[:, iv], a[:, iv] = qpos[:, i], qvel[:, d], qacc[:, d]
        elif kind == "ball":
            q[:, iq : iq + 3], q[:, iq + 3] = qpos[:, i + 1 : i + 4], qpos[:, i]
            v[:, iv : iv + 3], a[:, iv : iv + 3] = qvel[:, d : d + 3], qacc[:, d : d + 3]
        else:  # free: MuJoCo (r, quat wxyz; v base frame, w body) -> Pinocchio local spatial
            quat = qpos[:, i + 3 : i + 7]
            q[:, iq : iq + 3] = qpos[:, i : i + 3]
            q[:, iq + 3 : iq + 6], q[:, iq + 6] = quat[:, 1:], quat[:, 0]
            R = kin.bodies.R[:, mj.body]
            w_loc = qvel[:, d + 3 : d + 6]
            v_loc = np.einsum("nji,nj->ni", R, qvel[:, d : d + 3])
            a_loc = np.einsum("nji,nj->ni", R, qacc[:, d : d + 3]) - np.cross(w_loc, v_loc)
            v[:, iv : iv + 3], v[:, iv + 3 : iv + 6] = v_loc, w_loc
            a[:, iv : iv + 3], a[:, iv + 3 : iv + 6] = a_loc, qacc[:, d + 3 : d + 6]
    return q, v, a


def make_solver(pin, pm, info):
    """One-pose closed-chain inverse dynamics: (q, v, a, w_ext (6,)) -> tau (na,) [N]."""
    data = pm.createData()
    LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    sites, load, act = info["sites"], info["load"], info["act"]
    nv, na = pm.nv, len(act)
    nc = sum(s[2] for s in sites)
    A = np.zeros((nv, na + nc))
    A[act, np.arange(na)] = 1.0
    square = A.shape[0] == A.shape[1]

    def solve(q, v, a, w):
        pin.computeJointJacobians(pm, data, q)
        pin.updateFramePlacements(pm, data)
        r = 0
        for fp, fc, rows in sites:
            G = pin.getFrameJacobian(pm, data, fp, LWA) - pin.getFrameJacobian(pm, data, fc, LWA)
            A[:, na + r : na + r + rows] = G[:rows].T
            r += rows
        rhs = pin.rnea(pm, data, q, v, a) - pin.getFrameJacobian(pm, data, load, LWA).T @ w
        x = np.linalg.solve(A, rhs) if square else np.linalg.lstsq(A, rhs, rcond=None)[0]
        return x[:na]

    return solve


def bench_preset(pin, name: str, quick: bool) -> dict:
    import pkmdyn

    model = pkmdyn.load_model(name)
    tr = pkmdyn.default_path(model)
    mech = pkmdyn.mechanism_for(model)
    we = np.asarray(model.wrench_ext, float)
    pm, info = build_pinocchio(pin, model)
    solve = make_solver(pin, pm, info)
    # agreement on ~50 samples of the default path
    idx = np.unique(np.linspace(0, tr.q.shape[0] - 1, 50).round().astype(int))
    qs, qds, qdds = tr.q[idx], tr.qd[idx], tr.qdd[idx]
    P = pin_states(pm, info, model, mech.inverse(qs, qds, qdds))
    tau_pin = np.array([solve(P[0][n], P[1][n], P[2][n], we) for n in range(len(idx))])
    tau_ref = np.asarray(
        pkmdyn.inverse_dynamics(model, qs, qds, qdds, wrench_ext=we, friction=False).tau
    )
    agree = float(np.max(np.abs(tau_pin - tau_ref)) / np.max(np.abs(tau_ref)))
    # timing: a Python loop over poses (Pinocchio), batched and one-pose pkmdyn
    n = 200 if quick else 2000
    sel = (
        np.arange(n) % tr.q.shape[0]
        if tr.q.shape[0] < n
        else np.linspace(0, tr.q.shape[0] - 1, n).round().astype(int)
    )
    q, qd, qdd = tr.q[sel], tr.qd[sel], tr.qdd[sel]
    Q, V, Acc = pin_states(pm, info, model, mech.inverse(q, qd, qdd))
    rows = [(Q[i], V[i], Acc[i]) for i in range(n)]

    def pin_loop():
        for qi, vi, ai in rows:
            solve(qi, vi, ai, we)

    t_pin = best(pin_loop)
    ref = pkmdyn.Solver(model, backend="numpy")
    fast = pkmdyn.Solver(model, backend="numba")
    fast.inverse(q[:8], qd[:8], qdd[:8], we, friction=False)  # compile (cached on disk)
    fast.inverse(q[0], qd[0], qdd[0], we, friction=False)
    t_np = best(lambda: ref.inverse(q, qd, qdd, we, friction=False))
    t_nb = best(lambda: fast.inverse(q, qd, qdd, we, friction=False))
    k = len(idx) // 3
    m1 = 20 if quick else 100

    qk, vk, ak = P[0][k], P[1][k], P[2][k]
    us_pin = best(lambda: [solve(qk, vk, ak, we) for _ in range(m1)]) / m1 * 1e6
    us_np = (
        best(
            lambda: [
                ref.inverse(qs[k], qds[k], qdds[k], we, friction=False)
                for _ in range(max(m1 // 5, 5))
            ]
        )
        / max(m1 // 5, 5)
        * 1e6
    )
    us_nb = (
        best(lambda: [fast.inverse(qs[k], qds[k], qdds[k], we, friction=False) for _ in range(m1)])
        / m1
        * 1e6
    )
    return {
        "pin_nq": pm.nq,
        "pin_nv": pm.nv,
        "constraint_rows": sum(s[2] for s in info["sites"]),
        "agreement_rel": agree,
        "samples": n,
        "sps": {"pinocchio": n / t_pin, "numpy": n / t_np, "numba": n / t_nb},
        "us": {"pinocchio": us_pin, "numpy": us_np, "numba": us_nb},
    }


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    quick = "--quick" in argv
    try:
        import pinocchio as pin
    except Exception as e:  # any import failure means: no anchor here
        print(
            f"bench_pinocchio: skipped, `import pinocchio` failed ({type(e).__name__}: {e}); "
            "install it with `pip install pin`"
        )
        return 0
    from pkmdyn.model import preset_names

    print(
        f"Pinocchio {pin.__version__} closed-chain inverse dynamics (RNEA + loop Jacobian + "
        "solve, Python loop over poses, tree state given) vs pkmdyn frictionless ID"
    )
    hdr = (
        f"{'preset':8s} {'agree rel':>9s} | {'samples/s':>33s} | {'one pose µs':>28s} | "
        "pkmdyn speed / Pinocchio's"
    )
    print(hdr)
    print(
        f"{'':8s} {'':>9s} | {'pin':>10s} {'numpy':>10s} {'numba':>11s} | "
        f"{'pin':>8s} {'numpy':>8s} {'numba':>10s} | batch numpy/numba  pose numpy/numba"
    )
    results = {}
    ok = True
    for name in preset_names():
        try:
            r = bench_preset(pin, name, quick)
        except Exception as exc:  # a preset this anchor cannot express: say why, go on
            print(f"{name:8s} skipped ({type(exc).__name__}: {exc})")
            continue
        results[name] = r
        s, u = r["sps"], r["us"]
        ok &= r["agreement_rel"] <= AGREE_TOL
        print(
            f"{name:8s} {r['agreement_rel']:9.1e} | {s['pinocchio']:10.0f} {s['numpy']:10.0f} "
            f"{s['numba']:11.0f} | {u['pinocchio']:8.1f} {u['numpy']:8.1f} {u['numba']:10.1f} | "
            f"{s['numpy'] / s['pinocchio']:10.2f} {s['numba'] / s['pinocchio']:6.2f} "
            f"{u['pinocchio'] / u['numpy']:11.3f} {u['pinocchio'] / u['numba']:6.3f}"
        )
    print(
        "(ratios > 1: pkmdyn faster than the Pinocchio loop; batch = samples/s ratio, pose = "
        "one-pose time ratio)"
    )
    print(
        f"agreement with pkmdyn.inverse_dynamics(friction=False) <= {AGREE_TOL:g}: "
        f"{'yes' if ok else 'NO'} (max |dtau| / max |tau|, ~50 samples of the default path)"
    )
    data = json.loads(OUT.read_text()) if OUT.exists() else {}
    for name, r in results.items():
        entry = data.setdefault(name, {})
        entry["pinocchio_id_samples_per_s"] = r["sps"]["pinocchio"]
        entry["pinocchio_id_single_pose_us"] = r["us"]["pinocchio"]
        entry["pinocchio_agreement_rel"] = r["agreement_rel"]
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(data, indent=2) + "\n")
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Results as tables: column names, values and the column guide (unit, description).

One place defines every output column name.
"""

from __future__ import annotations

import numpy as np

__all__ = ["JOINT_ORDER", "dynamics_table", "kinematics_table", "zero_crossings"]

#: joint order of the output tables (SPEC §2 names)
JOINT_ORDER = ("U1", "U2", "U3", "U4", "P1", "P2", "P3", "P4", "S1", "S2", "S3", "W4")


def zero_crossings(t: np.ndarray, x: np.ndarray, *, eps: float = 1e-9) -> np.ndarray:
    """Times [s] at which ``x`` changes sign (linear interpolation between samples)."""
    s = np.where(np.abs(x) < eps, 0.0, np.sign(x))
    nz = np.flatnonzero(s)
    out = []
    for a, b in zip(nz[:-1], nz[1:], strict=True):
        if s[a] != s[b]:
            k = b - 1 if b - a > 1 else a
            x0, x1 = x[k], x[k + 1]
            out.append(t[k] + (t[k + 1] - t[k]) * x0 / (x0 - x1) if x1 != x0 else t[k])
    return np.array(out)


def kinematics_table(traj, kin):
    """Columns and guide of ``kinematics.csv``."""
    cols: dict[str, np.ndarray] = {"t": traj.t}
    guide = {"t": ("s", "time")}
    q_names = (
        ("alpha", "rad", "platform rotation about X (U4 first angle)"),
        ("beta", "rad", "platform rotation about Y' (U4 second angle)"),
        ("l4", "m", "central limb length |o - O|"),
    )
    for c, (n, u, d) in enumerate(q_names):
        cols[n] = kin.q[:, c]
        guide[n] = (u, d)
    for c, n in enumerate("xyz"):
        cols[n] = kin.p[:, c]
        guide[n] = ("m", f"platform centre o, base {n.upper()}")
    for i in range(3):
        cols[f"l{i + 1}"] = kin.l[:, i]
        guide[f"l{i + 1}"] = ("m", f"driving limb {i + 1} length |A{i + 1} - B{i + 1}|")
    for c, (n, u, _) in enumerate(q_names):
        cols[f"{n}_dot"], cols[f"{n}_ddot"] = kin.qd[:, c], kin.qdd[:, c]
        guide[f"{n}_dot"] = (f"{u}/s", f"time derivative of {n}")
        guide[f"{n}_ddot"] = (f"{u}/s^2", f"second time derivative of {n}")
    for i in range(3):
        cols[f"l{i + 1}_dot"], cols[f"l{i + 1}_ddot"] = kin.ld[:, i], kin.ldd[:, i]
        guide[f"l{i + 1}_dot"] = ("m/s", f"limb {i + 1} extension rate")
        guide[f"l{i + 1}_ddot"] = ("m/s^2", f"limb {i + 1} extension acceleration")
    for u in range(4):
        for a, axis in enumerate(("first", "second")):
            n = f"U{u + 1}_{'ab'[a]}"
            cols[n] = kin.u_angles[:, u, a]
            cols[n + "_dot"] = kin.u_rates[:, u, a]
            guide[n] = ("rad", f"U{u + 1} angle about its {axis} axis (paper alpha_i/beta_i)")
            guide[n + "_dot"] = ("rad/s", f"rate of U{u + 1} angle about its {axis} axis")
    for i in range(3):
        n = f"S{i + 1}"
        cols[f"{n}_tilt"] = kin.s_tilt[:, i]
        guide[f"{n}_tilt"] = ("rad", f"angle between limb axis e{i + 1} and platform normal w")
        for c, ax in enumerate("xyz"):
            cols[f"{n}_w_{ax}"] = kin.s_rates[:, i, c]
            guide[f"{n}_w_{ax}"] = (
                "rad/s",
                f"{n} relative angular velocity (platform - rod), base {ax.upper()}",
            )
    return cols, guide


def _wrench_columns(cols, guide, joint, tag, wrench, what):
    """Columns <joint>_<tag>F_x .. M_z of a wrench (N, 6) with their guide entries."""
    for c, comp in enumerate(("F_x", "F_y", "F_z", "M_x", "M_y", "M_z")):
        n = f"{joint}_{tag}{comp}"
        cols[n] = wrench[:, c]
        guide[n] = ("N" if comp[0] == "F" else "N*m", f"{joint} {what}, base {comp[-1].upper()}")


def dynamics_table(t, res):
    """Columns and guide of ``dynamics.csv`` from a ReactionResult."""
    cols: dict[str, np.ndarray] = {"t": t}
    guide = {"t": ("s", "time")}
    for i, a in enumerate(res.actuators):
        cols[f"tau{i + 1}"] = res.tau[:, i]
        guide[f"tau{i + 1}"] = (
            "N",
            f"actuator force of {a} along e{i + 1}, + pushes the platform away from the base",
        )
    order = [j for j in JOINT_ORDER if j in res.joints] + [
        j for j in res.joints if j not in JOINT_ORDER
    ]
    for j in order:
        _wrench_columns(
            cols,
            guide,
            j,
            "",
            res.wrench[:, res.joints.index(j)],
            "whole reaction (parent on child, incl. friction) at the joint centre",
        )
    for j in order:
        k = res.joints.index(j)
        _wrench_columns(
            cols, guide, j, "fric_", res.friction[:, k], "friction part of the reaction"
        )
        cols[f"{j}_load"] = res.load[:, k]
        guide[f"{j}_load"] = ("N", f"{j} normal load used by its friction law")
        cols[f"{j}_fric_power"] = res.friction_power[:, k]
        guide[f"{j}_fric_power"] = ("W", f"power of {j}'s friction on the mechanism (<= 0)")
    for j in order:
        k = res.joints.index(j)
        if j in res.actuators:
            cols[f"{j}_screw_torque"] = res.screw_torque[:, k]
            guide[f"{j}_screw_torque"] = (
                "N*m",
                f"{j} ball-screw friction torque (eq. 20a), internal, for motor sizing",
            )
    for i, a in enumerate(res.actuators):
        cols[f"drive_power{i + 1}"] = res.drive_power[:, i]
        guide[f"drive_power{i + 1}"] = ("W", f"tau{i + 1} times the {a} sliding rate")
    cols["iterations"] = res.iterations
    guide["iterations"] = ("-", "solves until converged (1 = frictionless)")
    return cols, guide

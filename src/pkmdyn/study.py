"""Studies behind the CLI commands: kinematics, dynamics, control and the paper's whole study.

Each ``run_*`` function computes with the public API, writes its files into a folder and returns
a JSON-ready summary.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .dynamics import inverse_dynamics
from .io import write_table
from .kinematics import mechanism_for
from .report import plot_drive_forces, plot_kinematics, plot_reactions
from .tables import dynamics_table, kinematics_table, zero_crossings

__all__ = ["dynamics_summary", "run_dynamics", "run_kinematics"]

DRIVE_JOINTS = ("U1", "U2", "U3", "P1", "P2", "P3", "S1", "S2", "S3")
CONSTRAINED_JOINTS = ("U4", "P4", "W4")


def run_kinematics(model, traj, out) -> dict:
    """Write kinematics.csv, its column guide and kinematics.png; return files and reversals."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    kin = mechanism_for(model).inverse(traj.q, traj.qd, traj.qdd)
    cols, guide = kinematics_table(traj, kin)
    csv_path = out / "kinematics.csv"
    write_table(csv_path, cols, guide)
    png = plot_kinematics(traj.t, kin, out / "kinematics.png")
    rev = [zero_crossings(traj.t, kin.ld[:, i]).tolist() for i in range(3)]
    return {"csv": str(csv_path), "png": str(png), "reversals": rev, "kinematics": kin}


def _force_mag(res, joints):
    idx = [res.joints.index(j) for j in joints]
    return np.linalg.norm(res.wrench[:, idx, :3], axis=2)


def _moment_mag(res, joints):
    idx = [res.joints.index(j) for j in joints]
    return np.linalg.norm(res.wrench[:, idx, 3:], axis=2)


def dynamics_summary(t, first, final, reversals) -> dict:
    """Maximum reactions, their increase due to friction, iterations, drive-force peaks.

    "Increase" is the largest pointwise increase over the samples and joints of the group
    (|F| converged - |F| iteration 1); "peak increase" compares the two maxima over time.
    """
    out: dict = {}
    inc, peak, mx = {}, {}, {}
    for group, joints in (("drive_limbs", DRIVE_JOINTS), ("constrained_limb", CONSTRAINED_JOINTS)):
        f0, f1 = _force_mag(first, joints), _force_mag(final, joints)
        inc[group] = float((f1 - f0).max())
        peak[group] = float(f1.max() - f0.max())
        mx[group] = {
            "frictionless": float(f0.max()),
            "friction": float(f1.max()),
            "joint": joints[int(np.argmax(f1.max(axis=0)))],
        }
    m0, m1 = _moment_mag(first, CONSTRAINED_JOINTS), _moment_mag(final, CONSTRAINED_JOINTS)
    out["iterations"] = int(final.iterations.max())
    out["iterations_engineering_1N"] = int(final.iterations_engineering.max())
    out["max_reaction_N"] = mx
    out["max_reaction_increase_N"] = inc
    out["peak_reaction_increase_N"] = peak
    out["max_torque_increase_Nm"] = {"constrained_limb": float((m1 - m0).max())}
    out["max_torque_Nm"] = {
        "constrained_limb": {"frictionless": float(m0.max()), "friction": float(m1.max())}
    }
    out["max_drive_force_N"] = {
        "frictionless": float(np.abs(first.tau).max()),
        "friction": float(np.abs(final.tau).max()),
    }
    peaks = []
    for i in range(final.tau.shape[1]):
        k = int(np.argmax(np.abs(final.tau[:, i])))
        peaks.append(
            {"actuator": final.actuators[i], "tau_N": float(final.tau[k, i]), "t_s": float(t[k])}
        )
    out["drive_force_peaks"] = peaks
    out["reversal_times_s"] = reversals
    out["friction_energy_J"] = float(-np.trapezoid(final.friction_power.sum(axis=1), t))
    return out


def run_dynamics(model, traj, wrench_ext, out, *, friction: bool = True, console=None) -> dict:
    """Inverse dynamics with (and without) friction; dynamics*.csv, Figs. 12-14 and a summary."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    mech = mechanism_for(model)
    kin = mech.inverse(traj.q, traj.qd, traj.qdd)
    res = inverse_dynamics(
        model,
        traj.q,
        traj.qd,
        traj.qdd,
        wrench_ext=wrench_ext,
        friction=friction,
        keep_history=True,
        t=traj.t,
    )
    first = inverse_dynamics(
        model, traj.q, traj.qd, traj.qdd, wrench_ext=wrench_ext, friction=False, t=traj.t
    )
    cols, guide = dynamics_table(traj.t, res)
    write_table(out / "dynamics.csv", cols, guide)
    if friction:
        cols, guide = dynamics_table(traj.t, first)
        write_table(out / "dynamics_frictionless.csv", cols, guide)
    rev = [zero_crossings(traj.t, kin.ld[:, i]).tolist() for i in range(3)]
    plot_reactions(
        traj.t,
        first,
        res,
        ("U1", "U2", "U3"),
        out / "fig12_drive_limb_reactions.png",
        title="Driving-limb U-joint reactions (cf. paper Fig. 12)",
    )
    plot_reactions(
        traj.t,
        first,
        res,
        ("U4",),
        out / "fig13a_constrained_limb_reactions.png",
        title="Constrained-limb U4 reaction (cf. paper Fig. 13a)",
    )
    plot_reactions(
        traj.t,
        first,
        res,
        ("W4",),
        out / "fig13b_constrained_limb_torques.png",
        kind="moment",
        title="Constrained-limb torques at W4 (cf. paper Fig. 13b)",
    )
    plot_drive_forces(traj.t, first, res, out / "fig14_drive_forces.png", reversals=rev)
    summary = dynamics_summary(traj.t, first, res, rev)
    summary["friction"] = friction
    summary["samples"] = int(traj.t.size)
    return summary

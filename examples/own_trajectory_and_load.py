"""Your own path and process load: a figure-eight of the platform centre under a load that
ramps up, through the public API. Writes the CSV inputs it uses into OUT (default ./example-out)
and prints the peak actuator forces with and without friction.

    python examples/own_trajectory_and_load.py [OUT]
"""

import sys
from pathlib import Path

import numpy as np

import pkmdyn
from pkmdyn.io import read_load_csv


def main(out: Path) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    model = pkmdyn.load_model("lomp")
    t = np.linspace(0.0, 2.0, 401)
    w = np.pi  # one figure-eight in 2 s
    path = out / "figure_eight.csv"
    rows = np.column_stack(
        [t, 0.25 * np.sin(w * t), 0.15 * np.sin(2 * w * t), 1.25 + 0.02 * np.sin(w * t)]
    )
    np.savetxt(path, rows, delimiter=",", header="t,x,y,z", comments="")
    load = out / "ramp_load.csv"
    lt = np.array([0.0, 1.0, 2.0])
    np.savetxt(
        load,
        np.column_stack([lt, 0 * lt, 0 * lt, 300 * lt, 0 * lt, 0 * lt, 20 * lt]),
        delimiter=",",
        header="t,fx,fy,fz,mx,my,mz",
        comments="",
    )
    traj = pkmdyn.from_csv(path, model)  # derivatives by a quintic spline
    wrench = read_load_csv(load, traj.t)
    res0 = pkmdyn.inverse_dynamics(
        model, traj.q, traj.qd, traj.qdd, wrench_ext=wrench, friction=False
    )
    res = pkmdyn.inverse_dynamics(model, traj.q, traj.qd, traj.qdd, wrench_ext=wrench, t=traj.t)
    peaks = {
        "frictionless_N": float(np.abs(res0.tau).max()),
        "friction_N": float(np.abs(res.tau).max()),
        "iterations": int(res.iterations.max()),
    }
    print(
        f"peak |tau|: {peaks['frictionless_N']:.0f} N frictionless, "
        f"{peaks['friction_N']:.0f} N with friction ({peaks['iterations']} solves)"
    )
    return peaks


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("example-out"))

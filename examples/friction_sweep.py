"""How the drive-force peaks and the dissipated energy grow with the Coulomb coefficient on the
paper circle: every joint's mu_c scaled from 0 to 2x the preset's (0.12).

    python examples/friction_sweep.py
"""

import numpy as np

import pkmdyn


def main() -> list[dict]:
    model = pkmdyn.load_model("lomp")
    traj = pkmdyn.paper_circle(model, dt=2e-3)
    wrench = np.r_[model.load_force, model.load_moment]
    rows = []
    print("mu_c scale | peak |tau| [N] | friction energy [J] | solves")
    for scale in (0.0, 0.5, 1.0, 1.5, 2.0):
        laws = pkmdyn.laws_from_model(model, mu_scale=scale)
        r = pkmdyn.inverse_dynamics(model, traj.q, traj.qd, traj.qdd, wrench_ext=wrench, laws=laws)
        energy = float(-np.trapezoid(r.friction_power.sum(axis=1), traj.t))
        rows.append(
            {
                "scale": scale,
                "peak_N": float(np.abs(r.tau).max()),
                "energy_J": energy,
                "iterations": int(r.iterations.max()),
            }
        )
        print(
            f"{scale:10.1f} | {rows[-1]['peak_N']:14.1f} | {energy:19.1f} | "
            f"{rows[-1]['iterations']}"
        )
    return rows


if __name__ == "__main__":
    main()

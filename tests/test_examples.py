"""The example scripts run and give physically sensible results."""

import importlib.util
from pathlib import Path

import numpy as np

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_own_trajectory_and_load(tmp_path):
    peaks = _load("own_trajectory_and_load").main(tmp_path)
    assert peaks["friction_N"] > peaks["frictionless_N"] > 0
    assert (tmp_path / "figure_eight.csv").is_file()


def test_friction_sweep():
    rows = _load("friction_sweep").main()
    energy = [r["energy_J"] for r in rows]
    assert 0.0 < energy[0] < 1e-3 * max(energy)  # mu_c = 0: only the small viscous part
    assert np.all(np.diff(energy) > 0)  # more friction, more dissipation

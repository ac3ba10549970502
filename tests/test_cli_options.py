"""Command-line conventions: --version, units kept in --help, multi-value options."""

import subprocess
import sys

import pytest

from pkmdyn.cli import expand_multi


def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "pkmdyn.cli", *args],
        capture_output=True,
        text=True,
        env={"COLUMNS": "200", "PATH": "/usr/bin:/bin"},
    )


def test_version():
    from pkmdyn import __version__

    p = run("--version")
    assert p.returncode == 0 and p.stdout.strip() == f"pkmdyn {__version__}"
    # python -m pkmdyn is the same command
    m = subprocess.run(
        [sys.executable, "-m", "pkmdyn", "--version"], capture_output=True, text=True, timeout=120
    )
    assert m.returncode == 0 and m.stdout.strip() == f"pkmdyn {__version__}", m.stderr


@pytest.mark.parametrize("cmd", ["dynamics", "kinematics", "control", "paper"])
def test_help_keeps_units_in_brackets(cmd):
    p = run(cmd, "--help")
    assert p.returncode == 0
    assert "[s]" in p.stdout  # rich markup would eat "[s]"


def test_multi_value_options_expand():
    argv = ["control", "--kp", "1", "2", "3", "--kv", "4", "5e1", "-6", "--out", "d"]
    assert expand_multi(argv) == [
        "control", "--kp", "1", "--kp", "2", "--kp", "3",
        "--kv", "4", "--kv", "5e1", "--kv", "-6", "--out", "d",
    ]  # fmt: skip


def test_wrench_takes_six_values(tmp_path):
    p = run("dynamics", "--out", str(tmp_path / "d"), "--dt", "0.05", "--friction", "off",
            "--wrench", "0", "0", "0", "0", "0", "0")  # fmt: skip
    assert p.returncode == 0, p.stderr
    p = run("dynamics", "--out", str(tmp_path / "e"), "--wrench", "1", "2")
    assert p.returncode == 2 and p.stderr.startswith("error: ") and "6 numbers" in p.stderr


def test_model_list():
    p = run("model", "list")
    assert p.returncode == 0
    assert p.stdout.splitlines()[0].split()[0] == "lomp" or "lomp" in p.stdout


def test_control_numba_backend_equals_numpy(tmp_path):
    pytest.importorskip("numba", reason="numba is the compiled backend")
    import json

    a = run("control", "--duration", "0.02", "--out", str(tmp_path / "a"))
    b = run("control", "--duration", "0.02", "--backend", "numba", "--out", str(tmp_path / "b"))
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    ta = json.loads((tmp_path / "a" / "summary.json").read_text())
    tb = json.loads((tmp_path / "b" / "summary.json").read_text())
    for name, m in ta["cases"].items():
        for c, v in m.items():
            for k, x in v.items():
                assert tb["cases"][name][c][k] == pytest.approx(x, rel=1e-9, abs=1e-12)


def test_control_with_a_plant_file(tmp_path):
    import json

    plant = tmp_path / "plant.toml"
    plant.write_text(
        '[friction]\nlaw = "lugre"\n\n[drift]\ntimes = [0.0, 0.02]\nscale = [1.0, 1.5]\n'
    )
    p = run("control", "--duration", "0.02", "--plant", str(plant), "--out", str(tmp_path / "c"))
    assert p.returncode == 0, p.stderr
    s = json.loads((tmp_path / "c" / "summary.json").read_text())
    assert s["plant"]["drift"] and "lugre" in json.dumps(s["plant"])
    plant.write_text("[friction]\nbogus = 1\n")
    p = run("control", "--duration", "0.02", "--plant", str(plant), "--out", str(tmp_path / "d"))
    assert p.returncode == 2 and "bogus" in p.stderr and p.stderr.count("\n") == 1


@pytest.mark.parametrize("cmd", ["kinematics", "dynamics", "control"])
def test_parquet_tables_with_schema(cmd, tmp_path):
    pa = pytest.importorskip("pyarrow.parquet", reason="pyarrow writes Parquet")
    import json

    out = tmp_path / cmd
    extra = ["--duration", "0.02"] if cmd == "control" else ["--dt", "0.05"]
    p = run(cmd, "--format", "parquet", "--out", str(out), *extra)
    assert p.returncode == 0, p.stderr
    stem = {"kinematics": "kinematics", "dynamics": "dynamics", "control": "control"}[cmd]
    table = pa.read_table(out / f"{stem}.parquet")
    schema = json.loads((out / f"{stem}.schema.json").read_text())
    assert [f["name"] for f in schema["fields"]] == table.column_names
    assert table.num_rows > 1 and not (out / f"{stem}.csv").exists()

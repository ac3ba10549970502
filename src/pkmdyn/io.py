"""File output and input at the edge: CSV tables with column guides, external-load CSV files.

Every CSV written here has a companion ``<name>.columns.csv`` (column, unit, description) so the
units of every column are stated beside the data.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .errors import InputError
from .trajectories import validate_time

__all__ = ["read_gains", "read_load_csv", "write_table"]


def write_table(path, columns: dict[str, np.ndarray], guide: dict[str, tuple[str, str]]) -> Path:
    """Write ``columns`` (name -> (N,) array) as CSV and its column guide beside it.

    Parameters
    ----------
    path : path of the CSV file.
    columns : ordered mapping of column name to a 1-D array of N values.
    guide : mapping of column name to (unit, description); every column must have one.

    Returns
    -------
    Path of the guide file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(columns)
    missing = [c for c in names if c not in guide]
    if missing:
        raise ValueError(f"no column guide for {missing}")
    data = np.column_stack([np.asarray(columns[c], float) for c in names])
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.10g")
    gpath = path.with_name(path.stem + ".columns.csv")
    with gpath.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["column", "unit", "description"])
        for c in names:
            w.writerow([c, *guide[c]])
    return gpath


_LOAD_COLS = ("fx", "fy", "fz", "mx", "my", "mz")


def read_load_csv(path, t: np.ndarray) -> np.ndarray:
    """A time-varying external wrench from CSV, linearly interpolated at the times ``t``.

    The file has columns ``t`` [s], ``fx, fy, fz`` [N] and ``mx, my, mz`` [N·m]: the wrench on the
    model's load body at its origin (the platform centre o), base-frame components. The
    trajectory's times must lie inside the file's time span: nothing is extrapolated.

    Returns
    -------
    ndarray (N, 6) [N, N·m]
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such load file")
    with path.open(newline="") as fh:
        rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
    if len(rows) < 3:
        raise InputError(f"{path}: needs a header and at least two data lines")
    header = [h.strip() for h in rows[0]]
    need = ("t", *_LOAD_COLS)
    miss = [c for c in need if c not in header]
    if miss:
        raise InputError(f"{path}: missing columns {', '.join(miss)} (need t,fx,fy,fz,mx,my,mz)")
    vals = np.full((len(rows) - 1, len(header)), np.nan)
    for k, row in enumerate(rows[1:]):
        if len(row) != len(header):
            raise InputError(f"{path}: sample {k}: {len(row)} values for {len(header)} columns")
        for c, v in enumerate(row):
            try:
                vals[k, c] = float(v)
            except ValueError:
                raise InputError(
                    f"{path}: column '{header[c]}', sample {k}: '{v}' is not a number"
                ) from None
    for c, h in enumerate(header):
        bad = ~np.isfinite(vals[:, c])
        if np.any(bad):
            k = int(np.argmax(bad))
            raise InputError(f"{path}: column '{h}', sample {k}: value {vals[k, c]} is not finite")
    tl = vals[:, header.index("t")]
    validate_time(tl, str(path))
    if t[0] < tl[0] - 1e-12 or t[-1] > tl[-1] + 1e-12:
        raise InputError(
            f"{path}: load covers t = {tl[0]:.6g}..{tl[-1]:.6g} s but the trajectory "
            f"runs {t[0]:.6g}..{t[-1]:.6g} s (no extrapolation)"
        )
    return np.column_stack([np.interp(t, tl, vals[:, header.index(c)]) for c in _LOAD_COLS])


def read_gains(path) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """PD gains from a TOML file: ``kp = [a, b, c]`` and ``kv = [a, b, c]`` (units of q:
    N·m/rad, N·m/rad, N/m and N·m·s/rad, N·m·s/rad, N·s/m). Unknown keys are errors."""
    import tomllib

    from pydantic import BaseModel, ConfigDict, Field, ValidationError

    class _Gains(BaseModel):
        model_config = ConfigDict(extra="forbid")
        kp: list[float] = Field(min_length=3, max_length=3)
        kv: list[float] = Field(min_length=3, max_length=3)

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such gains file")
    try:
        g = _Gains.model_validate(tomllib.loads(path.read_text()))
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    except ValidationError as exc:
        e = exc.errors()[0]
        where = ".".join(str(x) for x in e["loc"])
        raise InputError(f"{path}: field '{where}': {e['msg']}") from None
    if min(g.kp + g.kv) < 0:
        raise InputError(f"{path}: gains must be non-negative, got kp={g.kp}, kv={g.kv}")
    return tuple(g.kp), tuple(g.kv)

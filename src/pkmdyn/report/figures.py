"""Figures at the edge: plots through matplotlib's object API (no pyplot, no backend switch).

Every ``plot_*`` function takes result objects and draws on its own
:class:`~matplotlib.figure.Figure`, or on the axes given as ``ax=`` (a notebook's). With a
``path`` it writes the file through :func:`save_figure` (the PNG at the path and the same figure
as SVG beside it, ``<stem>.svg``) and returns the path; without one it returns the Figure.
Legends name the curves in words ("converged, with friction"), and where two curves would lie on
top of each other a lower panel shows their difference.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib import rc_context, rcParams
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from ..errors import InputError

__all__ = [
    "CONTROLLER_WORDS",
    "body_plates",
    "body_segments",
    "controller_words",
    "draw_machine",
    "equal_axes",
    "plot_control",
    "plot_drive_forces",
    "plot_joint_peaks",
    "plot_kinematics",
    "plot_machine_overview",
    "plot_reactions",
    "save_figure",
]

_DPI = 110
#: legend words of the controllers of :mod:`pkmdyn.sim` (code name -> words)
CONTROLLER_WORDS = {
    "pd": "PD",
    "feedforward_pd": "feedforward PD",
    "feedforward_pd_friction": "feedforward PD + friction compensation",
    "identified": "feedforward PD + identified friction",
    "adaptive_pd": "feedforward PD + adaptive friction",
}
WITH = "converged, with friction"
WITHOUT = "first iteration, no friction"
DIFF = "with − without friction"


def controller_words(name: str) -> str:
    """The legend words of a controller's code name (the name itself when unknown)."""
    return CONTROLLER_WORDS.get(name, name)


def save_figure(fig: Figure, path, *, svg: bool = True) -> Path:
    """Lay out and write ``fig`` to ``path`` (PNG, 110 dpi) and, with ``svg``, the same figure
    as ``<stem>.svg`` beside it (no date and fixed ids in the SVG: reruns give the same file)
    [created folders included]. Returns the PNG's path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=_DPI)
    if svg and path.suffix.lower() != ".svg":
        with rc_context({"svg.hashsalt": "pkmdyn"}):  # fixed element ids
            fig.savefig(path.with_suffix(".svg"), format="svg", metadata={"Date": None})
    return path


_save = save_figure


def _subplots(nrows=1, ncols=1, *, figsize, sharex=False, height_ratios=None):
    fig = Figure(figsize=figsize)
    kw = {"height_ratios": height_ratios} if height_ratios is not None else {}
    ax = fig.subplots(nrows, ncols, sharex=sharex, gridspec_kw=kw or None)
    return fig, ax


def _panels(ax, n: int, n_short: int | None = None, **figure):
    """(figure, axes) to draw on: new ones (``_subplots(n, 1, **figure)``) when ``ax`` is None,
    else the given axes, which must be ``n`` (or ``n_short``, then without difference panels)
    Axes of one figure. InputError otherwise."""
    if ax is None:
        fig, axes = _subplots(n, 1, **figure)
        return fig, np.atleast_1d(axes)
    axes = np.atleast_1d(np.asarray(ax, dtype=object)).ravel()
    if len(axes) not in {n, n_short}:
        want = f"{n}" + (f" or {n_short}" if n_short else "")
        raise InputError(f"ax: this figure draws on {want} axes, got {len(axes)}")
    return axes[0].figure, axes


def _finish(fig: Figure, path):
    """The saved PNG's path with a ``path``, else the Figure."""
    return fig if path is None else _save(fig, path)


def _colors():
    return rcParams["axes.prop_cycle"].by_key()["color"]


def _diff_axis(ax, ylabel: str) -> None:
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.grid(alpha=0.3)
    ax.tick_params(labelsize=8)


def plot_kinematics(t, kin, path=None, *, ax=None):
    """Actuator strokes (limb lengths) [m] and their rates [m/s] over time.

    Parameters
    ----------
    t : ndarray (N,)
        Time [s].
    kin : Kinematics
        ``l`` (N, na) strokes [m] and ``ld`` rates [m/s].
    path : str or Path, optional
        PNG to write (and its SVG); without it the Figure is returned.
    ax : two Axes, optional
        Draw on these (strokes, rates) instead of a new figure.
    """
    fig, ax = _panels(ax, 2, figsize=(7, 5.5), sharex=True)
    for i in range(kin.l.shape[1]):
        ax[0].plot(t, kin.l[:, i], label=f"limb {i + 1}")
        ax[1].plot(t, kin.ld[:, i], label=f"limb {i + 1}")
    ax[0].set_ylabel("limb length [m]")
    ax[1].set_ylabel("extension rate [m/s]")
    ax[1].axhline(0.0, color="0.6", lw=0.8)
    ax[1].set_xlabel("time [s]")
    for a in ax:
        a.legend(loc="best", fontsize=8)
        a.grid(alpha=0.3)
    return _finish(fig, path)


def plot_reactions(t, first, final, joints, path=None, *, kind="force", title="", ax=None):
    """Reaction components (x, y, z) of ``joints``: the first iteration (no friction, dashed)
    against the converged solution (with friction), each component with a lower panel of the
    difference (with − without friction).

    Parameters
    ----------
    t : ndarray (N,)
        Time [s].
    first, final : ReactionResult
        ``wrench`` (N, nj, 6) [N, N·m], base frame, and ``joints``.
    joints : sequence of str
        The joints drawn.
    kind : {"force", "moment"}
        Force [N] or moment [N·m] components.
    path : str or Path, optional
        PNG to write (and its SVG); without it the Figure is returned.
    ax : 6 or 3 Axes, optional
        Draw on these: (x, Δx, y, Δy, z, Δz), or (x, y, z) without the difference panels.
    """
    off = 0 if kind == "force" else 3
    unit = "N" if kind == "force" else "N·m"
    sym = "F" if kind == "force" else "M"
    fig, ax = _panels(ax, 6, 3, figsize=(7.5, 11), sharex=True, height_ratios=[2.4, 1] * 3)
    diff = len(ax) == 6
    colors = _colors()
    for c, comp in enumerate("xyz"):
        top = ax[2 * c] if diff else ax[c]
        low = ax[2 * c + 1] if diff else None
        for n, j in enumerate(joints):
            k0, k = first.joints.index(j), final.joints.index(j)
            col = colors[n % len(colors)]
            y0, y1 = first.wrench[:, k0, off + c], final.wrench[:, k, off + c]
            top.plot(t, y0, "--", color=col, lw=1, label=f"{j}: {WITHOUT}")
            top.plot(t, y1, "-", color=col, lw=1.2, label=f"{j}: {WITH}")
            if low is not None:
                low.plot(t, y1 - y0, "-", color=col, lw=1, label=f"{j}: {DIFF}")
        top.set_ylabel(f"{sym}_{comp} [{unit}]")
        top.grid(alpha=0.3)
        if low is not None:
            _diff_axis(low, f"Δ{sym}_{comp} [{unit}]")
    ax[0].legend(fontsize=7, ncol=2, loc="best")
    if diff:
        ax[1].legend(fontsize=7, ncol=3, loc="best")
    ax[0].set_title(title)
    ax[-1].set_xlabel("time [s]")
    return _finish(fig, path)


def plot_drive_forces(t, first, final, path=None, *, reversals=None, ax=None, model=None):
    """Actuator forces tau_i [N]: the first iteration (no friction, dashed) against the
    converged solution (with friction), and below their difference (with − without friction).

    Parameters
    ----------
    t : ndarray (N,)
        Time [s].
    first, final : ReactionResult
        Frictionless and friction-converged solutions (``tau`` (N, na) [N]).
    path : str or Path, optional
        PNG to write (and its SVG); without it the Figure is returned.
    reversals : list of lists of float, optional
        One list of times [s] per actuator: the limb-velocity reversals, drawn as vertical
        lines (cf. paper Fig. 14).
    ax : 2 Axes or 1 Axes, optional
        Draw on these (forces, difference), or one without the difference panel.
    """
    fig, ax = _panels(ax, 2, 1, figsize=(7.5, 6.5), sharex=True, height_ratios=[2.4, 1])
    diff = len(ax) == 2
    colors = _colors()
    names = getattr(final, "actuators", None) or [
        f"actuator {i + 1}" for i in range(final.tau.shape[1])
    ]
    for i in range(first.tau.shape[1]):
        col = colors[i % len(colors)]
        a = names[i]
        ax[0].plot(t, first.tau[:, i], "--", color=col, lw=1, label=f"{a}: {WITHOUT}")
        ax[0].plot(t, final.tau[:, i], "-", color=col, lw=1.2, label=f"{a}: {WITH}")
        if diff:
            d = final.tau[:, i] - first.tau[:, i]
            ax[1].plot(t, d, color=col, lw=1, label=f"{a}: {DIFF}")
    if reversals is not None:
        for i, times in enumerate(reversals):
            for x in times:
                for a in ax:
                    a.axvline(x, color=colors[i % len(colors)], lw=0.6, alpha=0.5)
    ax[0].set_ylabel(_actuator_label(model, names) if model is not None else "driving force [N]")
    ax[0].set_title(
        "Driving forces"
        + (" (vertical lines: limb velocity reversals)" if reversals is not None else "")
    )
    ax[0].grid(alpha=0.3)
    ax[0].legend(fontsize=7, ncol=2)
    if diff:
        _diff_axis(ax[1], "Δ " + ax[0].get_ylabel())
        ax[1].legend(fontsize=7, ncol=3)
    ax[-1].set_xlabel("time [s]")
    return _finish(fig, path)


def plot_control(
    t,
    qd_deg,
    cases: dict,
    path=None,
    *,
    error: bool,
    labels=("X (alpha)", "Y (beta)"),
    units=None,
    ax=None,
):
    """Desired and simulated coordinates (or their errors), one panel per coordinate.

    Parameters
    ----------
    t : ndarray (K,)
        Control instants [s].
    qd_deg : ndarray (K, m)
        Desired coordinates in the display units (degrees for the platform rotations).
    cases : dict
        Controller name -> (K, m) simulated coordinates, same units. Controllers are named in
        words (:data:`CONTROLLER_WORDS`).
    path : str or Path, optional
        PNG to write (and its SVG); without it the Figure is returned.
    error : bool
        Draw q - q_d instead of q.
    labels : sequence of str
        The m coordinates' names.
    units : sequence of str, optional
        The m display units (e.g. ``"deg"``, ``"mm"``); the panels are then labelled
        ``name [unit]``. Default: every coordinate a rotation [deg] ("rotation about ...").
    ax : Axes, optional
        Draw on these: m axes, or 2 m with the difference panels (see below).

    For the coordinates (``error=False``) with both ``feedforward_pd`` and
    ``feedforward_pd_friction`` among the cases, each coordinate gets a lower panel of
    (compensated − uncompensated).
    """
    m = len(labels)
    units = list(units) if units is not None else None
    both = not error and {"feedforward_pd", "feedforward_pd_friction"} <= set(cases)
    tall = 4.2 if m <= 3 else 3.2
    if both:
        fig, ax = _panels(
            ax, 2 * m, m, figsize=(7.5, tall * m), sharex=True, height_ratios=[2.4, 1] * m
        )
    else:
        fig, ax = _panels(ax, m, figsize=(7.5, (3 if m <= 3 else 2.2) * m), sharex=True)
    both = both and len(ax) == 2 * m
    step = 2 if both else 1
    for c, name in enumerate(labels):
        top = ax[step * c]
        if not error:
            top.plot(t, qd_deg[:, c], "k-", lw=2, alpha=0.4, label="desired")
        for label, q_deg in cases.items():
            y = (q_deg[:, c] - qd_deg[:, c]) if error else q_deg[:, c]
            top.plot(t, y, lw=1.1, label=controller_words(label))
        if units is None:
            top.set_ylabel(("error " if error else "") + f"rotation about {name} [deg]")
        else:
            top.set_ylabel(("error " if error else "") + f"{name} [{units[c]}]")
        top.grid(alpha=0.3)
        if c == 0 or m <= 3:
            top.legend(fontsize=8 if m <= 3 else 7)
        if both:
            d = cases["feedforward_pd_friction"][:, c] - cases["feedforward_pd"][:, c]
            low = ax[step * c + 1]
            low.plot(t, d, color="tab:purple", lw=1, label="compensated − uncompensated")
            unit = "deg" if units is None else units[c]
            _diff_axis(low, f"Δ {'rotation' if units is None else name} [{unit}]")
            if c == 0 or m <= 3:
                low.legend(fontsize=7)
    ax[-1].set_xlabel("time [s]")
    return _finish(fig, path)


def plot_joint_peaks(first, final, path=None, *, ax=None, title=""):
    """The largest reaction force |F| [N] and moment |M| [N·m] of every joint over the run,
    without friction (first iteration) beside with friction (converged), as bars.

    Parameters
    ----------
    first, final : ReactionResult
        Frictionless and friction-converged solutions (``wrench`` (N, nj, 6) [N, N·m]).
    path : str or Path, optional
        PNG to write (and its SVG); without it the Figure is returned.
    ax : 2 Axes, optional
        Draw on these (forces, moments).
    """
    fig, ax = _panels(ax, 2, figsize=(max(7.5, 0.42 * len(final.joints) + 2), 6.5))
    x = np.arange(len(final.joints))
    idx = [first.joints.index(j) for j in final.joints]
    for a, sl, unit, sym in ((ax[0], slice(0, 3), "N", "F"), (ax[1], slice(3, 6), "N·m", "M")):
        p0 = np.linalg.norm(first.wrench[:, idx, sl], axis=2).max(axis=0)
        p1 = np.linalg.norm(final.wrench[:, :, sl], axis=2).max(axis=0)
        a.bar(x - 0.2, p0, 0.4, label=WITHOUT, color="0.65")
        a.bar(x + 0.2, p1, 0.4, label=WITH, color="tab:blue")
        a.set_xticks(x, final.joints, fontsize=8)
        a.set_ylabel(f"largest |{sym}| [{unit}]")
        a.grid(alpha=0.3, axis="y")
        a.legend(fontsize=8)
    ax[0].set_title(title or "Largest joint reactions over the run")
    ax[1].set_xlabel("joint")
    return _finish(fig, path)


def _body_parts(model, centres: np.ndarray):
    """Per body (base = ``nb`` last): (ring, inner, chain) joint indices, see body_segments."""
    topo = model.topology
    centres = np.asarray(centres, float)
    parts = []
    for b in range(topo.nb + 1):
        if b == topo.nb:
            ks = [k for k in range(topo.nj) if topo.parent[k] == b]
        else:
            ks = [k for k in range(topo.nj) if topo.child[k] == b or topo.parent[k] == b]
        if b == topo.nb and len(ks) < 3:
            continue
        if len(ks) < 3:
            parts.append((b, [], [], ks))
            continue
        P = centres[ks]
        d = P - P.mean(axis=0)
        r = np.linalg.norm(d, axis=1)
        outer = [i for i in range(len(ks)) if r[i] >= 0.3 * r.max()]
        inner = [ks[i] for i in range(len(ks)) if i not in outer]
        if len(outer) >= 3:
            n = np.linalg.svd(d[outer])[2][-1]
            u = d[outer[0]] / np.linalg.norm(d[outer[0]])
            ang = np.arctan2(d[outer] @ np.cross(n, u), d[outer] @ u)
            parts.append((b, [ks[outer[i]] for i in np.argsort(ang)], inner, []))
        else:  # degenerate (all joints together or in a line): a chain
            parts.append((b, [], [], ks))
    return parts


def body_segments(model, centres: np.ndarray) -> list[tuple[int, int, int]]:
    """The segments that draw each body from its joint centres (any model).

    A body with two joints is the segment between their centres; a body with three or more
    (a platform) is the ring of its outer joints ordered about their centroid, with a spoke
    from each inner joint (closer to the centroid than 30 % of the largest distance) to every
    ring joint; the base is the ring of the joints whose parent is the base (body index
    ``nb``).

    Parameters
    ----------
    model : Model
    centres : ndarray (nj, 3)
        Joint centres at one sample [m], base frame.

    Returns
    -------
    list of (k1, k2, body)
        Joint indices of each segment's ends and the body index (``nb`` for the base).
    """
    segs: list[tuple[int, int, int]] = []
    for b, ring, inner, chain in _body_parts(model, centres):
        segs += [(chain[i], chain[i + 1], b) for i in range(len(chain) - 1)]
        segs += [(ring[i], ring[(i + 1) % len(ring)], b) for i in range(len(ring))]
        segs += [(i, k, b) for i in inner for k in ring]
    return segs


def body_plates(model, centres: np.ndarray) -> list[tuple[list[int], int]]:
    """The plates that draw platforms (and the base) as solid polygons.

    Parameters
    ----------
    model : Model
    centres : ndarray (nj, 3)
        Joint centres at one sample [m], base frame.

    Returns
    -------
    list of (ring, body)
        The joint indices of each body's outer ring, ordered about its centroid (the polygon's
        corners, three or more), and the body index (``nb`` for the base). Bodies with fewer
        than three outer joints have no plate.
    """
    return [(ring, b) for b, ring, _, _ in _body_parts(model, centres) if ring]


_MARKERS = {"universal": "s", "prismatic": "D", "spherical": "o", "revolute": "^", "weld": "x"}


def draw_machine(ax, model, centres: np.ndarray) -> None:
    """Draw a mechanism on a 3-D axis from its joint centres alone (any model).

    Each body is drawn as the segments joining the centres of the joints it takes part in
    (:func:`body_segments`), platforms and the base also as translucent plates
    (:func:`body_plates`), each joint as a marker by type.

    Parameters
    ----------
    ax : mpl_toolkits.mplot3d.Axes3D
    model : Model
    centres : ndarray (nj, 3)
        Joint centres at one sample [m], base frame (``Mechanism.joint_centres(kin)[k]``).
    """
    topo = model.topology
    colors = _colors()
    for ring, b in body_plates(model, centres):
        color = "0.6" if b == topo.nb else colors[b % len(colors)]
        ax.add_collection3d(
            Poly3DCollection([centres[ring]], facecolor=color, edgecolor=color, alpha=0.25)
        )
    for k1, k2, b in body_segments(model, centres):
        seg = centres[[k1, k2]]
        if b == topo.nb:
            ax.plot(*seg.T, "k-", lw=1, alpha=0.5)
        else:
            ax.plot(*seg.T, color=colors[b % len(colors)], lw=2, alpha=0.8)
    for kind, m in _MARKERS.items():
        idx = [k for k, j in enumerate(model.joints) if j.type == kind]
        if idx:
            ax.scatter(*centres[idx].T, marker=m, s=25, color="k", label=f"{kind} joints")
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.set_zlabel("Z [m]")
    ax.legend(fontsize=7, loc="upper left")
    equal_axes(ax, centres)


def equal_axes(ax, points) -> None:
    """Equal scales on a 3-D axis: a cube around ``points`` (M, 3) [m] and a cubic box."""
    P = np.asarray(points, float).reshape(-1, 3)
    lo, hi = P.min(axis=0), P.max(axis=0)
    mid, half = 0.5 * (lo + hi), 0.5 * max(float((hi - lo).max()), 1e-3) * 1.05
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_box_aspect((1.0, 1.0, 1.0))


def plot_machine_overview(
    model, t, kin, centres, first, final, path=None, *, k=0, title="", ax=None
):
    """The machine at sample ``k`` (equal axes) beside its actuator forces with and without
    friction.

    Parameters
    ----------
    model : Model
    t : ndarray (N,)
        Time [s].
    kin : Kinematics
    centres : ndarray (N, nj, 3)
        Joint centres [m].
    first, final : ReactionResult
        Frictionless and friction-converged solutions.
    path : str or Path, optional
        PNG to write (and its SVG); without it the Figure is returned.
    k : int
        The sample drawn.
    ax : (Axes3D, Axes), optional
        Draw on these (the machine, the forces).
    """
    if ax is None:
        fig = Figure(figsize=(12, 5))
        ax3 = fig.add_subplot(1, 2, 1, projection="3d")
        ax = fig.add_subplot(1, 2, 2)
    else:
        fig, (ax3, ax) = _panels(ax, 2)
    draw_machine(ax3, model, centres[k])
    ax3.set_title(f"{model.name} at t = {t[k]:.3f} s")
    colors = rcParams["axes.prop_cycle"].by_key()["color"]
    for i, a in enumerate(final.actuators):
        c = colors[i % len(colors)]
        ax.plot(t, first.tau[:, i], "--", color=c, lw=1, label=f"{a} without friction")
        ax.plot(t, final.tau[:, i], "-", color=c, lw=1.2, label=f"{a} with friction")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(_actuator_label(model, final.actuators))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(title or "actuator forces along the default path")
    return _finish(fig, path)


def _actuator_label(model, actuators) -> str:
    """Axis label of actuator efforts: force [N], torque [N·m], or both for a mixed machine."""
    kinds = {model.joint(a).type for a in actuators if a in model.joint_ids}
    if kinds == {"revolute"}:
        return "actuator torque [N·m]"
    if "revolute" in kinds:
        return "actuator force [N] / torque [N·m]"
    return "actuator force [N]"

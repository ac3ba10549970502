"""Draw docs/fig_frames.png (+ .svg): the frame conventions of a model file (docs/model.md §1).

A schematic, drawn from the conventions (not from a model):
``python docs/make_frames_figure.py``.
"""

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle, FancyArrowPatch, Polygon

HERE = Path(__file__).resolve().parent


def _arrow(ax, a, b, color, lw=1.6, style="-|>", ls="-"):
    ax.add_patch(
        FancyArrowPatch(a, b, arrowstyle=style, mutation_scale=12, color=color, lw=lw, ls=ls)
    )


def _frame(ax, o, R, name, L=0.28, color="k"):
    """Axes x (R[:, 0]) and z (R[:, 1] drawn as the page's up) of a frame at o."""
    o = np.asarray(o, float)
    for k, lab in ((0, "x"), (1, "z")):
        tip = o + L * R[:, k]
        _arrow(ax, o, tip, color)
        ax.text(*(tip + 0.04 * R[:, k]), f"{lab}$_{{{name}}}$", color=color, ha="center",
                va="center", fontsize=10)
    ax.plot(*o, "o", color=color, ms=3)


def draw(path: Path) -> None:
    fig = Figure(figsize=(8.2, 5.4))
    ax = fig.add_axes((0.01, 0.01, 0.98, 0.98))
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_xlim(-0.35, 2.65)
    ax.set_ylim(-0.42, 1.5)
    # ground and the base frame O-XYZ (Y points into the page)
    ax.plot([-0.3, 1.2], [0, 0], color="0.3", lw=2)
    for x in np.arange(-0.28, 1.2, 0.08):
        ax.plot([x, x - 0.06], [0, -0.06], color="0.5", lw=0.8)
    _frame(ax, (0.0, 0.0), np.eye(2), "O", L=0.32, color="k")
    ax.text(-0.32, -0.12, "O: base frame (X, Y, Z)\nY into the page", fontsize=9, va="top")
    # body 'link' at the reference: its frame at the joint J1, rotated by its reference R
    th = np.deg2rad(55)
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    j1 = np.array([0.7, 0.0])
    ob = j1  # the body frame's origin (here at its tree joint's centre)
    L = 1.05
    j2 = ob + L * R[:, 0]
    w = 0.07
    n = R[:, 1]
    ax.add_patch(Polygon([j1 + w * n, j2 + w * n, j2 - w * n, j1 - w * n],
                         closed=True, fc="#1f77b4", alpha=0.25, ec="#1f77b4"))
    _frame(ax, ob + np.array([0.0, 0.0]), R, "b", L=0.3, color="#1f77b4")
    ax.annotate("body b (child of J1):\nreference = {position, rotation}\nin the base frame [m]",
                ob + 0.85 * R[:, 0] + w * n, xytext=(-0.3, 1.12), color="#1f77b4", fontsize=9,
                arrowprops=dict(arrowstyle="-", color="#1f77b4", lw=0.8))
    # its COM
    c = ob + 0.6 * R[:, 0] + 0.03 * n
    ax.plot(*c, marker="o", ms=9, mfc="w", mec="k")
    ax.plot(*c, marker="+", ms=9, color="k")
    ax.annotate("com (body frame) [m]\nmass [kg], inertia about com [kg·m²]", c,
                xytext=(c[0] + 0.42, c[1] - 0.16), fontsize=9,
                arrowprops=dict(arrowstyle="-", color="0.4"))
    # joint J1: centre_parent in the base frame, centre_child in the body frame (here 0)
    ax.add_patch(Circle(j1, 0.045, fc="w", ec="k", lw=1.5))
    ax.plot(*j1, "k.", ms=4)
    _arrow(ax, (0, 0), j1 - np.array([0.05, 0]), "0.35", lw=1.0, ls="--")
    ax.text(0.33, 0.04, "centre_parent\n(parent frame)", fontsize=8, ha="center", color="0.3")
    ax.text(j1[0] + 0.07, j1[1] - 0.1, "J1: centre, axis ⊙ (parent frame)", fontsize=9,
            va="top")
    # the reaction of J1 on the child, at the joint centre
    F = np.array([0.42, 0.16])
    _arrow(ax, j1, j1 + F, "#d62728", lw=2.2)
    ax.text(*(j1 + F + np.array([0.04, -0.03])), "W$_{J1}$ = (F; M) on b", color="#d62728",
            fontsize=10)
    _arrow(ax, j1, j1 - 0.7 * F, "#d62728", lw=1.2, ls=":")
    ax.text(*(j1 - 0.7 * F + np.array([0.04, -0.1])), "−W$_{J1}$ on the parent",
            color="#d62728", fontsize=8)
    # joint J2 to the next body: centre_parent in b's frame, centre_child in c's frame
    ax.add_patch(Circle(j2, 0.045, fc="w", ec="k", lw=1.5))
    ax.plot(*j2, "k.", ms=4)
    _arrow(ax, ob + 0.12 * n, j2 + 0.12 * n - 0.05 * R[:, 0], "0.35", lw=1.0, ls="--")
    ax.text(*(ob + 0.35 * R[:, 0] + 0.2 * n), "centre_parent of J2\n(b's frame)", fontsize=8,
            color="0.3", rotation=np.rad2deg(th), rotation_mode="anchor")
    oc = j2 + np.array([0.55, 0.0])
    ax.add_patch(Polygon([j2 + (0, 0.06), oc + (0.35, 0.06), oc + (0.35, -0.06), j2 - (0, 0.06)],
                         closed=True, fc="#ff7f0e", alpha=0.25, ec="#ff7f0e"))
    _frame(ax, oc, np.eye(2), "c", L=0.25, color="#ff7f0e")
    _arrow(ax, oc - (0, 0.1), j2 + (0.05, -0.1), "0.35", lw=1.0, ls="--")
    ax.text(oc[0] + 0.05, oc[1] - 0.14, "centre_child of J2 (c's frame)", fontsize=8,
            color="0.3", ha="center", va="top")
    ax.text(oc[0] + 0.06, oc[1] + 0.12, "body c: parallel to the base\n(no rotation given)",
            color="#ff7f0e", fontsize=9)
    # gravity
    _arrow(ax, (2.15, 0.35), (2.15, 0.05), "k", lw=1.5)
    ax.text(2.19, 0.2, "G (base frame)\n[m/s²]", fontsize=9, va="center")
    ax.text(-0.32, 1.45, "Every output: base-frame components, SI units; wrenches (F; M) of the "
            "parent on the child at the joint centre.", fontsize=9, va="top")
    fig.savefig(path, dpi=110)
    fig.savefig(path.with_suffix(".svg"))


if __name__ == "__main__":
    draw(HERE / "fig_frames.png")
    print(HERE / "fig_frames.png")

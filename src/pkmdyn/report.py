"""Figures and reports at the edge: PNG plots (matplotlib, Agg), report.md and report.html."""

from __future__ import annotations

import base64
import html
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

__all__ = [
    "plot_control",
    "plot_drive_forces",
    "plot_kinematics",
    "plot_reactions",
    "plot_robot",
    "write_html",
]

_DPI = 110


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)
    return path


def plot_kinematics(t, kin, path) -> Path:
    """Limb lengths [m] and extension rates [m/s] of the driving limbs over time."""
    fig, ax = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    for i in range(3):
        ax[0].plot(t, kin.l[:, i], label=f"l{i + 1}")
        ax[1].plot(t, kin.ld[:, i], label=f"dl{i + 1}/dt")
    ax[0].plot(t, kin.q[:, 2], "k--", label="l4 (central)")
    ax[0].set_ylabel("limb length [m]")
    ax[1].set_ylabel("extension rate [m/s]")
    ax[1].axhline(0.0, color="0.6", lw=0.8)
    ax[1].set_xlabel("time [s]")
    for a in ax:
        a.legend(loc="best", fontsize=8)
        a.grid(alpha=0.3)
    return _save(fig, path)


def plot_reactions(t, first, final, joints, path, *, kind="force", title="") -> Path:
    """Reaction components (x, y, z) of ``joints``, iteration 1 (dashed) against converged.

    ``first`` / ``final`` are ReactionResult-like objects with ``wrench`` (N, nj, 6) and
    ``joints``. ``kind`` is "force" [N] or "moment" [N·m].
    """
    off = 0 if kind == "force" else 3
    unit = "N" if kind == "force" else "N·m"
    sym = "F" if kind == "force" else "M"
    fig, ax = plt.subplots(3, 1, figsize=(7.5, 8), sharex=True)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for c, comp in enumerate("xyz"):
        for n, j in enumerate(joints):
            k = final.joints.index(j)
            col = colors[n % len(colors)]
            ax[c].plot(
                t,
                first.wrench[:, k, off + c],
                "--",
                color=col,
                lw=1,
                label=f"{j} iteration 1 (no friction)",
            )
            ax[c].plot(
                t,
                final.wrench[:, k, off + c],
                "-",
                color=col,
                lw=1.2,
                label=f"{j} converged (friction)",
            )
        ax[c].set_ylabel(f"{sym}_{comp} [{unit}]")
        ax[c].grid(alpha=0.3)
    ax[0].legend(fontsize=7, ncol=2, loc="best")
    ax[0].set_title(title)
    ax[-1].set_xlabel("time [s]")
    return _save(fig, path)


def plot_drive_forces(t, first, final, path, *, reversals=None) -> Path:
    """Actuator forces tau_i [N]: iteration 1 (no friction) against converged (Fig. 14)."""
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i in range(first.tau.shape[1]):
        ax.plot(t, first.tau[:, i], "--", color=colors[i], lw=1, label=f"tau{i + 1} iteration 1")
        ax.plot(t, final.tau[:, i], "-", color=colors[i], lw=1.2, label=f"tau{i + 1} converged")
    if reversals is not None:
        for i, times in enumerate(reversals):
            for x in times:
                ax.axvline(x, color=colors[i], lw=0.6, alpha=0.5)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("driving force [N]")
    ax.set_title("Driving forces (vertical lines: limb velocity reversals)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=3)
    return _save(fig, path)


def plot_control(t, qd_deg, cases: dict, path, *, error: bool) -> Path:
    """Platform rotations about X and Y [deg] (desired and simulated) or their errors."""
    fig, ax = plt.subplots(2, 1, figsize=(7.5, 6), sharex=True)
    for c, name in enumerate(("X (alpha)", "Y (beta)")):
        if not error:
            ax[c].plot(t, qd_deg[:, c], "k-", lw=2, alpha=0.4, label="desired")
        for label, q_deg in cases.items():
            y = (q_deg[:, c] - qd_deg[:, c]) if error else q_deg[:, c]
            ax[c].plot(t, y, lw=1.1, label=label)
        ax[c].set_ylabel(("error " if error else "") + f"rotation about {name} [deg]")
        ax[c].grid(alpha=0.3)
        ax[c].legend(fontsize=8)
    ax[-1].set_xlabel("time [s]")
    return _save(fig, path)


def plot_robot(model, kin, k: int, path, *, title="") -> Path:
    """3-D picture of the mechanism at sample ``k``: base and platform, limbs and joints."""
    fig = plt.figure(figsize=(6.5, 6.5))
    ax = fig.add_subplot(projection="3d")
    mech_B = np.array([model.joint(f"U{i}").centre_parent for i in (1, 2, 3)])
    A = kin.A[k]
    p = kin.p[k]
    tri = np.vstack([mech_B, mech_B[:1]])
    ax.plot(tri[:, 0], tri[:, 1], tri[:, 2], "k-", lw=2, label="base (B1-B3)")
    tri = np.vstack([A, A[:1]])
    ax.plot(tri[:, 0], tri[:, 1], tri[:, 2], "b-", lw=2, label="platform (A1-A3)")
    for i in range(3):
        e = kin.e[k, i]
        ax.plot(
            *np.column_stack([mech_B[i] - 0.3 * e, mech_B[i] + 0.6 * e]),
            color="tab:orange",
            lw=6,
            alpha=0.7,
            label="housing" if i == 0 else None,
        )
        ax.plot(
            *np.column_stack([A[i] - 0.9 * e, A[i]]),
            color="tab:green",
            lw=3,
            label="piston rod" if i == 0 else None,
        )
    w = p / np.linalg.norm(p)
    ax.plot(
        *np.column_stack([p - 1.6 * w, p]), color="tab:gray", lw=5, alpha=0.8, label="central limb"
    )
    ax.scatter(*mech_B.T, color="k", s=40, marker="s", label="U1-U3")
    ax.scatter(*A.T, color="b", s=40, label="S1-S3")
    ax.scatter([0], [0], [0], color="r", s=50, marker="s", label="U4 at O")
    ax.scatter(*p, color="m", s=40, marker="^", label="o (platform centre)")
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.set_zlabel("Z [m] (gravity +Z)")
    ax.invert_zaxis()
    ax.set_box_aspect((1, 1, 1.3))
    ax.set_title(title)
    ax.legend(fontsize=7, loc="upper left")
    return _save(fig, path)


def _inline(text: str) -> str:
    """Escape text and render `code` spans."""
    parts = html.escape(text).split("`")
    return "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))


def _md_to_html(md: str, folder: Path) -> str:
    """A small markdown subset (headings, tables, lists, images, paragraphs) to HTML."""
    out = []
    lines = md.splitlines()
    i = 0
    while i < len(lines):
        ln = lines[i]
        if ln.startswith("#"):
            level = len(ln) - len(ln.lstrip("#"))
            out.append(f"<h{level}>{html.escape(ln[level:].strip())}</h{level}>")
        elif ln.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                cells = [c.strip() for c in lines[i].strip().strip("|").split("|")]
                if not all(set(c) <= set("-: ") for c in cells):
                    rows.append(cells)
                i += 1
            i -= 1
            out.append("<table>")
            for r, cells in enumerate(rows):
                tag = "th" if r == 0 else "td"
                out.append(
                    "<tr>" + "".join(f"<{tag}>{html.escape(c)}</{tag}>" for c in cells) + "</tr>"
                )
            out.append("</table>")
        elif ln.startswith("!["):
            mid = ln.index("](")
            alt, src = ln[2:mid], ln[mid + 2 : ln.rindex(")")]
            data = base64.b64encode((folder / src).read_bytes()).decode()
            out.append(
                f'<figure><img alt="{html.escape(alt)}" data-file="{html.escape(src)}" '
                f'src="data:image/png;base64,{data}"><figcaption>{html.escape(alt)}'
                "</figcaption></figure>"
            )
        elif ln.startswith("- "):
            out.append("<ul>")
            while i < len(lines) and lines[i].startswith("- "):
                out.append(f"<li>{_inline(lines[i][2:])}</li>")
                i += 1
            i -= 1
            out.append("</ul>")
        elif ln.strip():
            out.append(f"<p>{_inline(ln)}</p>")
        i += 1
    return "\n".join(out)


def write_html(md: str, folder: Path, path: Path, title: str) -> Path:
    """Self-contained HTML (figures embedded as data URIs) from the report's markdown."""
    body = _md_to_html(md, folder)
    style = (
        "body{font-family:sans-serif;max-width:980px;margin:2em auto;line-height:1.45}"
        "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;"
        "padding:4px 8px;font-size:0.9em}th{background:#eee}img{max-width:100%}"
        "figcaption{font-size:0.85em;color:#555}"
    )
    path.write_text(
        f"<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>"
        f"{html.escape(title)}</title><style>{style}</style></head><body>\n{body}\n"
        "</body></html>\n"
    )
    return path

"""A self-contained interactive page: the machine moving along its trajectory in 3-D, with the
reaction force at every joint as an arrow, beside its actuator forces with a time cursor.

One HTML file, no network and no external JavaScript library: the data are embedded as JSON and
drawn by a small canvas renderer (orthographic or perspective projection, mouse-drag rotation,
wheel zoom, play/pause and a time slider). Any model: bodies are drawn from their joint centres
as solids, shaded tubes (:func:`pkmdyn.report.figures.body_segments`) and translucent plates for
platforms and the base (:func:`pkmdyn.report.figures.body_plates`), joints as shaded balls,
farthest first.

The page reports its state in ``document.body.dataset.status``: ``"ok"`` once the first frame
is drawn, ``"error: ..."`` after an uncaught error or a ``console.error`` (used by the headless
browser test).
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np

from ..errors import InputError
from .figures import body_plates, body_segments

__all__ = ["MAX_FRAMES", "write_interactive"]

#: most animation frames embedded (the trajectory is downsampled evenly)
MAX_FRAMES = 400
#: most samples of each actuator-force curve embedded in the plot
MAX_PLOT_POINTS = 2000
#: the longest force arrow as a fraction of the machine's radius
ARROW_FRACTION = 0.35
#: the radius of the tubes that draw the bodies as a fraction of the machine's radius
TUBE_FRACTION = 0.018


def _even(n: int, most: int) -> np.ndarray:
    """At most ``most`` indices spread evenly over 0..n-1, first and last included."""
    if n <= most:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, most).round().astype(int))


def _r(a, digits: int):
    return np.round(np.asarray(a, float), digits).tolist()


def _data(model, t, centres, result, *, title, reference, max_frames) -> dict:
    t = np.asarray(t, float)
    centres = np.asarray(centres, float)
    N = t.size
    topo = model.topology
    if t.ndim != 1 or N < 1:
        raise InputError(f"write_interactive: t must be a non-empty 1-D array, got {t.shape}")
    if centres.shape != (N, topo.nj, 3):
        raise InputError(
            f"write_interactive: centres has shape {centres.shape}, expected ({N}, {topo.nj}, 3) "
            "(samples, joints, xyz) [m]"
        )
    for name, res in (("result", result), ("reference", reference)):
        if res is None:
            continue
        if res.tau.shape[0] != N or res.wrench.shape[:2] != (N, topo.nj):
            raise InputError(
                f"write_interactive: {name} has {res.tau.shape[0]} samples of "
                f"{res.wrench.shape[1]} joints, expected {N} of {topo.nj}"
            )
    for name, arr in (("t", t), ("centres", centres), ("result.wrench", result.wrench)):
        bad = ~np.isfinite(np.asarray(arr)).reshape(N, -1).all(axis=1)
        if bad.any():
            k = int(np.argmax(bad))
            raise InputError(f"write_interactive: {name} is not finite at sample {k}")
    idx = _even(N, max_frames)
    C = centres[idx]
    F = np.asarray(result.wrench, float)[idx, :, :3]
    lo, hi = centres.reshape(-1, 3).min(axis=0), centres.reshape(-1, 3).max(axis=0)
    mid = 0.5 * (lo + hi)
    radius = float(max(np.linalg.norm(centres.reshape(-1, 3) - mid, axis=1).max(), 1e-3))
    fmax = float(np.linalg.norm(np.asarray(result.wrench)[:, :, :3], axis=2).max())
    scale = ARROW_FRACTION * radius / fmax if fmax > 0 else 0.0
    g = np.asarray(getattr(model, "gravity", (0.0, 0.0, 0.0)), float)
    up = -g / np.linalg.norm(g) if np.linalg.norm(g) > 0 else np.array([0.0, 0.0, 1.0])
    pidx = _even(N, MAX_PLOT_POINTS)
    series = []
    actuators = list(getattr(result, "actuators", ())) or [
        f"actuator {i + 1}" for i in range(result.tau.shape[1])
    ]
    for i, a in enumerate(actuators):
        lab = f"{a}, with friction" if reference is not None else a
        series.append({"name": lab, "color": i, "dash": False, "y": _r(result.tau[pidx, i], 3)})
        if reference is not None:
            series.append(
                {
                    "name": f"{a}, no friction",
                    "color": i,
                    "dash": True,
                    "y": _r(reference.tau[pidx, i], 3),
                }
            )
    joints = list(model.joint_names) if hasattr(model, "joint_names") else []
    if len(joints) != topo.nj:
        joints = [j.name for j in model.joints]
    return {
        "title": title,
        "model": getattr(model, "name", ""),
        "up": _r(up, 9),
        "centre": _r(mid, 6),
        "radius": radius,
        "joints": joints,
        "types": [j.type for j in model.joints],
        "bodies": [*list(model.body_names), "base"],
        "segments": [list(map(int, s)) for s in body_segments(model, centres[0])],
        "plates": [[list(map(int, ring)), int(b)] for ring, b in body_plates(model, centres[0])],
        "tube_radius_m": TUBE_FRACTION * radius,
        "t": _r(t[idx], 6),
        "centres": _r(C, 6),
        "forces": _r(F, 3),
        "force_scale_m_per_N": scale,
        "force_max_N": fmax,
        "plot": {"t": _r(t[pidx], 6), "ylabel": "actuator force [N]", "series": series},
    }


def write_interactive(
    model,
    t,
    centres,
    result,
    path,
    *,
    title: str = "",
    reference=None,
    max_frames: int = MAX_FRAMES,
) -> Path:
    """Write the interactive 3-D view of a machine along its trajectory (one HTML file).

    Parameters
    ----------
    model : Model
        Any model: the bodies are drawn as segments between their joint centres.
    t : ndarray (N,)
        Sample times [s].
    centres : ndarray (N, nj, 3)
        Joint centres [m], base frame, model joint order (``Mechanism.joint_centres(kin)``).
    result : ReactionResult
        ``wrench`` (N, nj, 6) [N, N·m]: the force part (parent on child at the joint centre,
        base frame) is drawn as an arrow at each joint, scaled so that the largest over the
        run is ARROW_FRACTION of the machine's radius; ``tau`` (N, na) [N] and ``actuators``
        are plotted against time.
    path : str or Path
        The HTML file.
    title : str
        Heading of the page.
    reference : ReactionResult, optional
        A second solution (e.g. without friction) whose actuator forces are plotted dashed.
    max_frames : int
        Most animation frames embedded (evenly downsampled, first and last kept).

    Returns
    -------
    Path
        The written file.

    Raises
    ------
    InputError
        Shapes that do not match (samples, joints) or a value that is not finite.
    """
    data = _data(model, t, centres, result, title=title, reference=reference, max_frames=max_frames)
    text = json.dumps(data, allow_nan=False, separators=(",", ":")).replace("</", "<\\/")
    page = (
        _PAGE.replace("@TITLE@", html.escape(title or f"pkmdyn: {data['model']}"))
        .replace("@DATA@", text)
        .replace("@SCRIPT@", _SCRIPT)
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(page, encoding="utf-8")
    return path


_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>@TITLE@</title>
<style>
body{margin:0;font-family:sans-serif;font-size:13px;color:#222;background:#fff}
#bar{height:40px;display:flex;align-items:center;gap:10px;padding:0 10px;
border-bottom:1px solid #ccc;box-sizing:border-box}
#bar h1{font-size:14px;margin:0 10px 0 0;white-space:nowrap;overflow:hidden;max-width:260px}
#main{display:flex}
#view{width:640px;height:480px;display:block;cursor:grab;border-right:1px solid #ddd}
#side{padding:8px 12px;width:320px;font-size:12px;line-height:1.5}
#plot{width:980px;height:250px;display:block;cursor:crosshair}
#slider{width:260px}
</style></head>
<body data-status="loading">
<div id="bar"><h1>@TITLE@</h1>
<button id="play" type="button">pause</button>
<input id="slider" type="range" min="0" max="0" value="0" step="1">
<span id="time">t = 0 s</span>
<label><input id="persp" type="checkbox"> perspective</label>
<label><input id="arrows" type="checkbox" checked> force arrows</label>
<label><input id="labels" type="checkbox"> joint names</label>
</div>
<div id="main"><canvas id="view" width="640" height="480"></canvas>
<div id="side"></div></div>
<canvas id="plot" width="980" height="250"></canvas>
<script type="application/json" id="pkmdyn-data">@DATA@</script>
<script>@SCRIPT@</script>
</body></html>
"""

_SCRIPT = r"""
(function () {
"use strict";
var body = document.body;
function fail(msg) { body.dataset.status = "error: " + msg; }
window.addEventListener("error", function (e) { fail(e.message || "script error"); });
var origError = console.error;
console.error = function () {
  fail(Array.prototype.join.call(arguments, " "));
  origError.apply(console, arguments);
};
var D = JSON.parse(document.getElementById("pkmdyn-data").textContent);
var COL = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
           "#7f7f7f", "#bcbd22", "#17becf"];
var view = document.getElementById("view"), vc = view.getContext("2d");
var plot = document.getElementById("plot"), pc = plot.getContext("2d");
var slider = document.getElementById("slider"), tlabel = document.getElementById("time");
var playBtn = document.getElementById("play");
var cbPersp = document.getElementById("persp"), cbArrows = document.getElementById("arrows");
var cbLabels = document.getElementById("labels");
var NF = D.t.length, NJ = D.joints.length, NB = D.bodies.length - 1;
slider.max = String(NF - 1);

function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
function cross(a, b) {
  return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
}
function norm(a) { var n = Math.sqrt(dot(a, a)) || 1; return [a[0] / n, a[1] / n, a[2] / n]; }
var up = norm(D.up);
var a0 = Math.abs(up[0]) < 0.9 ? [1, 0, 0] : [0, 1, 0];
var h1 = norm([a0[0] - dot(a0, up) * up[0], a0[1] - dot(a0, up) * up[1],
               a0[2] - dot(a0, up) * up[2]]);
var h2 = cross(up, h1);
var R = D.radius, yaw = -0.7, pitch = 0.35, zoom = 1.0;
var frame = 0, playing = true, simT = D.t[0], last = null;

function project(p) {
  var q = [p[0] - D.centre[0], p[1] - D.centre[1], p[2] - D.centre[2]];
  var x = dot(q, h1), y = dot(q, h2), z = dot(q, up);
  var cy = Math.cos(yaw), sy = Math.sin(yaw);
  var x1 = cy * x - sy * y, y1 = sy * x + cy * y;
  var cp = Math.cos(pitch), sp = Math.sin(pitch);
  var depth = cp * y1 - sp * z, z2 = sp * y1 + cp * z;
  var f = 1;
  if (cbPersp.checked) { var d0 = 3.5 * R; f = d0 / Math.max(d0 + depth, 0.05 * d0); }
  var s = zoom * 0.36 * Math.min(view.width, view.height) / R * f;
  return [view.width / 2 + s * x1, view.height / 2 - s * z2, depth, s];
}

function arrow(ctx, a, b, color) {
  var dx = b[0] - a[0], dy = b[1] - a[1], L = Math.sqrt(dx * dx + dy * dy);
  if (L < 1) { return; }
  ctx.strokeStyle = color; ctx.fillStyle = color; ctx.lineWidth = 1.6;
  ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); ctx.stroke();
  var hl = Math.min(9, 0.35 * L), ux = dx / L, uy = dy / L;
  ctx.beginPath(); ctx.moveTo(b[0], b[1]);
  ctx.lineTo(b[0] - hl * ux + 0.5 * hl * uy, b[1] - hl * uy - 0.5 * hl * ux);
  ctx.lineTo(b[0] - hl * ux - 0.5 * hl * uy, b[1] - hl * uy + 0.5 * hl * ux);
  ctx.closePath(); ctx.fill();
}

function drawView() {
  var W = view.width, H = view.height, C = D.centres[frame], F = D.forces[frame];
  vc.fillStyle = "#ffffff"; vc.fillRect(0, 0, W, H);
  // base-frame axes at the origin
  var o = project([0, 0, 0]), ax = ["X", "Y", "Z"], L = 0.25 * R;
  for (var i = 0; i < 3; i++) {
    var e = [0, 0, 0]; e[i] = L;
    var pe = project(e);
    vc.strokeStyle = ["#c00", "#070", "#00c"][i]; vc.lineWidth = 1;
    vc.beginPath(); vc.moveTo(o[0], o[1]); vc.lineTo(pe[0], pe[1]); vc.stroke();
    vc.fillStyle = vc.strokeStyle; vc.font = "11px sans-serif";
    vc.fillText(ax[i], pe[0] + 3, pe[1]);
  }
  var P = [], k;
  for (k = 0; k < NJ; k++) { P.push(project(C[k])); }
  var tr = D.tube_radius_m, items = [];
  D.plates.forEach(function (pl) {
    var d = 0;
    pl[0].forEach(function (j) { d += P[j][2]; });
    items.push({kind: 0, ring: pl[0], body: pl[1], d: d / pl[0].length});
  });
  D.segments.forEach(function (s) {
    items.push({kind: 1, a: s[0], b: s[1], body: s[2], d: 0.5 * (P[s[0]][2] + P[s[1]][2])});
  });
  for (k = 0; k < NJ; k++) { items.push({kind: 2, k: k, d: P[k][2]}); }
  items.sort(function (u, v) { return v.d - u.d; });
  items.forEach(function (it) {
    var col, p, w;
    if (it.kind === 0) {
      col = it.body === NB ? "#888888" : COL[it.body % COL.length];
      vc.beginPath();
      it.ring.forEach(function (j, i) {
        if (i === 0) { vc.moveTo(P[j][0], P[j][1]); } else { vc.lineTo(P[j][0], P[j][1]); }
      });
      vc.closePath();
      vc.globalAlpha = 0.28; vc.fillStyle = col; vc.fill();
      vc.globalAlpha = 0.7; vc.strokeStyle = col; vc.lineWidth = 1; vc.stroke();
      vc.globalAlpha = 1;
    } else if (it.kind === 1) {
      var base = it.body === NB, pa = P[it.a], pb = P[it.b];
      col = base ? "#888888" : COL[it.body % COL.length];
      w = Math.max(2, 2 * tr * 0.5 * (pa[3] + pb[3])) * (base ? 0.6 : 1);
      vc.lineCap = "round";
      [[w, "rgba(0,0,0,0.55)"], [0.8 * w, col], [0.3 * w, "rgba(255,255,255,0.45)"]]
        .forEach(function (layer, i) {
          var off = i === 2 ? -0.18 * w : 0;
          vc.strokeStyle = layer[1]; vc.lineWidth = layer[0];
          vc.beginPath(); vc.moveTo(pa[0], pa[1] + off); vc.lineTo(pb[0], pb[1] + off);
          vc.stroke();
        });
    } else {
      p = P[it.k]; w = Math.max(3, 1.7 * tr * p[3]);
      var g = vc.createRadialGradient(p[0] - 0.35 * w, p[1] - 0.35 * w, 0.1 * w, p[0], p[1], w);
      g.addColorStop(0, "#eeeeee"); g.addColorStop(1, "#222222");
      vc.fillStyle = g; vc.beginPath();
      var t = D.types[it.k];
      if (t === "universal" || t === "prismatic") {
        vc.rect(p[0] - w, p[1] - w, 2 * w, 2 * w);
      } else { vc.arc(p[0], p[1], w, 0, 2 * Math.PI); }
      vc.fill();
      if (cbLabels.checked) {
        vc.fillStyle = "#111"; vc.font = "11px sans-serif";
        vc.fillText(D.joints[it.k], p[0] + w + 2, p[1] - w - 2);
      }
    }
  });
  if (cbArrows.checked && D.force_scale_m_per_N > 0) {
    var s = D.force_scale_m_per_N;
    for (k = 0; k < NJ; k++) {
      var tip = [C[k][0] + s * F[k][0], C[k][1] + s * F[k][1], C[k][2] + s * F[k][2]];
      arrow(vc, P[k], project(tip), "rgba(200,0,0,0.85)");
    }
  }
  vc.fillStyle = "#333"; vc.font = "12px sans-serif";
  vc.fillText("t = " + D.t[frame].toFixed(3) + " s   (drag to rotate, wheel to zoom)", 8, H - 10);
}

var plotBox = {l: 72, r: 12, t: 12, b: 34};
var pmin = Infinity, pmax = -Infinity;
D.plot.series.forEach(function (s) {
  s.y.forEach(function (v) { if (v < pmin) { pmin = v; } if (v > pmax) { pmax = v; } });
});
if (!(pmax > pmin)) { pmin -= 1; pmax += 1; }
var pad = 0.05 * (pmax - pmin); pmin -= pad; pmax += pad;
var T0 = D.plot.t[0], T1 = D.plot.t[D.plot.t.length - 1];
if (!(T1 > T0)) { T1 = T0 + 1; }
function px(t) { return plotBox.l + (t - T0) / (T1 - T0) * (plot.width - plotBox.l - plotBox.r); }
function py(v) {
  return plot.height - plotBox.b - (v - pmin) / (pmax - pmin) *
    (plot.height - plotBox.t - plotBox.b);
}
function ticks(a, b, n) {
  var step = Math.pow(10, Math.floor(Math.log10((b - a) / n))), out = [];
  var m = (b - a) / step / n; step *= m > 5 ? 10 : m > 2 ? 5 : m > 1 ? 2 : 1;
  for (var v = Math.ceil(a / step) * step; v <= b; v += step) { out.push(v); }
  return out;
}
function drawPlot() {
  var W = plot.width, H = plot.height;
  pc.fillStyle = "#fff"; pc.fillRect(0, 0, W, H);
  pc.strokeStyle = "#ddd"; pc.fillStyle = "#444"; pc.lineWidth = 1; pc.font = "11px sans-serif";
  ticks(pmin, pmax, 5).forEach(function (v) {
    pc.beginPath(); pc.moveTo(plotBox.l, py(v)); pc.lineTo(W - plotBox.r, py(v)); pc.stroke();
    pc.textAlign = "right"; pc.fillText(String(+v.toPrecision(6)), plotBox.l - 5, py(v) + 4);
    pc.textAlign = "left";
  });
  ticks(T0, T1, 8).forEach(function (v) {
    pc.beginPath(); pc.moveTo(px(v), plotBox.t); pc.lineTo(px(v), H - plotBox.b); pc.stroke();
    pc.fillText(String(+v.toPrecision(6)), px(v) - 8, H - plotBox.b + 14);
  });
  pc.fillText("time [s]", W / 2, H - 4);
  pc.save(); pc.translate(14, (H - plotBox.b + plotBox.t) / 2); pc.rotate(-Math.PI / 2);
  pc.textAlign = "center"; pc.fillText(D.plot.ylabel, 0, 0); pc.restore();
  D.plot.series.forEach(function (s) {
    pc.strokeStyle = COL[s.color % COL.length]; pc.lineWidth = s.dash ? 1 : 1.5;
    pc.setLineDash(s.dash ? [5, 4] : []);
    pc.beginPath();
    for (var i = 0; i < s.y.length; i++) {
      if (i === 0) { pc.moveTo(px(D.plot.t[i]), py(s.y[i])); }
      else { pc.lineTo(px(D.plot.t[i]), py(s.y[i])); }
    }
    pc.stroke();
  });
  pc.setLineDash([]);
  var x = px(D.t[frame]);
  pc.strokeStyle = "#000"; pc.lineWidth = 1.5;
  pc.beginPath(); pc.moveTo(x, plotBox.t); pc.lineTo(x, H - plotBox.b); pc.stroke();
}

function side() {
  var s = "<b>" + D.model + "</b>: " + NJ + " joints, " + NB + " bodies, " + NF +
    " frames.<br>Bodies are drawn as tubes between their joint centres, platforms as " +
    "plates (grey: the base).<br>" +
    "Red arrows: the reaction force on each joint's child body at the joint centre; " +
    "the longest, " + D.force_max_N.toFixed(1) + " N, is drawn " +
    (D.force_max_N * D.force_scale_m_per_N).toFixed(3) + " m long.<br>" +
    "Joints: squares universal or prismatic, dots spherical, revolute or weld.<br>" +
    "Click the plot to move the time cursor.<br><b>Actuator forces</b> (below):<br>";
  D.plot.series.forEach(function (c) {
    var col = COL[c.color % COL.length];
    s += "<span style='display:inline-block;width:22px;border-top:2px " +
      (c.dash ? "dashed " : "solid ") + col + ";vertical-align:middle'></span> " +
      c.name.replace(/&/g, "&amp;").replace(/</g, "&lt;") + "<br>";
  });
  document.getElementById("side").innerHTML = s;
}

function setFrame(k) {
  frame = Math.max(0, Math.min(NF - 1, k));
  slider.value = String(frame);
  tlabel.textContent = "t = " + D.t[frame].toFixed(3) + " s";
  drawView(); drawPlot();
}
function nearest(t) {
  var lo = 0, hi = NF - 1;
  while (hi - lo > 1) { var m = (lo + hi) >> 1; if (D.t[m] <= t) { lo = m; } else { hi = m; } }
  return (t - D.t[lo] < D.t[hi] - t) ? lo : hi;
}
function tick(now) {
  if (playing && NF > 1) {
    if (last !== null) {
      simT += (now - last) / 1000;
      if (simT > D.t[NF - 1]) { simT = D.t[0]; }
      setFrame(nearest(simT));
    }
    last = now;
  } else { last = null; }
  window.requestAnimationFrame(tick);
}

playBtn.addEventListener("click", function () {
  playing = !playing; playBtn.textContent = playing ? "pause" : "play"; simT = D.t[frame];
});
slider.addEventListener("input", function () {
  playing = false; playBtn.textContent = "play"; setFrame(parseInt(slider.value, 10));
  simT = D.t[frame];
});
[cbPersp, cbArrows, cbLabels].forEach(function (c) {
  c.addEventListener("change", function () { drawView(); });
});
var drag = null;
view.addEventListener("pointerdown", function (e) {
  drag = [e.clientX, e.clientY]; view.setPointerCapture(e.pointerId);
});
view.addEventListener("pointermove", function (e) {
  if (!drag) { return; }
  yaw += 0.01 * (e.clientX - drag[0]);
  pitch = Math.max(-1.55, Math.min(1.55, pitch + 0.01 * (e.clientY - drag[1])));
  drag = [e.clientX, e.clientY]; drawView();
});
view.addEventListener("pointerup", function () { drag = null; });
view.addEventListener("wheel", function (e) {
  e.preventDefault(); zoom *= Math.exp(-0.001 * e.deltaY); drawView();
}, {passive: false});
plot.addEventListener("click", function (e) {
  var r = plot.getBoundingClientRect();
  var t = T0 + (e.clientX - r.left - plotBox.l) / (plot.width - plotBox.l - plotBox.r) * (T1 - T0);
  setFrame(nearest(t)); simT = D.t[frame];
});

side();
setFrame(0);
var rect = view.getBoundingClientRect();
body.dataset.view = JSON.stringify([rect.left, rect.top, rect.width, rect.height]);
body.dataset.frames = String(NF);
if (body.dataset.status === "loading") { body.dataset.status = "ok"; }
if (window.location.hash === "#paused") { playing = false; playBtn.textContent = "play"; }
window.requestAnimationFrame(tick);
})();
"""

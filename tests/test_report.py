"""The report: SVG beside every PNG, difference panels and words in the legends, provenance,
tables as CSV/Parquet with a Table Schema, and the interactive page in headless Chromium."""

import base64
import hashlib
import json
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
from html.parser import HTMLParser
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

import pkmdyn
from pkmdyn.errors import InputError
from pkmdyn.io import write_table
from pkmdyn.io.parquet import read_parquet
from pkmdyn.report.figures import body_plates, body_segments, plot_drive_forces, save_figure
from pkmdyn.report.interactive import MAX_FRAMES, write_interactive
from pkmdyn.studies import run_paper
from pkmdyn.table import Table

PAPER_FIGURES = (
    "fig12_drive_limb_reactions",
    "fig13a_constrained_limb_reactions",
    "fig13b_constrained_limb_torques",
    "fig14_drive_forces",
    "fig16_rotation_angles",
    "fig17_rotation_errors",
    "robot",
    "kinematics",
    "torque_speed",
    "load_histograms",
)
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None,
    reason="Chromium is not installed: the interactive page is not checked in a browser "
    "(`make chromium` installs it, as root with apt-get)",
)


@pytest.fixture(scope="module")
def model():
    return pkmdyn.load_model("lomp")


@pytest.fixture(scope="module")
def paper(model, tmp_path_factory):
    """The paper study at a coarse step (101 samples) with a 20 ms control study."""
    out = tmp_path_factory.mktemp("paper")
    summary = run_paper(model, out, dt=0.01, control_duration=0.02)
    return out, summary


@pytest.fixture(scope="module")
def solved(model):
    mech = pkmdyn.mechanism_for(model)
    traj = pkmdyn.default_path(model, dt=0.02)
    kin = mech.inverse(traj.q, traj.qd, traj.qdd)
    kw = dict(wrench_ext=model.wrench_ext)
    res = pkmdyn.inverse_dynamics(model, traj.q, traj.qd, traj.qdd, friction=True, **kw)
    ref = pkmdyn.inverse_dynamics(model, traj.q, traj.qd, traj.qdd, friction=False, **kw)
    return traj, mech.joint_centres(kin), res, ref


# ---------------------------------------------------------------- figures


def _svg_ok(path: Path) -> ET.Element:
    root = ET.parse(path).getroot()  # well-formed XML
    assert root.tag.endswith("svg"), path
    return root


def _line_figure():
    fig = Figure(figsize=(4, 3))
    fig.subplots().plot([0, 1], [0, 1])
    return fig


def test_save_figure_writes_png_and_svg(tmp_path):
    png = save_figure(_line_figure(), tmp_path / "sub" / "a.png")
    assert png == tmp_path / "sub" / "a.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    svg = tmp_path / "sub" / "a.svg"
    _svg_ok(svg)
    # no date and fixed ids in the SVG: the same figure drawn again gives the same file
    save_figure(_line_figure(), tmp_path / "b.png")
    assert svg.read_bytes() == (tmp_path / "b.svg").read_bytes()


def test_drive_force_figure_has_a_difference_panel_and_words(solved, tmp_path):
    traj, _, res, ref = solved
    plot_drive_forces(traj.t, ref, res, tmp_path / "f.png")
    text = (tmp_path / "f.svg").read_text()
    # matplotlib writes each text as a comment beside its glyph paths
    for words in ("P1: first iteration, no friction", "P3: converged, with friction"):
        assert f"<!-- {words} -->" in text
    assert "<!-- P2: with − without friction -->" in text
    assert "tau1 iteration" not in text  # no code names
    # two panels (forces and their difference)
    assert len(re.findall(r'<g id="axes_\d+"', text)) == 2


def test_paper_svgs_and_words(paper):
    out, _ = paper
    for f in PAPER_FIGURES:
        _svg_ok(out / f"{f}.svg")
        assert (out / f"{f}.png").is_file()
    fig12 = (out / "fig12_drive_limb_reactions.svg").read_text()
    assert "<!-- U1: converged, with friction -->" in fig12
    assert "<!-- U3: first iteration, no friction -->" in fig12
    assert len(re.findall(r'<g id="axes_\d+"', fig12)) == 6  # x, y, z each with its difference
    fig16 = (out / "fig16_rotation_angles.svg").read_text()
    assert "<!-- feedforward PD + friction compensation -->" in fig16
    assert "<!-- compensated − uncompensated -->" in fig16
    assert "feedforward_pd" not in fig16


# ---------------------------------------------------------------- report and provenance


_VOID = frozenset({"meta", "img", "br", "hr", "input", "link"})


class _Checker(HTMLParser):
    """Balanced non-void tags, collected <img> and <a> attributes."""

    def __init__(self):
        super().__init__()
        self.stack, self.imgs, self.links, self.errors = [], [], [], []

    def handle_starttag(self, tag, attrs):
        if tag == "img":
            self.imgs.append(dict(attrs))
        if tag == "a":
            self.links.append(dict(attrs).get("href"))
        if tag not in _VOID:
            self.stack.append(tag)

    def handle_startendtag(self, tag, attrs):  # <img ... />
        self.handle_starttag(tag, attrs)
        if tag not in _VOID:
            self.stack.pop()

    def handle_endtag(self, tag):
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes {self.stack[-1:] or 'nothing'}")
        else:
            self.stack.pop()


def test_paper_report_html_is_valid_and_self_contained(paper):
    out, _ = paper
    page = (out / "report.html").read_text()
    assert page.startswith("<!DOCTYPE html>")
    chk = _Checker()
    chk.feed(page)
    chk.close()
    assert not chk.errors and not chk.stack, (chk.errors, chk.stack)
    files = {i["data-file"] for i in chk.imgs}
    assert files == {f"{f}.png" for f in PAPER_FIGURES}
    for img in chk.imgs:  # every image embedded, and the bytes are the file's
        src = img["src"]
        assert src.startswith("data:image/png;base64,"), img["data-file"]
        data = base64.b64decode(src.split(",", 1)[1])
        assert data == (out / img["data-file"]).read_bytes()
    assert "interactive.html" in chk.links
    assert "http://" not in page and "https://" not in page  # nothing fetched from a network
    assert "<h2>Provenance</h2>" in page


def test_provenance_in_summary_and_report(paper, model):
    out, summary = paper
    prov = json.loads((out / "summary.json").read_text())["provenance"]
    assert prov == summary["provenance"]
    text = resources.files("pkmdyn.model.presets").joinpath("lomp.toml").read_bytes()
    assert prov["model_sha256"] == hashlib.sha256(text).hexdigest()
    assert prov["pkmdyn_version"] == pkmdyn.__version__
    assert prov["date_utc"].endswith("+00:00") and "T" in prov["date_utc"]
    assert isinstance(prov["command_line"], list) and prov["command_line"]
    assert prov["platform"]["numpy"] == np.__version__
    md = (out / "report.md").read_text()
    assert prov["model_sha256"] in md and f"pkmdyn {pkmdyn.__version__}" in md


def test_model_hash_of_a_model_file(tmp_path):
    from pkmdyn.report.html import model_sha256

    text = resources.files("pkmdyn.model.presets").joinpath("prs3.toml").read_text()
    f = tmp_path / "m.toml"
    f.write_text(text + "\n# a comment changes the hash\n")
    m = pkmdyn.load_model(f)
    assert model_sha256(m) == hashlib.sha256(f.read_bytes()).hexdigest()
    assert model_sha256(m) != model_sha256(pkmdyn.load_model("prs3"))


# ---------------------------------------------------------------- tables


def _table():
    tb = Table()
    tb.add("t", np.array([0.0, 0.1, 0.2]), "s", "time")
    tb.add("tau1", np.array([1.0, -2.5, 1e-12 + 3]), "N", "force of P1")
    tb.add("iterations", np.array([1, 3, 2]), "-", "solves")
    return tb


def test_write_table_csv_and_schema(tmp_path):
    tb = _table()
    guide = write_table(tmp_path / "a.csv", tb)
    assert guide == tmp_path / "a.columns.csv"
    lines = (tmp_path / "a.csv").read_text().splitlines()
    assert lines[0] == "t,tau1,iterations" and lines[2] == "0.1,-2.5,3"
    schema = json.loads((tmp_path / "a.schema.json").read_text())
    assert [f["name"] for f in schema["fields"]] == list(tb.names)
    assert [f["unit"] for f in schema["fields"]] == ["s", "N", "-"]
    assert schema["fields"][1]["type"] == "number"
    assert "force of P1" in schema["fields"][1]["description"]


def test_write_table_parquet_round_trip(tmp_path):
    pytest.importorskip("pyarrow")
    tb = _table()
    write_table(tmp_path / "a.csv", tb, format="parquet")
    assert not (tmp_path / "a.csv").exists()
    back = read_parquet(tmp_path / "a.parquet")
    for name in tb.names:
        np.testing.assert_array_equal(back[name], tb[name])  # exact, dtype kept
        assert back.guide[name] == tb.guide[name]
    assert (tmp_path / "a.schema.json").is_file() and (tmp_path / "a.columns.csv").is_file()


def test_write_table_refuses_an_unknown_format(tmp_path):
    with pytest.raises(InputError, match="unknown table format 'xlsx'"):
        write_table(tmp_path / "a.csv", _table(), format="xlsx")


# ---------------------------------------------------------------- interactive page


def _embedded(path: Path) -> dict:
    page = path.read_text()
    m = re.search(r'<script type="application/json" id="pkmdyn-data">(.*?)</script>', page, re.S)
    return json.loads(m.group(1).replace("<\\/", "</"))


def test_body_segments_join_joints_of_one_body(model, solved):
    _, C, _, _ = solved
    topo = model.topology
    segs = body_segments(model, C[0])
    for k1, k2, b in segs:
        on = {topo.parent[k1], topo.child[k1]} & {topo.parent[k2], topo.child[k2]}
        assert b in on, (model.joint_names[k1], model.joint_names[k2], b)
    drawn = {b for _, _, b in segs}
    # every body with at least two joints is drawn
    for b in range(topo.nb):
        if sum(1 for k in range(topo.nj) if b in (topo.parent[k], topo.child[k])) >= 2:
            assert b in drawn, model.body_names[b]


@pytest.mark.parametrize("name", pkmdyn.preset_names())
def test_body_plates_are_platforms_and_base(name):
    """Platforms are drawn as plates: each corner a joint of that body, the polygon not crossed."""
    m = pkmdyn.load_model(name)
    mech = pkmdyn.mechanism_for(m)
    traj = pkmdyn.default_path(m, dt=0.5)
    C = mech.joint_centres(mech.inverse(traj.q[:1], traj.qd[:1], traj.qdd[:1]))[0]
    topo = m.topology
    plates = body_plates(m, C)
    for ring, b in plates:
        assert len(ring) >= 3 and len(set(ring)) == len(ring)
        for k in ring:
            assert b in (topo.parent[k], topo.child[k]), (name, m.joint_names[k], b)
        # corners in order about the centroid: consecutive angles all turn the same way
        P = C[ring] - C[ring].mean(axis=0)
        n = np.cross(P[0], P[1])
        turns = [np.dot(np.cross(P[i], P[(i + 1) % len(P)]), n) for i in range(len(P))]
        assert min(turns) > 0, (name, b, turns)
    bodies = {b for _, b in plates}
    # a body with three or more joints spread in a plane is a plate, and so is the base when
    # three or more joints hang from it (every preset but the planar five-bar's two)
    assert (topo.nb in bodies) == (sum(1 for k in range(topo.nj) if topo.parent[k] == topo.nb) >= 3)


def test_interactive_draws_plates_and_tubes(model, solved, tmp_path):
    traj, C, res, _ = solved
    d = _embedded(write_interactive(model, traj.t, C, res, tmp_path / "i.html"))
    # lomp has two plates: the base (three housings hang from it) and the moving platform
    # (three S joints and the central limb's joint); every other body is a tube
    assert {b for _, b in d["plates"]} == {model.topology.nb, model.body_names.index("platform")}
    platform = next(r for r, b in d["plates"] if b == model.body_names.index("platform"))
    assert {model.joint_names[k] for k in platform} >= {"S1", "S2", "S3"}
    assert 0 < d["tube_radius_m"] < 0.05 * d["radius"]  # thin beside the machine


def test_interactive_data_are_the_results(model, solved, tmp_path):
    traj, C, res, ref = solved
    path = write_interactive(model, traj.t, C, res, tmp_path / "i.html", title="x", reference=ref)
    d = _embedded(path)
    idx = [int(np.argmin(np.abs(traj.t - t))) for t in d["t"]]
    assert idx[0] == 0 and idx[-1] == traj.t.size - 1
    np.testing.assert_allclose(d["centres"], C[idx], atol=1e-6)  # [m], rounded to 1 µm
    np.testing.assert_allclose(d["forces"], res.wrench[idx, :, :3], atol=1e-3)  # [N]
    fmax = np.linalg.norm(res.wrench[:, :, :3], axis=2).max()
    assert d["force_max_N"] == pytest.approx(fmax, rel=1e-12)
    assert d["up"] == pytest.approx([0, 0, -1])  # gravity +Z on the lomp preset
    names = [s["name"] for s in d["plot"]["series"]]
    assert names[:2] == ["P1, with friction", "P1, no friction"]
    # at most MAX_FRAMES frames, however long the trajectory
    long_t = np.linspace(0, 1, 1001)
    big = np.repeat(C[:1], 1001, axis=0)

    class R:
        tau = np.zeros((1001, 3))
        wrench = np.ones((1001, C.shape[1], 6))
        actuators = ("P1", "P2", "P3")

    p2 = write_interactive(model, long_t, big, R, tmp_path / "j.html", title="long")
    assert len(_embedded(p2)["t"]) == MAX_FRAMES


def test_interactive_refuses_mismatched_shapes(model, solved, tmp_path):
    traj, C, res, _ = solved
    with pytest.raises(InputError, match="centres has shape"):
        write_interactive(model, traj.t, C[:-1], res, tmp_path / "i.html")


def _chromium(url: str, tmp: Path, *extra: str) -> subprocess.CompletedProcess:
    args = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={tmp / 'chromium-profile'}",
        "--window-size=1000,800",
        "--virtual-time-budget=3000",
        "--enable-logging=stderr",
        "--v=0",
        *extra,
        url,
    ]
    return subprocess.run(args, capture_output=True, text=True, timeout=120)


def _body_attrs(dom: str) -> dict:
    m = re.search(r"<body([^>]*)>", dom)
    assert m, dom[:500]
    return dict(re.findall(r'([\w-]+)="([^"]*)"', m.group(1)))


@needs_chromium
def test_interactive_page_in_headless_chromium(paper, tmp_path):
    from PIL import Image

    out, _ = paper
    url = (out / "interactive.html").resolve().as_uri()
    p = _chromium(url, tmp_path, "--dump-dom")
    assert p.returncode == 0, p.stderr[-2000:]
    attrs = _body_attrs(p.stdout)
    assert attrs.get("data-status") == "ok", attrs
    assert "Uncaught" not in p.stderr, [ln for ln in p.stderr.splitlines() if "Uncaught" in ln]
    left, top, width, height = (int(round(float(v))) for v in json.loads(attrs["data-view"]))
    assert width >= 400 and height >= 300
    shot = tmp_path / "shot.png"
    p = _chromium(url, tmp_path, f"--screenshot={shot}")
    assert p.returncode == 0 and shot.is_file(), p.stderr[-2000:]
    img = np.asarray(Image.open(shot).convert("L"), float)
    view = img[top : top + height, left : left + width]
    assert view.shape[0] >= 300 and view.shape[1] >= 400, view.shape
    # a blank canvas has variance 0; the machine, its arrows and axes give far more
    inked = (view < 200).mean()
    assert view.var() > 50.0 and inked > 0.005, (view.var(), inked)


@needs_chromium
def test_headless_check_sees_a_script_error(paper, tmp_path):
    """The status check can fail: the same page with broken data reports the error."""
    out, _ = paper
    page = (out / "interactive.html").read_text()
    bad = re.sub(
        r'(<script type="application/json" id="pkmdyn-data">).*?(</script>)',
        r"\1{not json\2",
        page,
        flags=re.S,
    )
    f = tmp_path / "bad.html"
    f.write_text(bad)
    p = _chromium(f.resolve().as_uri(), tmp_path, "--dump-dom")
    assert _body_attrs(p.stdout).get("data-status", "").startswith("error"), p.stdout[:300]

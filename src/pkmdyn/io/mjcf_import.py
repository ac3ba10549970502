"""Import of MuJoCo XML (MJCF) closed-chain models as pkmdyn model files.

MuJoCo itself compiles the file (``mujoco`` is needed: the dev dependency), so every MJCF rule
is MuJoCo's own: frames from ``pos``/``quat``/``euler``/``axisangle``/``xyaxes``/``zaxis`` with
the ``compiler`` settings (angle units, ``eulerseq``), ``childclass`` and ``default`` classes,
``fullinertia``/``diaginertia`` + ``quat`` and masses from geoms (``inertiafromgeom``). The
translation reads only the compiled ``MjModel`` and MuJoCo's kinematics at the reference:

* **Reference configuration**: the first keyframe (or the one named by ``key``), else
  ``qpos0``, assembled onto the loop closures by Gauss-Newton on MuJoCo's equality residuals
  (minimum-norm steps, to 1e-12 m); each body's ``reference`` is MuJoCo's ``xpos``/``xmat``
  there [m]; masses, COMs and inertias are ``body_mass``, ``body_ipos``, ``body_iquat`` and
  ``body_inertia`` (kg, m, kg·m², body frame).
* **Tree joints**: ``hinge`` → revolute, ``slide`` → prismatic, ``ball`` → spherical, no joint
  → weld to the parent body; two hinges of one body with a common anchor and perpendicular
  axes → universal (the pattern of pkmdyn's own export), and a massless body (≤ 1e-6 kg)
  holding one hinge whose single child holds one hinge through the same point, perpendicular
  → universal (the intermediate body is dropped). Bodies fixed to the world are part of the
  ground ``base``. Names are MuJoCo's (a body and a joint may share one: pkmdyn keeps
  separate sets).
* **Coordinates**: a hinge's pkmdyn coordinate is MuJoCo's qpos [rad], shifted by the middle
  of its ``range`` when it has one (pkmdyn's angle limit is |value| ≤ angle_max); a slide's is
  the child origin's position along the axis in the parent frame [m] (pkmdyn's stroke), shifted
  so that ``stroke_min`` ≥ 0. ``ref`` is that coordinate at the reference.
* **Loop closures**: ``connect`` → spherical cut joint (body1 = parent), ``weld`` → weld,
  two ``connect`` between one body pair → one revolute about the line through the anchors
  (its redundant directions are reported by ``pkmdyn model check``). A body with a
  ``freejoint`` closed by such constraints gets no tree joint of its own: pkmdyn keeps one of
  its closures as its tree joint (the free platform of pkmdyn's export). ``joint`` equalities
  (couplings) are refused unless ``drop_couplings``.
* **Reliefs** (options, each listed): ``universal_hinges`` makes a hinge of a planar loop
  closed by a ``connect`` a universal joint, its second axis normal to the hinge axis and to
  the line from the hinge to the connect on its child body — the loop's out-of-plane closure
  row, redundant for a spherical cut in a planar loop, is then independent: the out-of-plane
  force at the connect is determined (zero under in-plane loads), the joint transmits no moment
  about that axis, and the motion is unchanged (that axis stays at 0). ``spin_balls`` splits
  a ball whose child is a rod closed by a ``connect`` (spherical at both ends: its spin about
  the line through the two centres is a free coordinate) into a universal joint to a massless
  cross and a revolute ``<ball>_spin`` about that line, a zero-torque actuated joint: the same
  kinematics (away from the cross's lock at 90°), the spin a coordinate.
* **Meshes**: mesh geoms whose files are absent (``meshes="auto"``; all with ``"drop"``) and
  absent textures are removed before MuJoCo compiles the file (:func:`mjcf_spec`); exact for
  the dynamics when every moving body's mass is its ``<inertial>`` or non-mesh geoms; a moving
  body whose mass MuJoCo would compute from a removed mesh is refused, naming it.
* **Actuators**: ``motor``, ``position``, ``general`` on a joint → that joint is actuated
  (pkmdyn computes the joint force itself; the actuator's dynamics, gains and ``gear`` are
  listed, and ``ctrlrange`` × ``gear`` of a motor on a hinge becomes its ``motor.torque_max_Nm``).
  The generalised coordinates are the actuated joints' coordinates.
* **Friction**: ``damping`` d → viscous μv = d (slides) or d / r² (hinges, balls; r the friction
  radius, 1 m unless an overlay gives one); ``frictionloss`` (a constant friction) has no
  pkmdyn law and is listed, as are springs, armature, tendons, contacts, collision geoms,
  sites and sensors — all in one warning block, never dropped silently.
"""

from __future__ import annotations

import json
import math
import xml.parsers.expat
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._toml import read_toml
from ..errors import InputError, ModelError

__all__ = [
    "MESH_MODES",
    "MjcfImport",
    "apply_friction_overlay",
    "compile_mjcf",
    "import_mjcf",
    "load_mjcf",
    "mjcf_spec",
    "to_toml",
]

#: closure residual [m] to which the reference configuration is assembled
ASSEMBLY_TOL = 1e-12
#: a body at most this heavy [kg] between two hinges is a universal joint's cross
MASSLESS = 1e-6
_PERP = 1e-9
#: pkmdyn's export pads (io/mjcf.py): undone on files it wrote
_EXPORT_MASSLESS = (1e-6, 1e-9)
_EXPORT_PAD = 1e-9
# MuJoCo's enum values (mjtEq, mjtJoint, mjtObj) as plain ints: compiled arrays hold ints
_E_CONNECT, _E_WELD, _E_JOINT = 0, 1, 2
_J_FREE, _J_BALL, _J_SLIDE, _J_HINGE = 0, 1, 2, 3
_O_SITE = 6
#: default sine path of an imported model: amplitude [rad, m], frequency [Hz], duration [s]
SINE_AMPLITUDE = {"revolute": 0.05, "prismatic": 0.01}


@dataclass
class MjcfImport:
    """The result of :func:`import_mjcf`.

    Attributes
    ----------
    data : dict
        The model file's content (``pkmdyn.model.build_model(data, source)`` builds it).
    notes : list of str
        What was recognised and how (universal joints, free platforms, coordinate shifts).
    warnings : list of str
        Everything in the file pkmdyn cannot express (one block, nothing dropped silently).
    source : str
    qpos : ndarray or None
        MuJoCo's qpos at the reference configuration as assembled (for comparisons).
    """

    data: dict
    notes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    source: str = ""
    qpos: np.ndarray | None = None

    def report(self) -> str:
        """Notes and the warning block as text."""
        out = [f"import {self.source}:"] + [f"  {n}" for n in self.notes]
        if self.warnings:
            out.append("not expressible in pkmdyn (listed, not modelled):")
            out += [f"  - {w}" for w in self.warnings]
        return "\n".join(out)


# --------------------------------------------------------------------------------------------
# XML elements and their lines (for messages)
# --------------------------------------------------------------------------------------------
class _Lines:
    """Line of each body, joint, equality, actuator element in document order."""

    def __init__(self, text: str, source: str):
        self.body: list[int] = []
        self.joint: list[int] = []
        self.equality: list[tuple[str, int]] = []
        self.actuator: list[tuple[str, int]] = []
        self.pkmdyn_export = "pkmdyn export of model" in text[:2000]
        stack: list[str] = []
        p = xml.parsers.expat.ParserCreate()

        def start(tag, attrs):
            line = p.CurrentLineNumber
            parent = stack[-1] if stack else ""
            in_world = "worldbody" in stack
            if in_world and tag == "body":
                self.body.append(line)
            elif in_world and tag in ("joint", "freejoint") and parent == "body":
                self.joint.append(line)
            elif parent == "equality":
                self.equality.append((tag, line))
            elif parent == "actuator":
                self.actuator.append((tag, line))
            stack.append(tag)

        def end(tag):
            stack.pop()

        p.StartElementHandler = start
        p.EndElementHandler = end
        try:
            p.Parse(text, True)
        except xml.parsers.expat.ExpatError as exc:
            raise ModelError(
                f"{source}: not valid XML: {xml.parsers.expat.ErrorString(exc.code)} "
                f"(line {exc.lineno}, column {exc.offset + 1})"
            ) from None

    @staticmethod
    def at(lst, i) -> str:
        if 0 <= i < len(lst):
            v = lst[i]
            return f"line {v[1] if isinstance(v, tuple) else v}"
        return "line ?"


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------
def _mujoco():
    try:
        import mujoco
    except ImportError:  # pragma: no cover - mujoco is a dev dependency
        raise InputError(
            "MJCF import needs the 'mujoco' package (pip install mujoco): MuJoCo compiles the file"
        ) from None
    return mujoco


def _name(mm, obj, i, fallback: str) -> str:
    mujoco = _mujoco()
    n = mujoco.mj_id2name(mm, obj, i)
    return n if n else fallback


def _quat_R(q) -> np.ndarray:
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _clean(v, tol=1e-15):
    """A list of floats with round-off below ``tol`` set to exactly 0 (readable files)."""
    a = np.array(v, float)
    a = np.where(np.abs(a) < tol, 0.0, a)
    return a.tolist()


#: what ``meshes`` may be (:func:`compile_mjcf`)
MESH_MODES = ("auto", "keep", "drop")


@dataclass
class _Dropped:
    """What :func:`_compile` removed before MuJoCo compiled the file."""

    meshes: list[str] = field(default_factory=list)
    geoms: int = 0
    textures: list[str] = field(default_factory=list)
    #: bodies whose mass MuJoCo would take from a dropped mesh geom: (name, line, moves)
    mass_bodies: list[tuple[str, str, bool]] = field(default_factory=list)
    reason: str = ""


def _xml_error(exc, source: str) -> ModelError:
    msg = " ".join(str(exc).replace("XML Error:", "").replace("Error:", "").split())
    msg = msg.replace(" Element ", " (element ").rstrip()
    if "(element" in msg:
        msg += ")"
    return ModelError(f"{source}: MuJoCo cannot read it: {msg}")


def _compile(path: Path | None, text: str, source: str, meshes: str = "auto", fix_base=False):
    """MuJoCo's compiled model of the file, and what was dropped (meshes, textures) first."""
    spec, dropped = _spec(path, text, source, meshes, fix_base)
    try:
        return spec.compile(), dropped
    except ValueError as exc:
        raise _xml_error(exc, source) from None


def _spec(path: Path | None, text: str, source: str, meshes: str = "auto", fix_base=False):
    """MuJoCo's MjSpec of the file with the meshes (and textures) removed, and what was."""
    mujoco = _mujoco()
    if meshes not in MESH_MODES:
        raise InputError(f"meshes = '{meshes}': use one of {', '.join(MESH_MODES)}")
    try:
        if path is not None:
            spec = mujoco.MjSpec.from_file(str(path))
        else:
            spec = mujoco.MjSpec.from_string(text)
    except ValueError as exc:
        raise _xml_error(exc, source) from None
    dropped = _Dropped()
    if meshes != "keep":
        base = path.parent if path is not None else Path.cwd()

        def absent(sub, file):
            p = Path(file)
            return not (p if p.is_absolute() else base / sub / p).is_file()

        gone = {
            m.name
            for m in spec.meshes
            if m.file and (meshes == "drop" or absent(spec.compiler.meshdir, m.file))
        }
        if gone:
            dropped.reason = (
                "meshes = 'drop'"
                if meshes == "drop"
                else f"{len(gone)} of {len(spec.meshes)} mesh files absent"
            )
            _drop_meshes(mujoco, spec, gone, dropped, fix_base)
        tex = [t for t in spec.textures if t.file and absent(spec.compiler.texturedir, t.file)]
        if tex:
            names = {t.name for t in tex}
            dropped.textures = sorted(t.name or t.file for t in tex)
            for mat in spec.materials:
                mat.textures = ["" if t in names else t for t in mat.textures]
            for t in tex:
                spec.delete(t)
    moving_massless = [b for b in dropped.mass_bodies if b[2]]
    if moving_massless:
        n, ln, _ = moving_massless[0]
        raise ModelError(
            f"{source}: body '{n}' ({ln}) takes its mass from mesh geoms whose files are not "
            f"read ({dropped.reason}): MuJoCo computes it from the mesh volume, so the import "
            "would have the wrong mass; give the body an <inertial>, supply the mesh files, or "
            "remove the body"
            + (
                f" (also: {', '.join(b[0] for b in moving_massless[1:])})"
                if len(moving_massless) > 1
                else ""
            )
        )
    return spec, dropped


def _drop_meshes(mujoco, spec, gone: set, dropped: _Dropped, fix_base: bool) -> None:
    """Delete the mesh assets ``gone`` and every geom using one; note the bodies whose mass
    MuJoCo would have computed from such a geom (inertiafromgeom, inertiagrouprange)."""
    IFG = mujoco.mjtInertiaFromGeom
    mode = spec.compiler.inertiafromgeom
    lo, hi = (int(x) for x in spec.compiler.inertiagrouprange)

    def moves(b) -> bool:
        while b is not None and b.name != "world" and b != spec.worldbody:
            for j in b.joints:
                if not (fix_base and j.type == mujoco.mjtJoint.mjJNT_FREE):
                    return True
            b = b.parent
        return False

    seen = set()
    for g in list(spec.geoms):
        if g.type != mujoco.mjtGeom.mjGEOM_MESH or g.meshname not in gone:
            continue
        b = g.parent
        from_geoms = mode == IFG.mjINERTIAFROMGEOM_TRUE or (
            mode == IFG.mjINERTIAFROMGEOM_AUTO and not b.explicitinertial
        )
        has_mass = (g.mass > 0) if not math.isnan(g.mass) else g.density > 0
        if from_geoms and has_mass and lo <= g.group <= hi and b.name not in seen:
            seen.add(b.name)
            dropped.mass_bodies.append((b.name, b.info or "line ?", moves(b)))
        spec.delete(g)
        dropped.geoms += 1
    for m in list(spec.meshes):
        if m.name in gone:
            dropped.meshes.append(m.file)
            spec.delete(m)


def compile_mjcf(path_or_text, *, meshes: str = "auto", fix_base: bool = False):
    """The ``mujoco.MjModel`` that :func:`import_mjcf` reads (for comparisons with MuJoCo).

    Parameters
    ----------
    path_or_text : str or Path
        An ``.xml`` file, or the XML text itself (starting with ``<``).
    meshes : {"auto", "keep", "drop"}
        ``"auto"``: the mesh assets whose files are absent, and every geom using one, are
        removed before MuJoCo compiles the file (textures whose files are absent too);
        ``"drop"``: every mesh; ``"keep"``: none (MuJoCo then needs every file). Refused when a
        moving body would take its mass from a removed mesh.
    fix_base : bool
        As in :func:`import_mjcf` (a body under a free joint that is fixed does not move).

    Returns
    -------
    mujoco.MjModel
    """
    path, text, source = _source(path_or_text, None)
    return _compile(path, text, source, meshes, fix_base)[0]


def mjcf_spec(path_or_text, *, meshes: str = "auto", fix_base: bool = False):
    """The ``mujoco.MjSpec`` that :func:`compile_mjcf` compiles (meshes removed as there), to
    modify before compiling.

    Returns
    -------
    mujoco.MjSpec
    """
    path, text, source = _source(path_or_text, None)
    return _spec(path, text, source, meshes, fix_base)[0]


def _source(path_or_text, source):
    """(path or None, text, source name) of a file or an XML text."""
    if isinstance(path_or_text, str) and path_or_text.lstrip().startswith("<"):
        return None, path_or_text, source or "<mjcf>"
    path = Path(path_or_text)
    source = source or str(path)
    if not path.is_file():
        raise ModelError(f"{source}: no such MJCF file")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelError(f"{source}: cannot read: {exc}") from None
    return path, text, source


def _assemble(mm, d, eq_ids, source: str) -> tuple[float, float]:
    """Project d.qpos onto the equality constraints ``eq_ids`` (Gauss-Newton, minimum-norm
    steps); returns (initial, final) residual [m]."""
    mujoco = _mujoco()
    saved = (mm.opt.disableflags, mm.opt.jacobian, mm.eq_active0.copy())
    mm.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(
        mujoco.mjtDisableBit.mjDSBL_LIMIT
    )
    mm.opt.jacobian = int(mujoco.mjtJacobian.mjJAC_DENSE)
    active = np.zeros(mm.neq, np.uint8)
    active[list(eq_ids)] = 1
    d.eq_active[:] = active
    r0 = rn = 0.0
    try:
        for it in range(60):
            mujoco.mj_forward(mm, d)
            eq = d.efc_type == int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)
            if not eq.any():
                break
            r = d.efc_pos[eq].copy()
            J = d.efc_J.reshape(d.nefc, mm.nv)[eq]
            rn = float(np.abs(r).max())
            if it == 0:
                r0 = rn
            if rn <= ASSEMBLY_TOL:
                break
            dq = -np.linalg.lstsq(J, r, rcond=1e-12)[0]
            mujoco.mj_integratePos(mm, d.qpos, dq, 1.0)
        else:
            raise ModelError(
                f"{source}: the loop closures cannot be assembled at the reference (residual "
                f"{rn:.3g} m after 60 Gauss-Newton steps): check the keyframe and the equalities"
            )
    finally:
        mm.opt.disableflags, mm.opt.jacobian = saved[0], saved[1]
        d.eq_active[:] = saved[2]
    if rn > ASSEMBLY_TOL:
        raise ModelError(f"{source}: the loop closures do not close (residual {rn:.3g} m)")
    return r0, rn


# --------------------------------------------------------------------------------------------
# the translation
# --------------------------------------------------------------------------------------------
def import_mjcf(
    path_or_text,
    *,
    key: str | int | None = None,
    fix_base: bool = False,
    actuate: tuple[str, ...] = (),
    drop_couplings: bool = False,
    universal_hinges: tuple[str, ...] = (),
    spin_balls: tuple[str, ...] = (),
    meshes: str = "auto",
    friction: dict | str | Path | None = None,
    check: bool = True,
    pkmdyn_extras: bool = True,
    source: str | None = None,
) -> MjcfImport:
    """Translate an MJCF file into pkmdyn model-file data (layout in the module docstring).

    Parameters
    ----------
    path_or_text : str or Path
        An ``.xml`` file, or the XML text itself (starting with ``<``).
    key : str or int, optional
        The keyframe (name or index) giving the reference configuration (default: the first
        keyframe, else ``qpos0``).
    fix_base : bool
        Weld a free root body that closes no loop (a floating base) to the world at its
        reference pose; otherwise such a file is refused.
    actuate : tuple of str
        Extra hinges or slides to make actuated joints (zero-torque actuators where the file
        has fewer actuators than degrees of freedom).
    drop_couplings : bool
        Leave out ``joint`` equality constraints (listed in the warnings) instead of refusing.
    universal_hinges : tuple of str
        Hinges of a planar loop closed by a ``connect`` to make universal joints, releasing the
        redundant out-of-plane closure direction: the second axis is perpendicular to the hinge
        axis and to the line from the hinge to the connect on its child body (listed in the
        warnings; the hinge then transmits no moment about that axis).
    spin_balls : tuple of str
        Ball joints of a rod closed by a ``connect`` (a spherical-spherical rod, whose spin
        about the line through its two centres is a free coordinate): each becomes a universal
        joint (axes perpendicular to that line) to a massless cross and a revolute ``<ball>_spin``
        about the line, a zero-torque actuated joint — the same kinematics, with the spin as a
        coordinate.
    meshes : {"auto", "keep", "drop"}
        Mesh geoms whose files are absent (``"auto"``), every mesh geom (``"drop"``) or none
        (``"keep"``) are removed before MuJoCo compiles the file (:func:`compile_mjcf`; listed
        in the warnings); refused when a moving body would take its mass from such a mesh.
    friction : dict, str or Path, optional
        A friction overlay (:func:`apply_friction_overlay`).
    pkmdyn_extras : bool
        Use the ``<custom>`` text ``pkmdyn`` of pkmdyn's own export (refs, limits, friction,
        names MJCF cannot hold) when present.
    check : bool
        Refuse (one ModelError) a machine whose degrees of freedom differ from its actuators or
        whose loop closures are redundant, naming what is missing.
    source : str, optional
        Name for messages (default: the path).

    Returns
    -------
    MjcfImport

    Raises
    ------
    ModelError
        One line naming the file, and the element and its line where there is one.
    """
    mujoco = _mujoco()
    path, text, source = _source(path_or_text, source)
    lines = _Lines(text, source)
    mm, removed = _compile(path, text, source, meshes, fix_base)
    d = mujoco.MjData(mm)
    out = MjcfImport({}, source=source)
    notes, warns = out.notes, out.warnings
    OBJ = mujoco.mjtObj
    nbody = mm.nbody

    def bname(b):
        return "world" if b == 0 else _name(mm, OBJ.mjOBJ_BODY, b, f"body{b}")

    def where_body(b):
        return f"body '{bname(b)}' ({_Lines.at(lines.body, b - 1)})"

    def jname(j):
        return _name(mm, OBJ.mjOBJ_JOINT, j, f"joint{j}")

    # ---- reference configuration -----------------------------------------------------------
    if mm.nkey:
        if key is None:
            kid = 0
        elif isinstance(key, int) or str(key).isdigit():
            kid = int(key)
        else:
            kid = mujoco.mj_name2id(mm, OBJ.mjOBJ_KEY, str(key))
        if not 0 <= kid < mm.nkey:
            raise ModelError(f"{source}: no keyframe '{key}' ({mm.nkey} in the file)")
        mujoco.mj_resetDataKeyframe(mm, d, kid)
        kname = _name(mm, OBJ.mjOBJ_KEY, kid, str(kid))
        ref_what = f"keyframe '{kname}'"
    else:
        if key is not None:
            raise ModelError(f"{source}: no keyframe '{key}' (the file has none)")
        mujoco.mj_resetData(mm, d)
        ref_what = "qpos0 (no keyframe)"

    # ---- equalities: which are loop closures ---------------------------------------------------
    closures: list[int] = []
    for e in range(mm.neq):
        tag, ln = lines.equality[e] if e < len(lines.equality) else ("?", "?")
        ename = _name(mm, OBJ.mjOBJ_EQUALITY, e, f"{tag}{e}")
        typ = mm.eq_type[e]
        if not mm.eq_active0[e]:
            warns.append(f"equality '{ename}' (line {ln}) is inactive in the file: left out")
            continue
        if typ in (_E_CONNECT, _E_WELD):
            closures.append(e)
        elif typ == _E_JOINT and drop_couplings:
            warns.append(
                f"joint equality '{ename}' (line {ln}) couples two joints: left out "
                "(drop_couplings); the imported machine has that coordinate free"
            )
        else:
            kind = {_E_JOINT: "joint coupling"}.get(typ, tag)
            raise ModelError(
                f"{source}: equality '{ename}' ({tag}, line {ln}): a {kind} has no pkmdyn form "
                "(only connect and weld close loops)"
                + ("; leave it out with --drop-couplings" if typ == _E_JOINT else "")
            )

    # ---- bodies: ground, free bodies, moving bodies --------------------------------------------
    jtype = mm.jnt_type
    body_joints = {
        b: list(range(mm.body_jntadr[b], mm.body_jntadr[b] + mm.body_jntnum[b]))
        for b in range(nbody)
    }
    on_closure: set[int] = set()
    for e in closures:
        for ob in _eq_bodies(mm, e):
            on_closure.add(ob)
    ground = {0}
    free_body: set[int] = set()
    fixed_free: list[int] = []
    for b in range(1, nbody):
        js = body_joints[b]
        if any(jtype[j] == _J_FREE for j in js):
            if mm.body_parentid[b] != 0:
                raise ModelError(f"{source}: {where_body(b)}: a free joint below the world body")
            if b in on_closure:
                free_body.add(b)
            elif fix_base:
                fixed_free.append(b)
            else:
                raise ModelError(
                    f"{source}: {where_body(b)} has a free joint and closes no loop (a floating "
                    "base): pkmdyn models machines on a fixed base; use --fix-base to weld it "
                    "to the world at its reference pose"
                )
    for b in range(1, nbody):
        par = mm.body_parentid[b]
        if par in ground and (b in fixed_free or (not body_joints[b] and b not in free_body)):
            ground.add(b)
        if mm.body_mocapid[b] >= 0:
            ground.add(b)
    # reference: the keyframe (free joints of fixed bases at their key pose), assembled
    if fixed_free:
        notes.append(
            "fixed base: free "
            + ", ".join(f"'{bname(b)}'" for b in fixed_free)
            + f" welded to the world at the {ref_what} pose (part of the ground 'base')"
        )
    r0, rn = _assemble(mm, d, closures, source)
    mujoco.mj_kinematics(mm, d)
    mujoco.mj_comPos(mm, d)
    xpos, xmat = d.xpos.copy(), d.xmat.reshape(-1, 3, 3).copy()
    qpos = d.qpos.copy()
    out.qpos = qpos.copy()
    notes.append(
        f"reference configuration: {ref_what}"
        + (
            f", assembled onto the loop closures (residual {r0:.2g} -> {rn:.2g} m)"
            if closures
            else ""
        )
    )

    # universal crosses: a massless body with one hinge whose single child has one hinge
    cross: dict[int, int] = {}  # child body -> intermediate body
    for b in range(1, nbody):
        if b in ground or b in free_body:
            continue
        kids = [c for c in range(1, nbody) if mm.body_parentid[c] == b]
        js = body_joints[b]
        if (
            mm.body_mass[b] <= MASSLESS
            and len(js) == 1
            and jtype[js[0]] == _J_HINGE
            and len(kids) == 1
            and b not in on_closure
            and len(body_joints[kids[0]]) == 1
            and jtype[body_joints[kids[0]][0]] == _J_HINGE
            and not any(mm.site_bodyid == b)
        ):
            ja, jb = js[0], body_joints[kids[0]][0]
            if (
                np.linalg.norm(d.xanchor[ja] - d.xanchor[jb]) < 1e-9
                and abs(d.xaxis[ja] @ d.xaxis[jb]) < _PERP
            ):
                cross[kids[0]] = b
    dropped = set(cross.values())

    used: dict[str, dict[str, int]] = {"body": {}, "joint": {}}

    def unique(n: str, kind: str = "joint") -> str:
        """A name not yet used by a body (kind "body") or a joint (pkmdyn keeps two sets)."""
        base = "base_body" if n == "base" and kind == "body" else n
        k = used[kind].get(base, 0)
        used[kind][base] = k + 1
        return base if k == 0 else f"{base}_{k}"

    names: dict[int, str] = {0: "base"}
    for b in sorted(ground):
        names[b] = "base"
    for b in range(1, nbody):
        if b not in ground and b not in dropped:
            names[b] = unique(bname(b), "body")
            if names[b] != bname(b):
                notes.append(f"body '{bname(b)}' is '{names[b]}' (the name 'base' is the ground)")
    grounded_mass = [bname(b) for b in ground if b and mm.body_mass[b] > 0]
    if grounded_mass:
        warns.append(
            "bodies fixed to the world are part of the ground 'base' (their mass does not "
            "move): " + ", ".join(grounded_mass)
        )

    def frame(b):
        """(R, r) of MuJoCo body b at the reference, base frame (a ground body: identity)."""
        if b in ground:
            return np.eye(3), np.zeros(3)
        return xmat[b], xpos[b]

    def in_frame(b, point):
        R, r = frame(b)
        return R.T @ (point - r)

    def owner(b):
        """The pkmdyn body carrying MuJoCo body b (ground bodies -> base)."""
        return "base" if b in ground else names[b]

    # ---- bodies ------------------------------------------------------------------------------
    bodies = []
    massless = []
    for b in range(1, nbody):
        if b in ground or b in dropped:
            continue
        mass = float(mm.body_mass[b])
        Ri = _quat_R(mm.body_iquat[b])
        inertia = Ri @ np.diag(mm.body_inertia[b]) @ Ri.T
        inertia = 0.5 * (inertia + inertia.T)
        com = mm.body_ipos[b].copy()
        if lines.pkmdyn_export:
            if mass == _EXPORT_MASSLESS[0] and np.allclose(
                mm.body_inertia[b], _EXPORT_MASSLESS[1], rtol=1e-12, atol=0
            ):
                mass, inertia, com = 0.0, np.zeros((3, 3)), np.zeros(3)
                massless.append(names[b])
            else:
                ev = np.sort(mm.body_inertia[b])
                if abs(ev[0] + ev[1] - ev[2] - _EXPORT_PAD) < 1e-6 * _EXPORT_PAD:
                    inertia = inertia - _EXPORT_PAD * np.eye(3)
                    massless.append(f"{names[b]} (planar pad removed)")
        R, r = frame(b)
        bodies.append(
            {
                "name": names[b],
                "frame": f"MuJoCo body '{bname(b)}'",
                "reference": {"position": _clean(r), "rotation": [_clean(row) for row in R]},
                "mass": mass,
                "com": _clean(com),
                "inertia": [_clean(row, 1e-20) for row in inertia],
            }
        )
    if massless:
        notes.append(
            "pkmdyn export recognised: massless markers (1e-6 kg) and planar pads undone on "
            + ", ".join(massless)
        )
    if cross:
        for c, b in cross.items():
            notes.append(
                f"universal joint: hinges '{jname(body_joints[b][0])}' and "
                f"'{jname(body_joints[c][0])}' cross at right angles through the massless body "
                f"'{bname(b)}' ({mm.body_mass[b]:.3g} kg, dropped)"
            )

    # ---- tree joints -----------------------------------------------------------------------------
    joints: list[dict] = []
    joint_of_mj: dict[int, tuple[str, int]] = {}  # MuJoCo joint -> (pkmdyn joint, axis)
    shifts: list[str] = []
    damping: dict[str, list[float]] = {}
    extras: dict[str, list[str]] = {}

    def note_extra(what, j):
        extras.setdefault(what, []).append(jname(j))

    def per_joint_extras(j):
        if mm.dof_frictionloss[mm.jnt_dofadr[j]] > 0:
            note_extra(
                f"frictionloss (constant friction, pkmdyn's laws are load dependent; value "
                f"{mm.dof_frictionloss[mm.jnt_dofadr[j]]:.6g})",
                j,
            )
        if mm.jnt_stiffness[j] > 0:
            note_extra("joint springs (stiffness)", j)
        if mm.dof_armature[mm.jnt_dofadr[j]] > 0:
            note_extra("armature (rotor inertia)", j)

    relieved: list[tuple[int, np.ndarray, np.ndarray]] = []  # (body, centre, 2nd axis)
    spins: list[str] = []
    done_relief: set[str] = set()

    def cut_point(b, what):
        """World point [m] at the reference of the one connect on MuJoCo body b."""
        pts = []
        for e in closures:
            if mm.eq_type[e] == _E_CONNECT:
                b1, b2 = _eq_bodies(mm, e)
                p1, p2 = _eq_points(mm, d, e)
                pts += [p1] if b1 == b else [p2] if b2 == b else []
        if len(pts) != 1:
            raise ModelError(
                f"{source}: {what}: its child {where_body(b)} must carry exactly one connect "
                f"(it carries {len(pts)})"
            )
        return pts[0]

    def hinge_coord(j, owner_name, axis_no):
        """(ref [rad], angle_max_deg or None) of MuJoCo hinge j."""
        val = float(qpos[mm.jnt_qposadr[j]])
        if mm.jnt_limited[j]:
            lo, hi = (float(x) for x in mm.jnt_range[j])
            c = -(lo + hi) / 2.0
            half = (hi - lo) / 2.0
            if c != 0.0:
                shifts.append(
                    f"{owner_name}{'' if axis_no == 0 else f'[{axis_no}]'} = "
                    f"qpos('{jname(j)}') {'+' if c >= 0 else '-'} {abs(c):.6g} rad"
                )
            if math.degrees(half) > 180.0:
                warns.append(f"joint '{jname(j)}': range wider than ±180° not kept as a limit")
                return val + c, None
            return val + c, math.degrees(half)
        return val, None

    for b in range(1, nbody):
        if b in ground or b in dropped or b in free_body:
            continue
        js = list(body_joints[b])
        pb = mm.body_parentid[b]
        if b in cross:
            js = body_joints[cross[b]] + js
            pb = mm.body_parentid[cross[b]]
        parent = owner(pb)
        child = names[b]
        Rp, rp = frame(pb)
        Rc, rc = frame(b)
        types = [jtype[j] for j in js]
        ln = _Lines.at(lines.body, b - 1)
        for j in js:
            per_joint_extras(j)
        if not js:
            jn = f"{child}_weld"
            joints.append(
                {
                    "name": jn,
                    "type": "weld",
                    "parent": parent,
                    "child": child,
                    "centre_parent": _clean(in_frame(pb, rc)),
                    "centre_child": [0.0, 0.0, 0.0],
                }
            )
            continue
        if len(js) == 1 and types[0] in (_J_HINGE, _J_SLIDE, _J_BALL):
            j = js[0]
            jn = unique(jname(j))
            anchor = d.xanchor[j]
            rec = {
                "name": jn,
                "parent": parent,
                "child": child,
                "centre_parent": _clean(in_frame(pb, anchor)),
            }
            axis_no = 0
            if types[0] == _J_HINGE and jname(j) in universal_hinges:
                ref, amax = hinge_coord(j, jn, 0)
                e1 = d.xaxis[j] / np.linalg.norm(d.xaxis[j])
                arm = cut_point(b, f"universal_hinges '{jname(j)}'") - anchor
                e2 = np.cross(e1, arm)
                if np.linalg.norm(e2) <= 1e-9 * max(np.linalg.norm(arm), 1e-3):
                    raise ModelError(
                        f"{source}: universal_hinges '{jname(j)}': the connect on its child "
                        f"{where_body(b)} lies on the hinge axis (no out-of-plane lever)"
                    )
                e2 = e2 / np.linalg.norm(e2)
                rec.update(
                    type="universal",
                    centre_child=_clean(mm.jnt_pos[j]),
                    axis1=_clean(Rp.T @ e1),
                    axis2=_clean(Rc.T @ e2),
                    ref=[ref, 0.0],
                )
                if amax is not None:
                    rec["limits"] = {"angle_max_deg": amax}
                axis_no = 1
                relieved.append((b, anchor.copy(), e2))
                done_relief.add(jname(j))
                warns.append(
                    f"hinge '{jname(j)}' made a universal joint (universal_hinges): its second "
                    f"axis {_fmt(e2)} (base frame, at the reference) is normal to the hinge axis "
                    "and to the line to the connect on its child, releasing the loop's redundant "
                    "out-of-plane closure direction; the joint transmits no moment about that "
                    "axis, and the out-of-plane force at the connect is determined (zero under "
                    "in-plane loads)"
                )
            elif types[0] == _J_HINGE:
                ref, amax = hinge_coord(j, jn, 0)
                rec.update(
                    type="revolute",
                    centre_child=_clean(mm.jnt_pos[j]),
                    axis=_clean(Rp.T @ d.xaxis[j]),
                    ref=ref,
                )
                if amax is not None:
                    rec["limits"] = {"angle_max_deg": amax}
            elif types[0] == _J_BALL and jname(j) in spin_balls:
                if mm.jnt_limited[j]:
                    raise ModelError(
                        f"{source}: spin_balls '{jname(j)}': a ball with a range cannot be "
                        "split (its cone has no universal-joint form)"
                    )
                line = cut_point(b, f"spin_balls '{jname(j)}'") - anchor
                if np.linalg.norm(line) < 1e-9:
                    raise ModelError(
                        f"{source}: spin_balls '{jname(j)}': the connect on its child "
                        f"{where_body(b)} is at the ball's centre (no spin axis)"
                    )
                line = line / np.linalg.norm(line)
                k = int(np.argmin(np.abs(Rp.T @ line)))  # the parent axis most normal to it
                a1 = Rp[:, k] - (Rp[:, k] @ line) * line
                a1 = a1 / np.linalg.norm(a1)
                a2 = np.cross(line, a1)
                cname = unique(f"{child}_cross", "body")
                bodies.append(
                    {
                        "name": cname,
                        "frame": f"massless cross of ball '{jname(j)}' (not a MuJoCo body)",
                        "reference": {
                            "position": _clean(anchor),
                            "rotation": [_clean(row) for row in Rc],
                        },
                        "mass": 0.0,
                        "com": [0.0, 0.0, 0.0],
                        "inertia": [[0.0] * 3 for _ in range(3)],
                    }
                )
                rec.update(
                    type="universal",
                    child=cname,
                    centre_child=[0.0, 0.0, 0.0],
                    axis1=_clean(Rp.T @ a1),
                    axis2=_clean(Rc.T @ a2),
                    ref=[0.0, 0.0],
                )
                spin = unique(f"{jn}_spin")
                joints.append(rec)
                joints.append(
                    {
                        "name": spin,
                        "type": "revolute",
                        "parent": cname,
                        "child": child,
                        "centre_parent": [0.0, 0.0, 0.0],
                        "centre_child": _clean(mm.jnt_pos[j]),
                        "axis": _clean(Rc.T @ line),
                        "ref": 0.0,
                    }
                )
                joint_of_mj[j] = (jn, 1)
                spins.append(spin)
                done_relief.add(jname(j))
                notes.append(
                    f"ball '{jname(j)}' (spin_balls): a universal joint '{jn}' to the massless "
                    f"body '{cname}' and a revolute '{spin}' about the line to the connect on "
                    f"'{bname(b)}' (base frame {_fmt(line)}): the same motion, its spin a "
                    "zero-torque actuated coordinate"
                )
                dmp = mm.dof_damping[mm.jnt_dofadr[j]]
                if dmp > 0:
                    damping[jn] = [float(dmp)]
                    damping[spin] = [float(dmp)]
                continue
            elif types[0] == _J_SLIDE:
                axis = Rp.T @ d.xaxis[j]
                axis = axis / np.linalg.norm(axis)
                s0 = float((Rp.T @ (rc - rp)) @ axis)
                val = float(qpos[mm.jnt_qposadr[j]])
                c = s0 - val
                rec.update(type="prismatic", axis=_clean(axis))
                if mm.jnt_limited[j]:
                    lo, hi = (float(x) for x in mm.jnt_range[j])
                    if lo + c < 0.0:
                        c = -lo
                        notes.append(
                            f"prismatic '{jn}': stroke = qpos + {c:.6g} m (stroke_min 0 at the "
                            "range's lower end)"
                        )
                    rec["limits"] = {"stroke_min": lo + c, "stroke_max": hi + c}
                rec["ref"] = val + c
            else:
                rec.update(type="spherical", centre_child=_clean(mm.jnt_pos[j]))
                if mm.jnt_limited[j]:
                    rec["limits"] = {"angle_max_deg": math.degrees(float(mm.jnt_range[j][1]))}
                    qb = qpos[mm.jnt_qposadr[j] : mm.jnt_qposadr[j] + 4]
                    if np.abs(np.abs(qb[0]) - 1.0) > 1e-12:
                        warns.append(
                            f"ball '{jname(j)}': its range is measured from qpos0 in MuJoCo, "
                            "pkmdyn measures it from the reference"
                        )
            joints.append(rec)
            joint_of_mj[j] = (jn, axis_no)
            dmp = mm.dof_damping[mm.jnt_dofadr[j]]
            if dmp > 0:
                damping[jn] = [float(dmp)]
            continue
        if len(js) == 2 and types == [_J_HINGE, _J_HINGE]:
            ja, jb = js
            if (
                np.linalg.norm(d.xanchor[ja] - d.xanchor[jb]) < 1e-9
                and abs(d.xaxis[ja] @ d.xaxis[jb]) < _PERP
            ):
                jn = jname(ja)
                if jn.endswith("_a") and jname(jb) == jn[:-2] + "_b":
                    jn = jn[:-2]
                elif b not in cross:
                    jn = f"{jn}+{jname(jb)}"
                jn = unique(jn)
                ra, ma = hinge_coord(ja, jn, 1)
                rb, mb = hinge_coord(jb, jn, 2)
                rec = {
                    "name": jn,
                    "type": "universal",
                    "parent": parent,
                    "child": child,
                    "centre_parent": _clean(in_frame(pb, d.xanchor[jb])),
                    "centre_child": _clean(mm.jnt_pos[jb]),
                    "axis1": _clean(Rp.T @ d.xaxis[ja]),
                    "axis2": _clean(Rc.T @ d.xaxis[jb]),
                    "ref": [ra, rb],
                }
                lims = [m for m in (ma, mb) if m is not None]
                if lims:
                    rec["limits"] = {"angle_max_deg": min(lims)}
                    if len(lims) == 1 or abs(ma - mb) > 1e-12:
                        warns.append(
                            f"universal '{jn}': pkmdyn has one angle limit for both axes; kept "
                            f"the smaller half-range {min(lims):.6g}° (MuJoCo: "
                            f"'{jname(ja)}' {ma}, '{jname(jb)}' {mb})"
                        )
                joints.append(rec)
                joint_of_mj[ja] = (jn, 1)
                joint_of_mj[jb] = (jn, 2)
                if b not in cross:
                    notes.append(
                        f"universal joint '{jn}': hinges '{jname(ja)}' and '{jname(jb)}' of body "
                        f"'{bname(b)}' cross at right angles"
                    )
                dm = [float(mm.dof_damping[mm.jnt_dofadr[x]]) for x in (ja, jb)]
                if max(dm) > 0:
                    damping[jn] = dm
                continue
        kinds = ", ".join(
            {_J_HINGE: "hinge", _J_SLIDE: "slide", _J_BALL: "ball", _J_FREE: "free"}[t]
            for t in types
        )
        raise ModelError(
            f"{source}: {where_body(b)}: joints ({kinds}) have no pkmdyn form (one hinge, slide "
            "or ball, or two hinges crossing at right angles)"
        )
    for opt, names_, kind in (
        ("universal_hinges", universal_hinges, _J_HINGE),
        ("spin_balls", spin_balls, _J_BALL),
    ):
        for n in names_:
            if n not in done_relief:
                known = [jname(j) for j in joint_of_mj if jtype[j] == kind]
                raise ModelError(
                    f"{source}: {opt} '{n}': not a {'hinge' if kind == _J_HINGE else 'ball'} "
                    f"joint of the import (those are: {', '.join(known) or 'none'})"
                )
    if shifts:
        notes.append(
            "hinge coordinates measured from the middle of their range (pkmdyn's limit is "
            "|value| <= angle_max): " + "; ".join(shifts)
        )

    # ---- loop closures ---------------------------------------------------------------------------
    pair_connects: dict[tuple[int, int], list[int]] = {}
    for e in closures:
        if mm.eq_type[e] == _E_CONNECT:
            b1, b2 = _eq_bodies(mm, e)
            pair_connects.setdefault((min(b1, b2), max(b1, b2)), []).append(e)
    done: set[int] = set()
    for e in closures:
        if e in done:
            continue
        tag, ln = lines.equality[e] if e < len(lines.equality) else ("?", "?")
        ename = unique(_name(mm, OBJ.mjOBJ_EQUALITY, e, f"{tag}{e}"))
        b1, b2 = _eq_bodies(mm, e)
        p1, p2 = _eq_points(mm, d, e)  # world points on body1, body2 at the reference
        if owner(b1) == owner(b2):
            raise ModelError(
                f"{source}: equality '{ename}' ({tag}, line {ln}) joins '{bname(b1)}' to itself"
            )
        swap = owner(b2) == "base" or (b1 in free_body and b2 not in free_body)
        if swap:
            b1, b2, p1, p2 = b2, b1, p2, p1
            notes.append(
                f"'{ename}': body1 and body2 swapped (its reaction is reported on '{owner(b2)}')"
            )
        rec = {"name": ename, "parent": owner(b1), "child": owner(b2)}
        if mm.eq_type[e] == _E_WELD:
            rec.update(
                type="weld",
                centre_parent=_clean(in_frame(b1, p1)),
                centre_child=_clean(in_frame(b2, p2)),
            )
            joints.append(rec)
            done.add(e)
            continue
        group = pair_connects[(min(b1, b2), max(b1, b2))]
        if len(group) == 2 and e == group[0]:
            e2 = group[1]
            q1, q2 = _eq_points(mm, d, e2)
            if _eq_bodies(mm, e2)[0] != b1:
                q1, q2 = q2, q1
            line = q1 - p1
            if np.linalg.norm(line) > 1e-9:
                e2name = _name(mm, OBJ.mjOBJ_EQUALITY, e2, f"connect{e2}")
                mid = 0.5 * (p1 + q1)
                Rp1, _ = frame(b1)
                rec.update(
                    name=unique(f"{ename}+{e2name}"),
                    type="revolute",
                    centre_parent=_clean(in_frame(b1, mid)),
                    centre_child=_clean(in_frame(b2, mid)),
                    axis=_clean(Rp1.T @ (line / np.linalg.norm(line))),
                )
                notes.append(
                    f"connects '{ename}' and '{e2name}' join '{owner(b1)}' and '{owner(b2)}' "
                    "along one line: a revolute joint about it (as a cut joint it makes 1 "
                    "constraint direction redundant: see 'pkmdyn model check')"
                )
                joints.append(rec)
                done.update((e, e2))
                continue
        rec.update(
            type="spherical",
            centre_parent=_clean(in_frame(b1, p1)),
            centre_child=_clean(in_frame(b2, p2)),
        )
        joints.append(rec)
        done.add(e)
    for b in sorted(free_body):
        notes.append(
            f"free body '{bname(b)}' closed by equality constraints: no tree joint of its own; "
            "pkmdyn keeps one of its closures as its tree joint (spherical for a connect)"
        )

    # ---- actuators ----------------------------------------------------------------------------
    act_order: list[str] = []
    act_info: list[str] = []
    motor_max: dict[str, float] = {}
    unsupported_act = []
    for a in range(mm.nu):
        tag, ln = lines.actuator[a] if a < len(lines.actuator) else ("actuator", "?")
        an = _name(mm, OBJ.mjOBJ_ACTUATOR, a, f"{tag}{a}")
        if int(mm.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT):
            trn = {
                int(mujoco.mjtTrn.mjTRN_TENDON): "tendon",
                int(mujoco.mjtTrn.mjTRN_SITE): "site",
                int(mujoco.mjtTrn.mjTRN_BODY): "body",
            }.get(int(mm.actuator_trntype[a]), "non-joint transmission")
            unsupported_act.append(f"actuator '{an}' ({tag}, line {ln}) acts on a {trn}")
            continue
        j = int(mm.actuator_trnid[a, 0])
        if j not in joint_of_mj:
            raise ModelError(
                f"{source}: actuator '{an}' ({tag}, line {ln}): its joint "
                f"'{jname(j)}' is not a tree joint of the import"
            )
        pj, ax = joint_of_mj[j]
        if ax:
            raise ModelError(
                f"{source}: actuator '{an}' ({tag}, line {ln}) drives hinge '{jname(j)}' of the "
                f"universal joint '{pj}': pkmdyn actuates only revolute and prismatic joints"
            )
        rec = next(r for r in joints if r["name"] == pj)
        if rec["type"] not in ("revolute", "prismatic"):
            raise ModelError(
                f"{source}: actuator '{an}' ({tag}, line {ln}) drives a "
                f"{rec['type']} joint '{pj}': pkmdyn actuates only revolute and "
                "prismatic joints"
            )
        gear = float(mm.actuator_gear[a, 0])
        if pj in act_order:
            act_info.append(f"'{an}' also drives '{pj}' (one actuated joint: the forces add)")
            continue
        act_order.append(pj)
        dyn = {0: "", 1: ", integrator dynamics", 2: ", filter dynamics"}.get(
            int(mm.actuator_dyntype[a]), ", activation dynamics"
        )
        servo = (
            " (a servo: pkmdyn computes the joint force it must give)"
            if (mm.actuator_biastype[a] != 0)
            else ""
        )
        act_info.append(f"'{an}' ({tag}) -> {pj}, gear {gear:g}{dyn}{servo}")
        if tag == "motor" and rec["type"] == "revolute" and mm.actuator_ctrllimited[a]:
            motor_max[pj] = abs(gear) * float(np.abs(mm.actuator_ctrlrange[a]).max())
    for n in actuate:
        rec = next((r for r in joints if r["name"] == n), None)
        if rec is None or rec["type"] not in ("revolute", "prismatic"):
            known = ", ".join(r["name"] for r in joints if r["type"] in ("revolute", "prismatic"))
            raise ModelError(
                f"{source}: --actuate '{n}': not a revolute or prismatic tree joint of the "
                f"import (those are: {known or 'none'})"
            )
        if n not in act_order:
            act_order.append(n)
            act_info.append(f"{n}: zero-torque actuator added (--actuate)")
    for n in spins:
        if n not in act_order:
            act_order.append(n)
            act_info.append(f"{n}: zero-torque actuator (a ball's spin, spin_balls)")
    if act_info:
        notes.append("actuators: " + "; ".join(act_info))
    for n, v in motor_max.items():
        rec = next(r for r in joints if r["name"] == n)
        rec["motor"] = {"torque_max_Nm": v}
    for r in joints:
        if r["name"] in act_order:
            r["actuated"] = True
    # joint order: actuated joints first in actuator order (the order of tau), then the rest
    joints.sort(key=lambda r: act_order.index(r["name"]) if r["name"] in act_order else 10**6)

    # ---- friction from damping -----------------------------------------------------------------
    for r in joints:
        if r["name"] in damping:
            dm = damping[r["name"]]
            if len(set(dm)) > 1:
                warns.append(
                    f"universal '{r['name']}': different damping on its hinges {dm}; the mean "
                    "is kept (one viscous coefficient per joint)"
                )
            r["_damping"] = float(np.mean(dm))
    if damping:
        notes.append(
            "damping d -> viscous friction mu_v = d [N·s/m] (slides) or d / r² (hinges and balls, "
            "r the friction radius: 1 m unless a friction overlay gives one)"
        )

    # ---- what is not expressible -----------------------------------------------------------------
    if removed.meshes:
        warns.append(
            f"meshes removed before MuJoCo compiled the file ({removed.reason}): "
            f"{removed.geoms} mesh geoms ({', '.join(sorted(set(removed.meshes)))}); they are "
            "shapes for drawing and contacts, and no moving body took its mass from them"
        )
    if removed.mass_bodies:
        warns.append(
            "bodies fixed to the world whose MuJoCo mass came from a removed mesh (it does not "
            "move): " + ", ".join(b[0] for b in removed.mass_bodies)
        )
    if removed.textures:
        warns.append(
            "textures removed (files absent; drawing only): " + ", ".join(removed.textures)
        )
    for what, js in extras.items():
        warns.append(f"{what}: {', '.join(js)}")
    if unsupported_act:
        warns.append("actuators without a joint transmission: " + "; ".join(unsupported_act))
    if mm.ntendon:
        warns.append(
            f"tendons ({mm.ntendon}): "
            + ", ".join(_name(mm, OBJ.mjOBJ_TENDON, t, f"tendon{t}") for t in range(mm.ntendon))
        )
    coll = [g for g in range(mm.ngeom) if mm.geom_contype[g] or mm.geom_conaffinity[g]]
    if coll:
        warns.append(
            f"contacts: {len(coll)} collision geoms (contacts are not modelled; geom masses are "
            "in the bodies' mass properties as MuJoCo computes them)"
        )
    if mm.nsite:
        warns.append(f"sites: {mm.nsite} (only those of connect/weld constraints are used)")
    if mm.nsensor:
        warns.append(f"sensors: {mm.nsensor}")
    if mm.jnt_limited.any() and any(mm.jnt_margin > 0):
        warns.append("joint limit margins")
    if closures:
        warns.append("equality softness (solref/solimp): the loop closures are rigid in pkmdyn")

    # ---- the model file -------------------------------------------------------------------
    model_name = _model_name(mm, source)
    load_body = "platform" if any(b["name"] == "platform" for b in bodies) else bodies[-1]["name"]
    coords = [{"name": n, "joint": n} for n in act_order]
    data: dict = {
        "name": model_name,
        "description": f"imported from MJCF {Path(source).name} ({ref_what})",
        "gravity": _clean(mm.opt.gravity),
        "notes": list(notes),
        "bodies": bodies,
        "joints": joints,
        "load": {"body": load_body},
    }
    extras = _pkmdyn_extras(mm) if pkmdyn_extras else None
    if extras is not None:
        _apply_extras(data, extras)
        notes.append(
            "pkmdyn export: its <custom> text 'pkmdyn' restores what MJCF cannot hold (joint "
            "coordinates at the reference, every limit, friction laws, tree weld names, the load)"
        )
    if coords:
        data["kinematics"] = {"coordinates": coords}
        centre, amp = [], []
        for n in act_order:
            r = next(x for x in joints if x["name"] == n)
            a = SINE_AMPLITUDE[r["type"]]
            lim = r.get("limits", {})
            if "angle_max_deg" in lim:
                room = math.radians(lim["angle_max_deg"]) - abs(r["ref"])
                a = min(a, 0.25 * room)
            if "stroke_min" in lim:
                room = min(r["ref"] - lim["stroke_min"], lim["stroke_max"] - r["ref"])
                a = min(a, 0.25 * room)
            centre.append(float(r["ref"]))
            amp.append(max(float(a), 0.0))
        data["paths"] = [
            {
                "name": "sine",
                "kind": "sine",
                "centre": centre,
                "amplitude": amp,
                "frequency": 1.0,
                "phase_deg": [360.0 * i / len(centre) for i in range(len(centre))],
                "duration": 2.0,
                "ramp": 0.5,
            }
        ]
        data["defaults"] = {"trajectory": "sine"}
        notes.append(
            "coordinates: the actuated joints' (" + ", ".join(act_order) + "); default path "
            "'sine': 1 Hz about the reference, amplitude "
            + ", ".join(f"{a:.3g}" for a in amp)
            + " (rad or m), 2 s with 0.5 s ramps (written by the importer)"
        )
    data["notes"] = list(notes)
    out.data = data
    apply_friction_overlay(out, friction)
    if check:
        _check_determinate(
            mm,
            d,
            out,
            closures,
            free_body,
            fixed_free,
            act_order,
            joints,
            unsupported_act,
            source,
            relieved,
        )
    return out


def _pkmdyn_extras(mm):
    """The JSON of the ``<custom><text name="pkmdyn">`` element of pkmdyn's export, or None."""
    mujoco = _mujoco()
    t = mujoco.mj_name2id(mm, mujoco.mjtObj.mjOBJ_TEXT, "pkmdyn")
    if t < 0:
        return None
    a, n = mm.text_adr[t], mm.text_size[t]
    raw = bytes(mm.text_data[a : a + n]).split(b"\0")[0].decode()
    try:
        return json.loads(raw)
    except ValueError:
        return None


def _apply_extras(data: dict, extras: dict) -> None:
    ex = extras.get("joints", {})
    welds = {v["tree_weld_child"]: k for k, v in ex.items() if "tree_weld_child" in v}
    for r in data["joints"]:
        if r["type"] == "weld" and r["name"] == f"{r['child']}_weld" and r["child"] in welds:
            r["name"] = welds[r["child"]]
        e = ex.get(r["name"])
        if e is None:
            continue
        if "ref" in e and "ref" in r:
            r["ref"] = e["ref"][0] if r["type"] in ("revolute", "prismatic") else e["ref"]
        r.pop("limits", None)
        if e.get("limits"):
            r["limits"] = dict(e["limits"])
        if "friction" in e:
            r["friction"] = dict(e["friction"])
            r.pop("_damping", None)
    if "load" in extras and any(b["name"] == extras["load"]["body"] for b in data["bodies"]):
        data["load"] = dict(extras["load"])


def _fmt(v) -> str:
    return "(" + ", ".join(f"{x:.6g}" for x in np.where(np.abs(v) < 1e-12, 0.0, v)) + ")"


def _model_name(mm, source: str) -> str:
    n = mm.names[: mm.names.index(b"\0")].decode() if mm.names else ""
    return n or Path(source).stem


def _eq_bodies(mm, e) -> tuple[int, int]:
    if mm.eq_objtype[e] == _O_SITE:
        return int(mm.site_bodyid[mm.eq_obj1id[e]]), int(mm.site_bodyid[mm.eq_obj2id[e]])
    return int(mm.eq_obj1id[e]), int(mm.eq_obj2id[e])


def _eq_points(mm, d, e) -> tuple[np.ndarray, np.ndarray]:
    """World points of a connect/weld on body1 and body2 at the current configuration [m]."""
    if mm.eq_objtype[e] == _O_SITE:
        return d.site_xpos[mm.eq_obj1id[e]].copy(), d.site_xpos[mm.eq_obj2id[e]].copy()
    b1, b2 = int(mm.eq_obj1id[e]), int(mm.eq_obj2id[e])
    R1, R2 = d.xmat[b1].reshape(3, 3), d.xmat[b2].reshape(3, 3)
    if mm.eq_type[e] == _E_CONNECT:
        a1, a2 = mm.eq_data[e, 0:3], mm.eq_data[e, 3:6]
    else:  # weld: data[0:3] the anchor in body2, data[3:6] the same point in body1
        a2, a1 = mm.eq_data[e, 0:3], mm.eq_data[e, 3:6]
    return d.xpos[b1] + R1 @ a1, d.xpos[b2] + R2 @ a2


def _check_determinate(
    mm,
    d,
    out,
    closures,
    free_body,
    fixed_free,
    act_order,
    joints,
    unsupported_act,
    source,
    relieved=(),
):
    """One ModelError when the degrees of freedom differ from the actuators or the loop
    closures are redundant (pkmdyn's reactions need a determinate machine). ``relieved``:
    (body, centre, axis) of the second axes added by ``universal_hinges``, one closure-Jacobian
    column each."""
    mujoco = _mujoco()
    # MuJoCo dofs of the import: every dof except those of fixed free bases
    skip = set()
    for b in fixed_free:
        j = mm.body_jntadr[b]
        skip.update(range(mm.jnt_dofadr[j], mm.jnt_dofadr[j] + 6))
    keep = [i for i in range(mm.nv) if i not in skip]
    saved = (mm.opt.disableflags, mm.opt.jacobian)
    mm.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(
        mujoco.mjtDisableBit.mjDSBL_LIMIT
    )
    mm.opt.jacobian = int(mujoco.mjtJacobian.mjJAC_DENSE)
    act = np.zeros(mm.neq, np.uint8)
    act[list(closures)] = 1
    eq_saved = d.eq_active.copy()
    d.eq_active[:] = act
    try:
        mujoco.mj_forward(mm, d)
        eq = d.efc_type == int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)
        J = d.efc_J.reshape(d.nefc, mm.nv)[eq][:, keep]
        J = np.hstack([J] + [_relief_column(mm, d, d.efc_id[eq], *r)[:, None] for r in relieved])
    finally:
        mm.opt.disableflags, mm.opt.jacobian = saved
        d.eq_active[:] = eq_saved
    rank = 0
    if J.size:
        s = np.linalg.svd(J, compute_uv=False)
        rank = int(np.sum(s > 1e-9 * max(s[0], 1e-300)))
    dof = J.shape[1] - rank
    redundant = J.shape[0] - rank
    na = len(act_order)
    if dof == na and redundant == 0:
        out.notes.append(f"degrees of freedom {dof} = actuators {na}; no redundant closure")
        return
    parts = [
        f"{dof} degrees of freedom (MuJoCo dofs {len(keep)}"
        + (f" + {len(relieved)} universal_hinges axes" if relieved else "")
        + f" - closure rank {rank}) but "
        f"{na} actuated joints"
    ]
    if na < dof:
        free = [
            r["name"]
            for r in joints
            if r["type"] in ("revolute", "prismatic") and r["name"] not in act_order
        ]
        parts.append(
            f"missing {dof - na} actuators: add zero-torque ones with --actuate (joints that "
            f"can carry one: {', '.join(free) or 'none'})"
        )
    elif na > dof:
        parts.append(f"{na - dof} actuators too many for the mobility")
    if unsupported_act:
        parts.append("not imported: " + "; ".join(unsupported_act))
    if redundant:
        parts.append(
            f"{redundant} loop-closure directions are redundant (a planar loop closed by a "
            "connect): the reactions along them are not unique in pkmdyn (docs/model.md §14.4); "
            "release them with --universal-hinge (a hinge of each such loop whose child "
            "carries the connect)"
        )
    if free_body:
        parts.append("free bodies: " + ", ".join(f"body{b}" for b in free_body))
    raise ModelError(f"{source}: not a determinate machine for pkmdyn: " + "; ".join(parts))


def _relief_column(mm, d, row_eq, body, centre, axis) -> np.ndarray:
    """Closure-Jacobian column of a rotation about ``axis`` through ``centre`` (world) of the
    subtree of MuJoCo ``body``: connect rows are world components of p1 - p2 (MuJoCo's)."""

    def below(b):
        while b > 0:
            if b == body:
                return True
            b = int(mm.body_parentid[b])
        return False

    col = np.zeros(len(row_eq))
    for e in np.unique(row_eq):
        rows = np.flatnonzero(row_eq == e)
        b1, b2 = _eq_bodies(mm, e)
        p1, p2 = _eq_points(mm, d, e)
        if mm.eq_type[e] != _E_CONNECT:
            if below(b1) != below(b2):
                raise ModelError(
                    "universal_hinges: a weld closes the loop of a relieved hinge (only "
                    "connects are supported)"
                )
            continue
        v = np.zeros(3)
        if below(b1):
            v += np.cross(axis, p1 - centre)
        if below(b2):
            v -= np.cross(axis, p2 - centre)
        col[rows] = v
    return col


# --------------------------------------------------------------------------------------------
# friction overlay
# --------------------------------------------------------------------------------------------
_FRICTION_KEYS = {
    "law",
    "mu_c",
    "mu_v",
    "radius",
    "mode",
    "load",
    "moment_spacing",
    "mu_s",
    "v_s",
    "sigma0",
    "sigma1",
    "screw",
}
_TYPES = ("revolute", "prismatic", "universal", "spherical", "cylindrical")


def apply_friction_overlay(imp: MjcfImport, overlay) -> None:
    """Give the imported joints friction laws: MuJoCo's damping plus an overlay.

    ``overlay`` (a dict or a TOML file): ``[all]``, ``[types.<joint type>]`` and
    ``[joints.<name>]`` tables of friction fields (``law, mu_c, mu_v, radius, ...``, docs/model.md
    §5), joint over type over all. Where an overlay gives no ``mu_v``, a joint's MuJoCo damping
    d gives μv = d (prismatic) or d / r² (r its radius, 1 m if none is given). Joints with
    neither damping nor overlay get no friction. Changes ``imp.data`` in place.

    Raises
    ------
    InputError
        Unknown tables, joint names, joint types or friction fields (naming file and key).
    """
    src = "<friction overlay>"
    if isinstance(overlay, str | Path):
        src = str(overlay)
        overlay = read_toml(overlay)
    overlay = overlay or {}
    for k in overlay:
        if k not in ("all", "types", "joints"):
            raise InputError(f"{src}: unknown table '{k}' (use [all], [types.X], [joints.X])")
    names = {r["name"] for r in imp.data["joints"]}
    for t in overlay.get("types", {}):
        if t not in _TYPES:
            raise InputError(f"{src}: key 'types.{t}': not a joint type ({', '.join(_TYPES)})")
    for n in overlay.get("joints", {}):
        if n not in names:
            raise InputError(
                f"{src}: key 'joints.{n}': no such joint in the import ({', '.join(sorted(names))})"
            )
    tables = [("all", overlay.get("all", {}))]
    tables += [(f"types.{t}", v) for t, v in overlay.get("types", {}).items()]
    tables += [(f"joints.{n}", v) for n, v in overlay.get("joints", {}).items()]
    for where, tab in tables:
        if not isinstance(tab, dict):
            raise InputError(f"{src}: key '{where}': a table of friction fields")
        for k in tab:
            if k not in _FRICTION_KEYS:
                raise InputError(f"{src}: key '{where}.{k}': unknown friction field")
    used = []
    for r in imp.data["joints"]:
        dmp = r.pop("_damping", None)
        fr: dict = {}
        fr.update(overlay.get("all", {}))
        fr.update(overlay.get("types", {}).get(r["type"], {}))
        fr.update(overlay.get("joints", {}).get(r["name"], {}))
        if r["type"] == "weld":
            continue
        if not fr and dmp is None:
            continue
        rot = r["type"] != "prismatic"
        if rot and "radius" not in fr:
            fr["radius"] = 1.0
        if "mu_v" not in fr:
            fr["mu_v"] = 0.0 if dmp is None else dmp / (fr["radius"] ** 2 if rot else 1.0)
        fr.setdefault("mu_c", 0.0)
        r["friction"] = fr
        if overlay:
            used.append(r["name"])
    if overlay:
        imp.notes.append(f"friction overlay {src}: laws on " + ", ".join(used))
        imp.data["notes"] = list(imp.notes)


# --------------------------------------------------------------------------------------------
# TOML writing and loading
# --------------------------------------------------------------------------------------------
def _tv(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float | np.floating | np.integer):
        f = float(v)
        if f == int(f) and abs(f) < 1e15 and not isinstance(v, int):
            return repr(f)
        return repr(f) if not isinstance(v, int) else str(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_tv(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_tv(x)}" for k, x in v.items()) + " }"
    raise TypeError(type(v))


def to_toml(imp: MjcfImport) -> str:
    """The imported model as a TOML model file (floats written exactly, with the report as
    comments at the top)."""
    data = imp.data
    out = [f"# {ln}" if ln else "#" for ln in imp.report().splitlines()]
    out.append("")
    for k in ("name", "description", "gravity", "notes"):
        if k in data:
            if k == "notes":
                out.append("notes = [")
                out += [f"  {_tv(n)}," for n in data[k]]
                out.append("]")
            else:
                out.append(f"{k} = {_tv(data[k])}")
    for sect in ("load", "defaults", "kinematics"):
        if sect in data:
            out += ["", f"[{sect}]"] + [f"{k} = {_tv(v)}" for k, v in data[sect].items()]
    for sect in ("paths", "bodies", "joints"):
        for item in data.get(sect, []):
            out += ["", f"[[{sect}]]"] + [f"{k} = {_tv(v)}" for k, v in item.items()]
    return "\n".join(out) + "\n"


def load_mjcf(path, **options):
    """Import an MJCF file and build the model (``pkmdyn.load_model("FILE.xml")``).

    Parameters
    ----------
    path : str or Path
    **options
        Passed to :func:`import_mjcf`.

    Returns
    -------
    Model
    """
    from ..mechanisms import mechanism_for
    from ..model import build_model

    imp = import_mjcf(path, **options)
    model = build_model(imp.data, imp.source)
    mechanism_for(model)
    return model

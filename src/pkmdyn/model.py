"""The frozen mechanism model: bodies, joints, gravity, loaded once from a TOML file.

A model is built by :func:`load_model` from a preset name (``"lomp"``) or a TOML file, validated
once and never changed afterwards; every algorithm is a plain function of (model, state).

Conventions (one place for all of pkmdyn)
-----------------------------------------
* The base frame O-XYZ is fixed; the body named ``"base"`` is the ground and is never a model body.
* A body's frame is given by the mechanism's kinematics; its COM (m) and its inertia tensor about
  the COM (kg·m²) are expressed in that frame.
* A joint connects a proximal ``parent`` to a distal ``child`` (the child is further from the base
  in its limb). Its reaction is the wrench the parent exerts on the child through the joint, at the
  joint centre, in base-frame components, N and N·m.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from .errors import ModelError

__all__ = [
    "JOINT_CONSTRAINTS",
    "JOINT_TYPES",
    "Body",
    "FrictionSpec",
    "Joint",
    "Model",
    "Part",
    "load_model",
    "model_to_dict",
    "preset_names",
]

GROUND = "base"
JOINT_TYPES = ("universal", "prismatic", "spherical", "weld", "revolute")
#: constraint-reaction unknowns of each joint type (an actuated joint adds its actuator force)
JOINT_CONSTRAINTS = {"universal": 4, "prismatic": 5, "spherical": 3, "weld": 6, "revolute": 5}

Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]


# --------------------------------------------------------------------------------------------
# File schema (validated with pydantic; unknown fields are errors)
# --------------------------------------------------------------------------------------------
class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class _PartFile(_Strict):
    kind: Literal["rod", "disc", "point"]
    mass: float = Field(ge=0.0, description="kg")
    start: Vec3 | None = None
    end: Vec3 | None = None
    centre: Vec3 | None = None
    normal: Vec3 | None = None
    position: Vec3 | None = None
    radius: float = Field(default=0.0, ge=0.0, description="m")
    assumed: bool = False
    note: str = ""

    @model_validator(mode="after")
    def _geometry(self) -> _PartFile:
        need = {"rod": ("start", "end"), "disc": ("centre", "normal"), "point": ("position",)}
        for name in need[self.kind]:
            if getattr(self, name) is None:
                raise ValueError(f"a {self.kind} part needs '{name}'")
        return self


class _BodyFile(_Strict):
    name: str
    frame: str = ""
    parts: list[_PartFile] = []
    mass: float | None = Field(default=None, ge=0.0)
    com: Vec3 | None = None
    inertia: list[Vec3] | None = None

    @model_validator(mode="after")
    def _one_form(self) -> _BodyFile:
        direct = self.mass is not None or self.com is not None or self.inertia is not None
        if direct and self.parts:
            raise ValueError("give either 'parts' or 'mass'/'com'/'inertia', not both")
        if direct and (self.mass is None or self.com is None or self.inertia is None):
            raise ValueError("'mass', 'com' and 'inertia' go together")
        return self


class _ScrewFile(_Strict):
    radius: float = Field(gt=0.0, description="m, friction radius of the screw")
    lead: float = Field(gt=0.0, description="m per revolution")


class _FrictionFile(_Strict):
    law: str = "coulomb_viscous"
    mu_c: float = Field(ge=0.0, description="Coulomb coefficient, -")
    mu_v: float = Field(ge=0.0, description="viscous coefficient, N·s/m")
    radius: float = Field(default=0.0, ge=0.0, description="m, friction radius (U, S, R)")
    mode: Literal["isotropic", "per_axis"] = "isotropic"
    load: Literal["whole", "transverse"] = "whole"
    moment_spacing: float | None = Field(default=None, gt=0.0, description="m")
    mu_s: float | None = Field(default=None, ge=0.0)
    v_s: float | None = Field(default=None, gt=0.0)
    screw: _ScrewFile | None = None


class _LimitsFile(_Strict):
    angle_max_deg: float | None = Field(default=None, gt=0.0, le=180.0)
    stroke_min: float | None = Field(default=None, gt=0.0)
    stroke_max: float | None = Field(default=None, gt=0.0)


class _JointFile(_Strict):
    name: str
    type: Literal["universal", "prismatic", "spherical", "weld", "revolute"]
    parent: str
    child: str
    centre_parent: Vec3
    centre_child: Vec3 | None = None
    axis: Vec3 | None = None
    axis1: Vec3 | None = None
    axis2: Vec3 | None = None
    actuated: bool = False
    friction: _FrictionFile | None = None
    limits: _LimitsFile = _LimitsFile()

    @model_validator(mode="after")
    def _axes(self) -> _JointFile:
        if self.type == "universal" and (self.axis1 is None or self.axis2 is None):
            raise ValueError("a universal joint needs 'axis1' (parent frame) and 'axis2' (child)")
        if self.type in ("prismatic", "revolute") and self.axis is None:
            raise ValueError(f"a {self.type} joint needs 'axis' (parent frame)")
        if self.centre_child is None and self.type != "prismatic":
            raise ValueError(f"a {self.type} joint needs 'centre_child' (child frame)")
        if self.actuated and self.type != "prismatic":
            raise ValueError("only prismatic joints can be actuated")
        return self


class _LoadFile(_Strict):
    force: Vec3 = [0.0, 0.0, 0.0]
    moment: Vec3 = [0.0, 0.0, 0.0]
    body: str = "platform"


class _ModelFile(_Strict):
    name: str
    description: str = ""
    mechanism: Literal["ups_up"]
    gravity: Vec3
    assumptions: list[str] = []
    notes: list[str] = []
    load: _LoadFile = _LoadFile()
    bodies: list[_BodyFile]
    joints: list[_JointFile]


# --------------------------------------------------------------------------------------------
# The frozen model
# --------------------------------------------------------------------------------------------
def _frozen(a, shape=None) -> np.ndarray:
    arr = np.array(a, dtype=float)
    if shape is not None:
        arr = arr.reshape(shape)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class Part:
    """A mass element of a body (uniform rod, thin disc or point mass), body frame [m, kg]."""

    kind: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    assumed: bool
    note: str
    geometry: dict


@dataclass(frozen=True)
class Body:
    """A rigid body.

    Attributes
    ----------
    name : str
    mass : float, kg
    com : ndarray (3,), body frame, m
    inertia : ndarray (3, 3), about the COM, body-frame axes, kg·m²
    frame : str
        How the mechanism's kinematics places this body's frame.
    parts : tuple of Part
    """

    name: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    frame: str
    parts: tuple[Part, ...] = ()


@dataclass(frozen=True)
class FrictionSpec:
    """Friction parameters of one joint (SPEC §4). Coefficients: mu_c [-], mu_v [N·s/m]."""

    law: str
    mu_c: float
    mu_v: float
    radius: float = 0.0
    mode: str = "isotropic"
    load: str = "whole"
    moment_spacing: float | None = None
    mu_s: float | None = None
    v_s: float | None = None
    screw_radius: float | None = None
    screw_lead: float | None = None


@dataclass(frozen=True)
class Joint:
    """A joint between a proximal parent and a distal child body.

    Attributes
    ----------
    centre_parent, centre_child : ndarray (3,), m
        The joint centre in the parent's and in the child's frame (``centre_child`` is None for a
        prismatic joint, whose centre slides along the child).
    axis : ndarray (3,) or None
        Prismatic / revolute axis, unit, parent frame.
    axis1, axis2 : ndarray (3,) or None
        Universal joint: first axis (unit, parent frame), second axis (unit, child frame).
    """

    name: str
    type: str
    parent: str
    child: str
    centre_parent: np.ndarray
    centre_child: np.ndarray | None
    axis: np.ndarray | None = None
    axis1: np.ndarray | None = None
    axis2: np.ndarray | None = None
    actuated: bool = False
    friction: FrictionSpec | None = None
    angle_max: float | None = None
    stroke_min: float | None = None
    stroke_max: float | None = None


@dataclass(frozen=True)
class Model:
    """A validated, immutable mechanism model.

    Attributes
    ----------
    gravity : ndarray (3,), base frame, m/s²
    load_force, load_moment : ndarray (3,), base frame, N and N·m
        The model's default constant external wrench, applied at the origin of ``load_body``.
    """

    name: str
    description: str
    mechanism: str
    gravity: np.ndarray
    bodies: tuple[Body, ...]
    joints: tuple[Joint, ...]
    load_force: np.ndarray
    load_moment: np.ndarray
    load_body: str
    assumptions: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    source: str = ""
    _index: dict = field(default_factory=dict, repr=False, compare=False)

    def body_index(self, name: str) -> int:
        """Index of the body ``name`` in :attr:`bodies`; -1 for the ground ``"base"``."""
        if name == GROUND:
            return -1
        try:
            return self._index["bodies"][name]
        except KeyError:
            raise ModelError(f"model '{self.name}': unknown body '{name}'") from None

    def joint_index(self, name: str) -> int:
        """Index of the joint ``name`` in :attr:`joints`."""
        try:
            return self._index["joints"][name]
        except KeyError:
            known = ", ".join(j.name for j in self.joints)
            raise ModelError(
                f"model '{self.name}': unknown joint '{name}' (known: {known})"
            ) from None

    def joint(self, name: str) -> Joint:
        return self.joints[self.joint_index(name)]

    def body(self, name: str) -> Body:
        return self.bodies[self.body_index(name)]

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def body_names(self) -> tuple[str, ...]:
        return tuple(b.name for b in self.bodies)

    @property
    def actuated_joints(self) -> tuple[Joint, ...]:
        return tuple(j for j in self.joints if j.actuated)

    @property
    def total_mass(self) -> float:
        """Sum of the moving bodies' masses, kg."""
        return float(sum(b.mass for b in self.bodies))


# --------------------------------------------------------------------------------------------
# Mass properties of parts
# --------------------------------------------------------------------------------------------
def _part(p: _PartFile) -> Part:
    if p.kind == "rod":
        a, b = np.array(p.start, float), np.array(p.end, float)
        d = b - a
        length = float(np.linalg.norm(d))
        u = d / length if length > 0 else np.zeros(3)
        com = 0.5 * (a + b)
        # slender rod about its centre (SPEC §3: no radius term transversally), axial 1/2 m r²
        inertia = p.mass * length**2 / 12.0 * (np.eye(3) - np.outer(u, u))
        inertia = inertia + 0.5 * p.mass * p.radius**2 * np.outer(u, u)
        geometry = {"start": list(p.start), "end": list(p.end), "radius": p.radius}
    elif p.kind == "disc":
        n = np.array(p.normal, float)
        n = n / np.linalg.norm(n)
        com = np.array(p.centre, float)
        inertia = (
            p.mass * p.radius**2 * (0.25 * (np.eye(3) - np.outer(n, n)) + 0.5 * np.outer(n, n))
        )
        geometry = {"centre": list(p.centre), "normal": list(p.normal), "radius": p.radius}
    else:
        com = np.array(p.position, float)
        inertia = np.zeros((3, 3))
        geometry = {"position": list(p.position)}
    return Part(p.kind, p.mass, _frozen(com), _frozen(inertia), p.assumed, p.note, geometry)


def _combine(parts: list[Part]) -> tuple[float, np.ndarray, np.ndarray]:
    """Total mass, COM and inertia about the COM (parallel-axis theorem)."""
    mass = sum(p.mass for p in parts)
    if mass == 0.0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    com = sum(p.mass * p.com for p in parts) / mass
    inertia = np.zeros((3, 3))
    for p in parts:
        d = p.com - com
        inertia += p.inertia + p.mass * (d @ d * np.eye(3) - np.outer(d, d))
    return mass, com, inertia


def _unit(v, where: str) -> np.ndarray:
    v = np.array(v, float)
    n = np.linalg.norm(v)
    if not np.isfinite(n) or n < 1e-12:
        raise ModelError(f"{where}: axis must be a non-zero finite vector, got {list(v)}")
    return v / n


# --------------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------------
def preset_names() -> tuple[str, ...]:
    """Names of the built-in presets."""
    files = resources.files("pkmdyn.presets").iterdir()
    return tuple(sorted(f.name[:-5] for f in files if f.name.endswith(".toml")))


def _format_validation(err: ValidationError, source: str, data: dict) -> str:
    e = err.errors()[0]
    parts = []
    node = data
    for key in e["loc"]:
        if isinstance(key, int) and isinstance(node, list) and key < len(node):
            node = node[key]
            label = node.get("name") if isinstance(node, dict) else None
            parts[-1] = f"{parts[-1]}[{key}]" + (f"({label})" if label else "")
            continue
        parts.append(str(key))
        node = node.get(key, {}) if isinstance(node, dict) else {}
    where = ".".join(parts) or "<top>"
    msg = e["msg"]
    if e["type"] == "extra_forbidden":
        msg = "unknown field"
    elif e["type"] == "missing":
        msg = "missing field"
    return f"{source}: field '{where}': {msg}"


def load_model(name_or_path: str | Path = "lomp") -> Model:
    """Load and validate a model from a preset name or a TOML file.

    Parameters
    ----------
    name_or_path : str or Path
        A preset name (see :func:`preset_names`) or the path of a TOML model file.

    Returns
    -------
    Model
        The frozen model.

    Raises
    ------
    ModelError
        Unknown preset, unreadable file, or an invalid field (the message names file and field).
    """
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ModelError(f"{path}: no such model file")
        source = str(path)
        text = path.read_text()
    else:
        if str(name_or_path) not in preset_names():
            raise ModelError(
                f"unknown preset '{name_or_path}' (presets: {', '.join(preset_names())}; "
                "or give a .toml file)"
            )
        source = f"preset:{name_or_path}"
        text = resources.files("pkmdyn.presets").joinpath(f"{name_or_path}.toml").read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"{source}: not valid TOML: {exc}") from None
    try:
        spec = _ModelFile.model_validate(data)
    except ValidationError as exc:
        raise ModelError(_format_validation(exc, source, data)) from None
    return _build(spec, source)


def _build(spec: _ModelFile, source: str) -> Model:
    bodies = []
    names: dict[str, int] = {}
    for k, b in enumerate(spec.bodies):
        if b.name in names or b.name == GROUND:
            raise ModelError(
                f"{source}: field 'bodies[{k}].name': duplicate or reserved '{b.name}'"
            )
        names[b.name] = k
        if b.parts:
            parts = [_part(p) for p in b.parts]
            mass, com, inertia = _combine(parts)
        else:
            parts = []
            mass = b.mass or 0.0
            com = np.array(b.com or [0.0, 0.0, 0.0])
            inertia = np.array(b.inertia or np.zeros((3, 3)))
            if not np.allclose(inertia, inertia.T, atol=1e-12):
                raise ModelError(f"{source}: field 'bodies[{k}]({b.name}).inertia': not symmetric")
            if np.linalg.eigvalsh(inertia).min() < -1e-12:
                raise ModelError(
                    f"{source}: field 'bodies[{k}]({b.name}).inertia': not positive semi-definite"
                )
        bodies.append(
            Body(b.name, float(mass), _frozen(com), _frozen(inertia), b.frame, tuple(parts))
        )

    joints = []
    jnames: dict[str, int] = {}
    for k, j in enumerate(spec.joints):
        where = f"{source}: field 'joints[{k}]({j.name})"
        if j.name in jnames:
            raise ModelError(f"{where}.name': duplicate joint name")
        jnames[j.name] = k
        for end in ("parent", "child"):
            body = getattr(j, end)
            if body != GROUND and body not in names:
                raise ModelError(f"{where}.{end}': unknown body '{body}'")
        if j.child == GROUND:
            raise ModelError(f"{where}.child': the ground cannot be a joint's child")
        fr = None
        if j.friction is not None:
            f = j.friction
            fr = FrictionSpec(
                law=f.law,
                mu_c=f.mu_c,
                mu_v=f.mu_v,
                radius=f.radius,
                mode=f.mode,
                load=f.load,
                moment_spacing=f.moment_spacing,
                mu_s=f.mu_s,
                v_s=f.v_s,
                screw_radius=f.screw.radius if f.screw else None,
                screw_lead=f.screw.lead if f.screw else None,
            )
            if j.type in ("universal", "spherical", "revolute") and f.radius <= 0.0:
                raise ModelError(f"{where}.friction.radius': a {j.type} joint needs radius > 0")
        axis = _unit(j.axis, f"{where}.axis'") if j.axis is not None else None
        axis1 = _unit(j.axis1, f"{where}.axis1'") if j.axis1 is not None else None
        axis2 = _unit(j.axis2, f"{where}.axis2'") if j.axis2 is not None else None
        lim = j.limits
        if lim.stroke_min is not None and lim.stroke_max is not None:
            if lim.stroke_min >= lim.stroke_max:
                raise ModelError(f"{where}.limits': stroke_min must be below stroke_max")
        joints.append(
            Joint(
                name=j.name,
                type=j.type,
                parent=j.parent,
                child=j.child,
                centre_parent=_frozen(j.centre_parent),
                centre_child=None if j.centre_child is None else _frozen(j.centre_child),
                axis=None if axis is None else _frozen(axis),
                axis1=None if axis1 is None else _frozen(axis1),
                axis2=None if axis2 is None else _frozen(axis2),
                actuated=j.actuated,
                friction=fr,
                angle_max=None if lim.angle_max_deg is None else np.deg2rad(lim.angle_max_deg),
                stroke_min=lim.stroke_min,
                stroke_max=lim.stroke_max,
            )
        )
    if spec.load.body not in names:
        raise ModelError(f"{source}: field 'load.body': unknown body '{spec.load.body}'")
    model = Model(
        name=spec.name,
        description=spec.description,
        mechanism=spec.mechanism,
        gravity=_frozen(spec.gravity),
        bodies=tuple(bodies),
        joints=tuple(joints),
        load_force=_frozen(spec.load.force),
        load_moment=_frozen(spec.load.moment),
        load_body=spec.load.body,
        assumptions=tuple(spec.assumptions),
        notes=tuple(spec.notes),
        source=source,
        _index={"bodies": names, "joints": jnames},
    )
    from .kinematics import mechanism_for  # validates the mechanism's own requirements

    mechanism_for(model)
    return model


def model_to_dict(model: Model) -> dict:
    """The resolved model as plain JSON-ready data (layout ``pkmdyn.model/1``, see README)."""

    def vec(a):
        return None if a is None else [float(x) for x in np.asarray(a).ravel()]

    bodies = []
    for b in model.bodies:
        bodies.append(
            {
                "name": b.name,
                "frame": b.frame,
                "mass_kg": b.mass,
                "com_m": vec(b.com),
                "inertia_kg_m2": [vec(r) for r in b.inertia],
                "parts": [
                    {
                        "kind": p.kind,
                        "mass_kg": p.mass,
                        **p.geometry,
                        "assumed": p.assumed,
                        "note": p.note,
                    }
                    for p in b.parts
                ],
            }
        )
    joints = []
    for j in model.joints:
        f = j.friction
        joints.append(
            {
                "name": j.name,
                "type": j.type,
                "parent": j.parent,
                "child": j.child,
                "centre_parent_m": vec(j.centre_parent),
                "centre_child_m": vec(j.centre_child),
                "axis": vec(j.axis),
                "axis1_parent": vec(j.axis1),
                "axis2_child": vec(j.axis2),
                "actuated": j.actuated,
                "friction": None
                if f is None
                else {
                    "law": f.law,
                    "mu_c": f.mu_c,
                    "mu_v_N_s_per_m": f.mu_v,
                    "radius_m": f.radius,
                    "mode": f.mode,
                    "load": f.load,
                    "moment_spacing_m": f.moment_spacing,
                    "mu_s": f.mu_s,
                    "v_s": f.v_s,
                    "screw_radius_m": f.screw_radius,
                    "screw_lead_m": f.screw_lead,
                },
                "limits": {
                    "angle_max_deg": None
                    if j.angle_max is None
                    else float(np.rad2deg(j.angle_max)),
                    "stroke_min_m": j.stroke_min,
                    "stroke_max_m": j.stroke_max,
                },
            }
        )
    return {
        "schema": "pkmdyn.model/1",
        "name": model.name,
        "description": model.description,
        "mechanism": model.mechanism,
        "source": model.source,
        "gravity_m_s2": vec(model.gravity),
        "load": {
            "body": model.load_body,
            "force_N": vec(model.load_force),
            "moment_Nm": vec(model.load_moment),
        },
        "bodies": bodies,
        "joints": joints,
        "assumptions": list(model.assumptions),
        "notes": list(model.notes),
    }


def model_to_json(model: Model) -> str:
    return json.dumps(model_to_dict(model), indent=2)

"""The geometry part of a scene file: ``[model]``, ``[[magnets]]``, ``[[beads]]``, ``[external]``.

Parsed into plain frozen dataclasses (SI units, thesis coordinates: x along the chain, y up,
z transverse). :func:`field_inputs` turns them into what :func:`magnetics.fem.solve_scene`
takes (bodies, materials, applied field).

Example::

    [model]
    dimension = "auto"      # auto | planar | axisym | 3d
    order = 2               # 1 | 2
    resolution = 1.0        # mesh density multiplier (meshes.builders)
    boundary = "kelvin"     # kelvin | robin | dirichlet
    [[magnets]]
    shape = "cylinder"      # cylinder | cuboid | rectangle (planar)
    diameter = "4 mm"
    height = "10 mm"
    center = [0.0, -5e-3, 0.0]
    axis = [0.0, 1.0, 0.0]  # polarisation direction (north end); the cylinder's axis
    remanence = "1.32 T"    # or material = "NdFeB" (catalogue B_r and mu_r)
    mu_r = 1.05
    [[beads]]
    center = [0.0, 4e-3, 0.0]
    diameter = "8 mm"
    mu_r = 700              # or material = "440C"
    [external]
    B = [0.0, 0.0, 0.0]     # uniform applied flux density, T
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from meshes.geometry import Cuboid, Cylinder, Rectangle, Sphere

from .materials import get_material
from .quantities import parse_quantity
from .scene_io import check_keys, choice, load_toml, require

__all__ = ["ModelSpec", "MagnetSpec", "BeadSpec", "GeometryScene", "parse_geometry", "load_geometry", "field_inputs"]

DIMENSIONS = ("auto", "planar", "axisym", "3d")
BOUNDARIES = ("kelvin", "robin", "dirichlet")


@dataclass(frozen=True)
class ModelSpec:
    """``[model]``: field model, element order, mesh resolution, open-boundary treatment, outer radius (m or None)."""

    dimension: str = "auto"
    order: int = 2
    resolution: float = 1.0
    boundary: str = "kelvin"
    outer_radius: float | None = None


@dataclass(frozen=True)
class MagnetSpec:
    """One magnet: its body (Cylinder, Cuboid or Rectangle), remanence vector (T, (3,)) and mu_r."""

    body: Any
    remanence: tuple
    mu_r: float


@dataclass(frozen=True)
class BeadSpec:
    """One soft bead: its Sphere and linear relative permeability."""

    body: Sphere
    mu_r: float


@dataclass(frozen=True)
class GeometryScene:
    """Parsed geometry sections of a scene."""

    model: ModelSpec
    magnets: tuple
    beads: tuple
    B_applied: tuple = (0.0, 0.0, 0.0)

    @property
    def bodies(self) -> list:
        return [m.body for m in self.magnets] + [b.body for b in self.beads]


def _vector(value, n, key, dimension="length"):
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ValueError(f"{key} = {value!r}: expected a list of {n} numbers")
    return tuple(parse_quantity(v, dimension, key=f"{key}[{i}]") for i, v in enumerate(value))


def _length(sec, key, where):
    return parse_quantity(require(sec, key, where), "length", key=f"{where}.{key}")


def _parse_model(sec) -> ModelSpec:
    check_keys(sec, ("dimension", "order", "resolution", "boundary", "outer_radius"), "model")
    dim = choice(sec.get("dimension", "auto"), DIMENSIONS, "model.dimension")
    order = sec.get("order", 2)
    if order not in (1, 2) or isinstance(order, bool):
        raise ValueError(f"model.order = {order!r} is not allowed; choose 1 or 2")
    res = parse_quantity(sec.get("resolution", 1.0), key="model.resolution")
    if not (res > 0):
        raise ValueError(f"model.resolution = {res!r}; must be > 0")
    bc = choice(sec.get("boundary", "kelvin"), BOUNDARIES, "model.boundary")
    R = sec.get("outer_radius")
    R = None if R is None else parse_quantity(R, "length", key="model.outer_radius")
    if R is not None and not (R > 0):
        raise ValueError(f"model.outer_radius = {R!r} m; must be > 0")
    return ModelSpec(dim, int(order), float(res), bc, R)


def _parse_magnet(sec, i) -> MagnetSpec:
    where = f"magnets[{i}]"
    check_keys(sec, ("name", "shape", "diameter", "height", "size", "center", "axis", "remanence", "mu_r", "material"), where)
    name = str(sec.get("name", f"magnet{i}"))
    shape = choice(sec.get("shape", "cylinder"), ("cylinder", "cuboid", "rectangle"), f"{where}.shape")
    center = sec.get("center", [0.0, 0.0, 0.0])
    axis = np.asarray(_vector(sec.get("axis", [0.0, 1.0, 0.0]), 3, f"{where}.axis", None))
    if np.linalg.norm(axis) == 0:
        raise ValueError(f"{where}.axis = {list(axis)} is the zero vector; give the polarisation direction")
    axis = axis / np.linalg.norm(axis)
    mat = get_material(sec["material"]) if "material" in sec else None
    Br = parse_quantity(sec["remanence"], "field", key=f"{where}.remanence") if "remanence" in sec else \
        (mat.B_r if mat is not None else None)
    if Br is None:
        raise ValueError(f"missing key {where}.remanence (required unless {where}.material is given)")
    if not (Br > 0):
        raise ValueError(f"{where}.remanence = {Br!r} T; must be > 0 (a magnet needs a polarisation)")
    mu = parse_quantity(sec["mu_r"], key=f"{where}.mu_r") if "mu_r" in sec else (mat.mu_r if mat is not None else 1.05)
    if not (mu > 0):
        raise ValueError(f"{where}.mu_r = {mu!r}; relative permeability must be > 0")
    if shape == "cylinder":
        body = Cylinder(name, _vector(center, 3, f"{where}.center"), tuple(axis), _length(sec, "diameter", where),
                        _length(sec, "height", where))
    elif shape == "cuboid":
        body = Cuboid(name, _vector(center, 3, f"{where}.center"), _vector(require(sec, "size", where), 3, f"{where}.size"))
    else:
        c = center if len(center) == 3 else list(center) + [0.0]
        body = Rectangle(name, _vector(c, 3, f"{where}.center")[:2], _vector(require(sec, "size", where), 2, f"{where}.size"))
        if abs(axis[2]) > 1e-12:
            raise ValueError(f"{where}.axis = {list(axis)}: a planar rectangle's polarisation must lie in the (x, y) plane")
    return MagnetSpec(body, tuple(float(x) for x in Br * axis), float(mu))


def _parse_bead(sec, i) -> BeadSpec:
    where = f"beads[{i}]"
    check_keys(sec, ("name", "center", "diameter", "mu_r", "material"), where)
    name = str(sec.get("name", f"bead{i}"))
    mat = get_material(sec["material"]) if "material" in sec else None
    mu = parse_quantity(sec["mu_r"], key=f"{where}.mu_r") if "mu_r" in sec else (mat.mu_r if mat is not None else 700.0)
    if not (mu > 0):
        raise ValueError(f"{where}.mu_r = {mu!r}; relative permeability must be > 0")
    body = Sphere(name, _vector(require(sec, "center", where), 3, f"{where}.center"), _length(sec, "diameter", where))
    return BeadSpec(body, float(mu))


def parse_geometry(doc: Mapping[str, Any]) -> GeometryScene:
    """Parse the geometry sections of a scene dictionary (other sections are ignored here)."""
    model = _parse_model(doc.get("model", {}))
    mags = doc.get("magnets", [])
    beads = doc.get("beads", [])
    if not isinstance(mags, list) or not isinstance(beads, list):
        raise ValueError("[[magnets]] and [[beads]] must be arrays of tables")
    magnets = tuple(_parse_magnet(m, i) for i, m in enumerate(mags))
    bds = tuple(_parse_bead(b, i) for i, b in enumerate(beads))
    if not magnets and not bds:
        raise ValueError("the scene has no [[magnets]] and no [[beads]]")
    ext = doc.get("external", {})
    check_keys(ext, ("B",), "external")
    B = _vector(ext.get("B", [0.0, 0.0, 0.0]), 3, "external.B", "field")
    names = [m.body.name for m in magnets] + [b.body.name for b in bds]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"body names must be unique; repeated: {', '.join(dup)}")
    return GeometryScene(model, magnets, bds, B)


def load_geometry(path) -> GeometryScene:
    """Read a TOML scene file and parse its geometry sections."""
    return parse_geometry(load_toml(path))


def field_inputs(scene: GeometryScene):
    """(bodies, materials, B_applied) for :func:`magnetics.fem.solve_scene`."""
    from magnetics.fem import PermanentMagnet, SoftMagnetic

    mats = {m.body.name: PermanentMagnet(m.remanence, m.mu_r, name=m.body.name) for m in scene.magnets}
    mats.update({b.body.name: SoftMagnetic(b.mu_r, name=b.body.name) for b in scene.beads})
    return scene.bodies, mats, scene.B_applied

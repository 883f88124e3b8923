"""Field and force stage of :func:`pipelines.run`: scene geometry -> FEM field -> forces -> loads.

Composes :mod:`pipelines.layout` (``[layout]`` -> explicit bodies), :mod:`pipelines.geometry_scene`
(bodies, materials, model options), :func:`magnetics.fem.solve_scene`, the Maxwell-stress forces of
:mod:`magnetics.forces` and the load definitions of :mod:`magnetics.loads` (SPEC §3). The result is
plain data (JSON-ready dict) plus the bytes of the field VTU/PNG, so it can be cached and the
figures re-written on a cache hit without re-solving.

Scene keys read here besides the geometry: ``[forces]`` ``method`` (volume | shell | surface,
default volume), ``check`` (refinement check of every load: true/false, default false),
``rtol`` (tolerance of that check, default 0.03).
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .scene_io import check_keys, choice

FORCE_KEYS = ("method", "check", "rtol")


def _force_options(scene) -> dict:
    sec = scene.get("forces", {}) or {}
    check_keys(sec, FORCE_KEYS, "forces")
    from magnetics.forces import METHODS

    method = choice(sec.get("method", "volume"), METHODS, "forces.method")
    check = sec.get("check", False)
    if not isinstance(check, bool):
        raise ValueError(f"forces.check = {check!r} is not allowed; true or false")
    rtol = float(sec.get("rtol", 0.03))
    if not rtol > 0:
        raise ValueError(f"forces.rtol = {sec['rtol']!r} is not allowed; must be > 0")
    return {"method": method, "check": check, "rtol": rtol}


def _geometry(scene: Mapping[str, Any]):
    from .geometry_scene import parse_geometry
    from .layout import apply_layout

    doc, layout = apply_layout(scene)
    return parse_geometry(doc), layout


def validate(scene: Mapping[str, Any], *, base_dir=".") -> None:
    """Parse the geometry and force options (no meshing); raises ``ValueError`` naming the key."""
    _force_options(scene)
    geo, layout = _geometry(scene)
    if not geo.beads:
        raise ValueError("the scene has no beads: loads need at least one bead")


def _solve(geo, resolution_scale: float = 1.0):
    from magnetics.fem import solve_scene

    from .geometry_scene import field_inputs

    bodies, mats, Ba = field_inputs(geo)
    ms = geo.model
    return solve_scene(bodies, mats, model=ms.dimension, resolution=ms.resolution * resolution_scale,
                       boundary=ms.boundary, order=ms.order, B_applied=Ba, outer_radius=ms.outer_radius)


def _loads_from_solution(sol, geo, layout, method, masses=None):
    from magnetics.forces import body_force, view_from_solution
    from magnetics.loads import contact_loads, support_loads

    view = view_from_solution(sol)
    bodies = []
    for k, lab in enumerate(view.body_labels):
        r = body_force(view, k, method)
        bodies.append({"kind": lab[0], "index": int(lab[1]), "force": [float(x) for x in r.force],
                       "touching": bool(r.touching)})
    bead_F = np.array([b["force"] for b in bodies if b["kind"] == "bead"])
    sup = support_loads(bead_F, masses=masses)
    centers = np.array([b.body.center for b in geo.beads])
    contacts = []
    if layout is not None and layout.contacts:
        def on_set(beads):
            return body_force(view, [("bead", int(b)) for b in beads], method).force
        contacts = [{"i": c.i, "j": c.j, "F0": c.F0} for c in contact_loads(centers, list(layout.contacts), on_set)]
    return bodies, [{"index": s.index, "F_support": s.F_support, "magnetic": s.magnetic, "weight": s.weight} for s in sup], contacts


def compute(scene: Mapping[str, Any], *, base_dir=".", gravity: bool = True) -> dict:
    """Solve the field of the scene and return bodies' forces, support loads and contact loads.

    Returns a dict with ``bodies`` [{kind, index, force}], ``beads`` [{index, F_support}],
    ``contacts`` [{i, j, F0}], ``summary`` (model, reason, dofs, seconds, method, refinement
    check) and ``files`` {name: bytes} (field.vtu, field.png).
    """
    from magnetics.export import plot_field_png, write_vtu
    from magnetics.forces import converged_force

    from .materials import get_material

    t0 = time.perf_counter()
    opts = _force_options(scene)
    geo, layout = _geometry(scene)
    masses = None
    if gravity:
        lay = scene.get("layout", {}) or {}
        mat = get_material(lay.get("material") or (lay.get("bead") or {}).get("material") or "440C")
        masses = np.array([4.0 / 3.0 * np.pi * (0.5 * b.body.diameter) ** 3 * mat.rho for b in geo.beads])
    sol = _solve(geo)
    bodies, beads, contacts = _loads_from_solution(sol, geo, layout, opts["method"], masses)
    summary = {"model": sol.model, "reason": sol.reason, "dofs": int(sol.dofs), "method": opts["method"],
               "mesh_seconds": float(sol.info.get("mesh_seconds", 0.0)), "solve_seconds": float(sol.info.get("seconds", 0.0))}
    if opts["check"]:
        # refinement check of every load: a second solve on a mesh 1.5x finer
        def loads_at(level):
            if level == 0:
                b, s, c = bodies, beads, contacts
            else:
                b, s, c = _loads_from_solution(_solve(geo, 1.5), geo, layout, opts["method"], masses)
            return np.array([x["F_support"] for x in s] + [x["F0"] for x in c])

        vals, info = converged_force(loads_at, rtol=opts["rtol"], what="bead loads (F_support, F0)")
        summary["refinement_check"] = {"rtol": opts["rtol"], "change_N": info["change"]}
    files = {}
    with tempfile.TemporaryDirectory() as td:
        write_vtu(sol, Path(td) / "field.vtu")
        plot_field_png(sol, Path(td) / "field.png")
        for name in ("field.vtu", "field.png"):
            files[name] = (Path(td) / name).read_bytes()
    summary["seconds"] = time.perf_counter() - t0
    return {"bodies": bodies, "beads": beads, "contacts": contacts, "F0_infinite": None,
            "summary": summary, "files": files}


def write_outputs(forces: Mapping[str, Any], scene, out_dir) -> None:
    """Write the field files of a (possibly cached) force-stage result into ``out_dir``."""
    out_dir = Path(out_dir)
    for name, data in (forces.get("files") or {}).items():
        (out_dir / name).write_bytes(data)

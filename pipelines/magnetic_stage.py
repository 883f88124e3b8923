"""Field and force stage of :func:`pipelines.run`: scene geometry -> FEM field -> forces -> loads.

A thin adapter over :mod:`pipelines.forces_stage` (the same computation as ``magran forces``,
with its ``[forces]`` options and mesh-refinement check). The result is plain data (JSON-ready
dict) plus the bytes of the field VTU/PNG, so it can be cached and the figures re-written on a
cache hit without re-solving.
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any, Mapping

from .forces_stage import checked_forces, forces_options, prepare_scene


def _options(scene: Mapping[str, Any], gravity: bool | None):
    opts = forces_options(scene)
    if gravity is not None and "gravity" not in (scene.get("forces") or {}):
        opts["gravity"] = bool(gravity)
    return opts


def validate(scene: Mapping[str, Any], *, base_dir=".") -> None:
    """Parse the geometry and force options (no meshing); raises ``ValueError`` naming the key."""
    forces_options(scene)
    geo, _laws, _layout = prepare_scene(dict(scene), Path(base_dir))
    if not geo.beads:
        raise ValueError("the scene has no beads: loads need at least one bead")


def compute(scene: Mapping[str, Any], *, base_dir=".", gravity: bool | None = None) -> dict:
    """Solve the field of the scene and return bodies' forces, support loads and contact loads.

    Returns the dict of :func:`pipelines.forces_stage.checked_forces` (``bodies``, ``beads``,
    ``contacts``, optional ``F0_infinite``, ``check``) plus ``summary`` (model, reason, dofs,
    seconds, method, refinement check) and ``files`` {name: bytes} (field.vtu, field.png).
    """
    from magnetics.export import plot_field_png, render_field_3d, write_vtu

    t0 = time.perf_counter()
    opts = _options(scene, gravity)
    res = checked_forces(dict(scene), Path(base_dir), opts, keep_solution=True)
    sol = res.pop("solution")
    files = {}
    with tempfile.TemporaryDirectory() as td:
        write_vtu(sol, Path(td) / "field.vtu")
        plot_field_png(sol, Path(td) / "field.png")
        names = ["field.vtu", "field.png"]
        view_3d = None
        if sol.model == "3d":  # a perspective view of the 3D solution (pyvista, off-screen)
            try:
                render_field_3d(Path(td) / "field.vtu", Path(td) / "field_3d.png")
                names.append("field_3d.png")
                view_3d = "field_3d.png"
            except Exception as exc:  # no OpenGL on this machine: the data are complete without the view
                view_3d = f"not rendered ({type(exc).__name__}: {exc})"
        for name in names:
            files[name] = (Path(td) / name).read_bytes()
    check = res.get("check") or {}
    res["summary"] = {"model": res["model"], "reason": res["reason"], "dofs": res["dofs"], "method": res["method"],
                      "resolution": res["resolution"], "newton_iterations": res.get("newton_iterations", 0),
                      "refinement_check": ("change %.3g N of %.3g N (tolerance %g)" % (check["max_change"], check["scale"], check["tolerance"])
                                           if check else "off"),
                      "F0_infinite": res.get("F0_infinite"), "view_3d": view_3d, "seconds": time.perf_counter() - t0}
    res["files"] = files
    return res


def write_outputs(forces: Mapping[str, Any], scene, out_dir) -> None:
    """Write the field files of a (possibly cached) force-stage result into ``out_dir``."""
    out_dir = Path(out_dir)
    for name, data in (forces.get("files") or {}).items():
        (out_dir / name).write_bytes(data)

"""``magran field SCENE.toml``: magnetostatic field of the scene's magnets and beads at given points."""
from __future__ import annotations

import json
import sys
import time
import warnings

import numpy as np

NAME = "field"
HELP = "magnetostatic FEM field (B in T) of a scene's magnets and beads: points, JSON, VTU, PNG"


def add_arguments(parser) -> None:
    parser.add_argument("scene", help="TOML scene with [[magnets]], [[beads]], optional [model] and [external]")
    parser.add_argument("--points", default="", help='field points in m, "x,y,z x,y,z ..." (thesis axes: x chain, y up)')
    parser.add_argument("--json", action="store_true", help="print {model, reason, dofs, seconds, points, B} as JSON")
    parser.add_argument("--vtu", metavar="PATH", help="write mesh, potential, B and mu_r for ParaView")
    parser.add_argument("--png", metavar="PATH", help="render |B| on the symmetry plane with outlines and field lines")
    parser.add_argument("--dimension", choices=("auto", "planar", "axisym", "3d"), help="override [model].dimension")
    parser.add_argument("--resolution", type=float, help="override [model].resolution (mesh density multiplier)")
    parser.add_argument("--boundary", choices=("kelvin", "robin", "dirichlet"), help="override [model].boundary")
    parser.add_argument("--order", type=int, choices=(1, 2), help="override [model].order")


def parse_points(text: str) -> np.ndarray:
    """'x,y,z x,y,z' (m) -> array (n, 3); a ValueError names the bad token."""
    pts = []
    for tok in text.replace(";", " ").split():
        parts = tok.split(",")
        if len(parts) != 3:
            raise ValueError(f"--points: {tok!r} is not 'x,y,z' (three comma-separated numbers in m)")
        try:
            p = [float(v) for v in parts]
        except ValueError:
            raise ValueError(f"--points: {tok!r} holds a non-number; give 'x,y,z' in metres") from None
        if not np.all(np.isfinite(p)):
            raise ValueError(f"--points: {tok!r} is not finite")
        pts.append(p)
    return np.array(pts, float).reshape(-1, 3)


def _outer_radius(scene, bodies, points, kelvin):
    """Default air radius, enlarged so every requested point lies inside the meshed ball."""
    from meshes.geometry import bounding_box

    if scene.model.outer_radius is not None:
        return scene.model.outer_radius
    lo, hi = bounding_box(bodies)
    c = 0.5 * (lo + hi)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    rho = np.max(np.linalg.norm(corners - c, axis=1))
    R = (2.5 if kelvin else 5.0) * rho
    if points.size:
        R = max(R, 1.15 * np.max(np.linalg.norm(points - c, axis=1)))
    return R


def run(args) -> int:
    from pathlib import Path

    from magnetics.fem import SoftMagnetic, solve_scene
    from pipelines.forces_stage import prepare_scene
    from pipelines.geometry_scene import field_inputs
    from pipelines.scene_io import load_toml

    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        doc = load_toml(args.scene)
        doc.pop("forces", None)
        # [layout] and nonlinear beads (bh = "440C" or a table) as in magran forces / run
        scene, laws, _layout = prepare_scene(doc, Path(args.scene).parent)
        bodies, mats, Ba = field_inputs(scene)
        for name, law in laws.items():
            mats[name] = SoftMagnetic(law, name=name)
    for w in caught:
        sys.stderr.write(f"magran field: warning: {w.message}\n")
    points = parse_points(args.points)
    ms = scene.model
    dimension = args.dimension or ms.dimension
    boundary = args.boundary or ms.boundary
    order = args.order or ms.order
    resolution = args.resolution if args.resolution is not None else ms.resolution
    if not (resolution > 0):
        raise ValueError(f"--resolution = {resolution!r}; must be > 0")
    # a planar model treats z as the infinite direction: use the points' (x, y)
    R = _outer_radius(scene, bodies, points if dimension != "planar" else points * [1, 1, 0], boundary == "kelvin")
    sol = solve_scene(bodies, mats, model=dimension, resolution=resolution, boundary=boundary, order=order,
                      B_applied=Ba, outer_radius=R)
    B = sol.B(points) if points.size else np.zeros((0, 3))
    if sol.model == "planar":
        B[:, 2] = 0.0
    seconds = time.perf_counter() - t0
    if args.vtu:
        from magnetics.export import write_vtu

        write_vtu(sol, args.vtu)
    if args.png:
        from magnetics.export import plot_field_png

        plot_field_png(sol, args.png)
    out = {"model": sol.model, "reason": sol.reason, "dofs": sol.dofs, "seconds": round(seconds, 4),
           "points": points.tolist(), "B": B.tolist(), "boundary": sol.info["boundary"], "order": order,
           "residual": sol.info.get("residual")}
    if args.json:
        print(json.dumps(out))
    else:
        print(f"model: {sol.model} ({sol.reason})")
        print(f"{sol.dofs} DOF, P{order}, {sol.info['boundary']} boundary, {seconds:.2f} s")
        if points.size:
            print(f"{'x (m)':>11} {'y (m)':>11} {'z (m)':>11} {'Bx (T)':>11} {'By (T)':>11} {'Bz (T)':>11}")
            for p, b in zip(points, B):
                print(" ".join(f"{v:11.4e}" for v in (*p, *b)))
    return 0

"""``magran forces SCENE.toml``: magnetic forces on every body, bead support loads F_i and contact loads F0.

Pipeline: scene (``[layout]`` or explicit ``[[magnets]]``/``[[beads]]``, optional ``[model]``,
``[external]``, ``[forces]``) -> mesh -> field (FEM, Newton for B-H laws) -> Maxwell-stress
forces (:mod:`magnetics.forces`) -> loads (:mod:`magnetics.loads`), with a mesh-refinement
check: the whole computation is repeated at ``refine`` times the resolution, and if any force
moves by more than ``tolerance`` x the largest force the command fails (exit 2,
``ForceNotConvergedError``) instead of printing a number.

``[forces]`` section (all optional)::

    [forces]
    method = "volume"          # volume | shell | surface
    tolerance = 0.02           # relative refinement tolerance
    check = true               # run the refinement check
    refine = 1.5               # resolution factor of the check
    contact_refinement = 32    # h_body / h_contact at contact points and narrow gaps (meshes.builders)
    gravity = false            # add m g to the support loads (density from the bead material, default 440C)
    infinite = false           # also report F0_infinite (two-cell shrinking-gap protocol, chain layouts)
    infinite_gaps = ["100 um", "10 um", "1 um", 0]   # the protocol's gaps (last two must agree)

Beads may carry ``bh = "440C"`` (built-in saturating curve), ``bh = "path.csv"`` (H in A/m, B in
T; relative to the scene file) or ``bh = {law = "arctan", mu_initial = 700, J_sat = 1.4}``
instead of a linear ``mu_r``.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

NAME = "forces"
HELP = "magnetic forces on magnets and beads, support loads F_i and bead-bead loads F0 (Maxwell stress, converged)"


def add_arguments(parser) -> None:
    parser.add_argument("scene", help="TOML scene: [layout] or [[magnets]]/[[beads]], optional [model], [external], [forces]")
    parser.add_argument("--json", action="store_true", help="print {model, method, seconds, bodies, beads, contacts} as JSON")
    parser.add_argument("--method", choices=("volume", "shell", "surface"), help="force method (overrides [forces].method)")
    parser.add_argument("--tolerance", type=float, help="relative mesh-refinement tolerance (overrides [forces].tolerance)")
    parser.add_argument("--no-check", action="store_true", help="skip the mesh-refinement check (faster, unverified)")
    parser.add_argument("--resolution", type=float, help="override [model].resolution")
    parser.add_argument("--dimension", choices=("auto", "planar", "axisym", "3d"), help="override [model].dimension")


def run(args) -> int:
    from pipelines.forces_stage import checked_forces, forces_options
    from pipelines.scene_io import load_toml

    t0 = time.perf_counter()
    path = Path(args.scene)
    doc = load_toml(path)
    opts = forces_options(doc, method=args.method, tolerance=args.tolerance, no_check=args.no_check)
    result = checked_forces(doc, path.parent, opts, args.resolution, args.dimension)
    result["seconds"] = time.perf_counter() - t0
    if args.json:
        json.dump(result, sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        _print_table(result)
    return 0


def _print_table(r):
    out = sys.stdout
    out.write(f"model: {r['model']} ({r['reason']}); method: {r['method']}; {r['dofs']} dofs; {r['seconds']:.2f} s\n")
    if r.get("check"):
        c = r["check"]
        out.write(f"refinement check: resolution {c['resolution'][0]:g} -> {c['resolution'][1]:g}, max change "
                  f"{c['max_change']:.3g} {r['units']} (tolerance {c['tolerance']:g} x {c['scale']:.3g})\n")
    out.write(f"{'body':>16} {'Fx':>12} {'Fy':>12} {'Fz':>12}   [{r['units']}]\n")
    for b in r["bodies"]:
        out.write(f"{b['kind'] + ' ' + str(b['index']):>16} " + " ".join(f"{x:12.5g}" for x in b["force"]) + "\n")
    for s in r["beads"]:
        out.write(f"bead {s['index']}: F_support = {s['F_support']:.5g}\n")
    for c in r["contacts"]:
        out.write(f"contact ({c['i']}, {c['j']}): F0 = {c['F0']:.5g}\n")
    if "F0_infinite" in r:
        seq = ", ".join(f"{s['F0']:.4g} N @ {s['gap'] * 1e6:.3g} um" for s in r["F0_infinite_protocol"]["sequence"])
        out.write(f"infinite chain (two-cell shrinking gap): F0 = {r['F0_infinite']:.5g} ({seq})\n")

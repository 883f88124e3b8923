"""Force stage shared by ``magran forces`` and ``magran run``: scene -> mesh -> field -> forces -> loads.

Pipeline: scene (``[layout]`` or explicit ``[[magnets]]``/``[[beads]]``, optional ``[model]``,
``[external]``, ``[forces]``) -> mesh -> field (FEM, Newton for B-H laws) -> Maxwell-stress
forces (:mod:`magnetics.forces`) -> loads (:mod:`magnetics.loads`), with a mesh-refinement check
(:func:`checked_forces`). See :mod:`pipelines.commands.forces` for the ``[forces]`` keys.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

FORCES_KEYS = ("method", "tolerance", "check", "refine", "contact_refinement", "gravity", "infinite", "infinite_gaps")
DEFAULT_INFINITE_GAPS = (1e-4, 1e-5, 1e-6, 0.0)

def forces_options(doc, *, method=None, tolerance=None, no_check=False):
    """Validated ``[forces]`` options (CLI overrides: method, tolerance, no_check)."""
    from pipelines.scene_io import check_keys, choice

    sec = doc.get("forces", {})
    check_keys(sec, FORCES_KEYS, "forces")
    method = method or choice(sec.get("method", "volume"), ("volume", "shell", "surface"), "forces.method")
    tol = tolerance if tolerance is not None else float(sec.get("tolerance", 0.02))
    if not (tol > 0 and math.isfinite(tol)):
        raise ValueError(f"forces.tolerance = {tol!r}: must be > 0")
    refine = float(sec.get("refine", 1.5))
    if not refine > 1.0:
        raise ValueError(f"forces.refine = {refine!r}: the check needs a finer mesh (> 1)")
    cref = float(sec.get("contact_refinement", 32.0))
    if not cref >= 1.0:
        raise ValueError(f"forces.contact_refinement = {cref!r}: must be >= 1")
    check = bool(sec.get("check", True)) and not no_check
    gravity = sec.get("gravity", False)
    if not isinstance(gravity, bool):
        raise ValueError(f"forces.gravity = {gravity!r}: must be true or false")
    infinite = sec.get("infinite", False)
    if not isinstance(infinite, bool):
        raise ValueError(f"forces.infinite = {infinite!r}: must be true or false")
    from pipelines.quantities import parse_quantity
    gaps = sec.get("infinite_gaps", list(DEFAULT_INFINITE_GAPS))
    if not isinstance(gaps, list) or len(gaps) < 2:
        raise ValueError(f"forces.infinite_gaps = {gaps!r}: give at least two bead gaps, decreasing (e.g. [\"10 um\", \"1 um\", 0])")
    gaps = [parse_quantity(g, "length", key=f"forces.infinite_gaps[{k}]") for k, g in enumerate(gaps)]
    if any(g < 0 for g in gaps) or any(b >= a for a, b in zip(gaps, gaps[1:])):
        raise ValueError(f"forces.infinite_gaps = {gaps!r}: gaps must be >= 0 and strictly decreasing")
    from pipelines.materials import scene_bead_material

    return {"method": method, "tolerance": tol, "bead_density": scene_bead_material(doc).rho, "refine": refine, "contact_refinement": cref, "check": check,
            "gravity": gravity, "infinite": infinite, "infinite_gaps": gaps}


def prepare_scene(doc: dict, base_dir: Path):
    """Expand the layout, pull the B-H laws out of the bead tables and parse the geometry.

    Returns ``(geometry_scene, bead_laws, layout)`` where ``bead_laws`` maps bead name -> law.
    """
    from magnetics.bh import bh_from_spec
    from pipelines.geometry_scene import parse_geometry
    from pipelines.layout import apply_layout

    doc, layout = apply_layout(doc)
    laws = {}
    beads = []
    for i, b in enumerate(doc.get("beads", []) or []):
        b = dict(b)
        if "bh" in b:
            if "mu_r" in b:
                raise ValueError(f"beads[{i}]: give either mu_r (linear) or bh (nonlinear curve), not both")
            laws[str(b.get("name", f"bead{i}"))] = bh_from_spec(b.pop("bh"), base_dir)
        beads.append(b)
    doc = dict(doc)
    doc["beads"] = beads
    doc.pop("forces", None)
    scene = parse_geometry(doc)
    for name in laws:
        if name not in [b.body.name for b in scene.beads]:
            raise ValueError(f"bead {name!r} with a B-H law is not in the scene")
    return scene, laws, layout


def contacts_of(scene, layout):
    """Bead-bead contacts: the layout's graph, or (explicit beads) every pair closer than 1 % of the smaller radius."""
    if layout is not None:
        return list(layout.contacts)
    c = np.array([b.body.center for b in scene.beads])
    r = np.array([b.body.diameter / 2 for b in scene.beads])
    pairs = []
    for i in range(len(c)):
        for j in range(i + 1, len(c)):
            gap = np.linalg.norm(c[i] - c[j]) - r[i] - r[j]
            if gap < -1e-9 * min(r[i], r[j]):
                raise ValueError(f"beads {scene.beads[i].body.name!r} and {scene.beads[j].body.name!r} overlap "
                                 f"(centre distance {np.linalg.norm(c[i] - c[j]):.6g} m < {r[i] + r[j]:.6g} m)")
            if gap < 0.01 * min(r[i], r[j]):
                pairs.append((i, j))
    return pairs


def compute_forces(scene, laws, layout, opts, resolution: float | None = None, dimension: str | None = None,
                   keep_solution: bool = False):
    """One field solve and every force/load derived from it (plain dict; ``keep_solution`` adds the
    :class:`magnetics.fem.FieldSolution` under ``"solution"`` for figures/VTU)."""
    from magnetics.fem import SoftMagnetic, choose_model, solve_field
    from magnetics.forces import body_force, view_from_solution
    from magnetics.loads import contact_loads, support_loads
    from meshes.builders import build_mesh
    from pipelines.geometry_scene import field_inputs

    contacts = contacts_of(scene, layout)  # validates bead overlaps before any meshing
    bodies, mats, B_applied = field_inputs(scene)
    for name, law in laws.items():
        mats[name] = SoftMagnetic(law, name=name)
    model = dimension or scene.model.dimension
    if model == "auto":
        model, reason = choose_model(bodies, mats, B_applied)
    else:
        reason = f"dimension = {model!r} requested"
    res = resolution if resolution is not None else scene.model.resolution
    t0 = time.perf_counter()
    sm = build_mesh(bodies, model, resolution=res, kelvin=(scene.model.boundary == "kelvin"),
                    outer_radius=scene.model.outer_radius, contact_refinement=opts["contact_refinement"])
    sol = solve_field(sm, mats, B_applied=B_applied, order=scene.model.order, boundary=scene.model.boundary,
                      reason=reason)
    view = view_from_solution(sol)
    method = opts["method"]
    forces = [body_force(view, k, method) for k in range(len(view.body_labels))]
    bead_pos = [view.body_index(("bead", i)) for i in range(len(scene.beads))]
    bead_F = np.array([forces[p].force for p in bead_pos]).reshape(-1, 3)
    masses = None
    if opts["gravity"]:
        rho = opts["bead_density"]
        masses = [rho * math.pi / 6 * b.body.diameter ** 3 for b in scene.beads]
    normals = (0.0, 1.0, 0.0)
    sup = support_loads(bead_F, normals=normals, masses=masses) if len(bead_F) else []
    centers = np.array([b.body.center for b in scene.beads]).reshape(-1, 3)

    def force_on_set(beads):
        return body_force(view, [("bead", i) for i in beads], method).force

    cl = contact_loads(centers, contacts, force_on_set) if contacts else []
    if model == "axisym":
        for L in cl:
            if abs(L.direction[1]) < 0.999:
                raise ValueError("contact loads between beads side by side need the 3D model (set [model] dimension = \"3d\")")
    out = {
        "model": model, "reason": reason, "method": method, "resolution": res,
        "dofs": int(sol.dofs), "elements": int(sol.mesh.t.shape[1]),
        "newton_iterations": int(sol.info.get("nonlinear_iterations", 0) or 0),
        "seconds": time.perf_counter() - t0,
        "units": "N per metre of depth" if model == "planar" else "N",
        "bodies": [{"kind": lab[0], "index": int(lab[1]), "name": n, "force": f.force.tolist(), "touching": f.touching}
                   for lab, n, f in zip(view.body_labels, [b.name for b in sm.bodies], forces)],
        "beads": [{"index": s.index, "F_support": s.F_support, "magnetic": s.magnetic, "weight": s.weight} for s in sup],
        "contacts": [{"i": L.i, "j": L.j, "F0": L.F0} for L in cl],
    }
    if keep_solution:
        out["solution"] = sol
    return out


def infinite_chain_F0(doc, base_dir, opts, resolution, dimension):
    """F0 of the infinite chain by the thesis' two-cell shrinking-gap protocol.

    Two cells of the scene's chain layout (same templates) are brought together through the
    gaps ``opts["infinite_gaps"]`` (last usually 0 = touching); F0 is the pull between them. The
    protocol has converged when the last two gaps give F0 within ``tolerance``; otherwise (e.g.
    a linear mu_r, whose F0 grows without bound as the gap closes) ForceNotConvergedError.
    """
    from magnetics.forces import ForceNotConvergedError

    lay = doc.get("layout")
    if not isinstance(lay, dict) or lay.get("kind", "chain") != "chain":
        raise ValueError("forces.infinite = true needs a [layout] with kind = \"chain\" (the two-cell protocol)")
    seq = []
    for gap in opts["infinite_gaps"]:
        d = dict(doc)
        d["layout"] = dict(lay, count=2, bead_gap=gap)
        d.pop("magnets", None)
        d.pop("beads", None)
        scene, laws, layout = prepare_scene(d, base_dir)
        o = dict(opts)
        if gap > 0:
            from meshes.geometry import Sphere
            L = min(b.radius if isinstance(b, Sphere) else b.min_dimension for b in scene.bodies)
            h_body = L / (4.0 * resolution)
            o["contact_refinement"] = max(opts["contact_refinement"], h_body / (0.5 * gap))
        r = compute_forces(scene, laws, layout, o, resolution, dimension)
        seq.append({"gap": gap, "F0": r["contacts"][0]["F0"], "seconds": r["seconds"]})
    a, b = seq[-2]["F0"], seq[-1]["F0"]
    if not abs(a - b) <= opts["tolerance"] * max(abs(a), abs(b)):
        raise ForceNotConvergedError(
            f"two-cell F0 did not converge as the gap closes: {a:.4g} N at gap {seq[-2]['gap']:.3g} m, "
            f"{b:.4g} N at gap {seq[-1]['gap']:.3g} m (tolerance {opts['tolerance']:g}); a linear mu_r has no "
            "finite contact limit -- use bh = \"440C\"")
    return {"F0_infinite": b, "F0_infinite_protocol": {"method": "two-cell shrinking gap", "sequence": seq}}


def checked_forces(doc, base_dir, opts, resolution=None, dimension=None, keep_solution: bool = False):
    """Forces and loads of a scene with the mesh-refinement check of ``opts`` (and the infinite-chain
    F0 when ``opts["infinite"]``).

    The whole computation is repeated at ``refine`` x the resolution; if any force or load moves by
    more than ``tolerance`` x the largest one, :class:`magnetics.forces.ForceNotConvergedError` is
    raised instead of returning a number. Returns the finer (verified) result.
    """
    from magnetics.forces import ForceNotConvergedError

    scene, laws, layout = prepare_scene(doc, base_dir)
    res0 = resolution if resolution is not None else scene.model.resolution
    if not (res0 > 0):
        raise ValueError(f"resolution = {res0!r}: must be > 0")
    result = compute_forces(scene, laws, layout, opts, res0, dimension, keep_solution=keep_solution and not opts["check"])
    check = None
    if opts["check"]:
        fine = compute_forces(scene, laws, layout, opts, res0 * opts["refine"], dimension, keep_solution=keep_solution)
        a, b = _vector_of(result), _vector_of(fine)
        scale = float(np.max(np.abs(b))) if b.size else 0.0
        change = float(np.max(np.abs(a - b))) if b.size else 0.0
        worst = None
        if b.size:
            k = int(np.argmax(np.abs(a - b)))
            worst = _describe(fine, k)
        check = {"resolution": [res0, res0 * opts["refine"]], "max_change": change, "scale": scale,
                 "tolerance": opts["tolerance"]}
        if not (change <= opts["tolerance"] * scale):
            raise ForceNotConvergedError(
                f"forces did not converge under mesh refinement (resolution {res0:g} -> {res0 * opts['refine']:g}): "
                f"{worst} changed by {change:.3g} N, more than {opts['tolerance']:g} x {scale:.3g} N; "
                "beads in point contact with a linear mu_r are mesh-dependent (see docs/magnetics_forces.md): "
                "use bh = \"440C\" or a bead_gap")
        result = fine  # report the finer, verified numbers
    result["check"] = check
    if opts["infinite"]:
        result.update(infinite_chain_F0(doc, base_dir, opts, res0, dimension))
    return result


def _vector_of(result):
    v = [f for b in result["bodies"] for f in b["force"]]
    v += [c["F0"] for c in result["contacts"]]
    return np.array(v)


def _describe(result, k):
    nb = 3 * len(result["bodies"])
    if k < nb:
        b = result["bodies"][k // 3]
        return f"the {'xyz'[k % 3]} force on {b['kind']} {b['index']} ({b['name']})"
    c = result["contacts"][k - nb]
    return f"F0 of contact ({c['i']}, {c['j']})"

"""Accuracy and cost of the field stage API (magnetics.solve): tolerance asked -> error achieved
against a reference -> DOFs -> seconds, and the error bar reported next to the true error.

Cases
-----
A. 8 mm bead (mu = 700) touching a 4 x 10 mm B_r = 1.32 T magnet (mu_r 1.05), axisymmetric:
   force F. Reference 4.6955 N +- 0.0002 N, converged independently by scikit-fem (this code at
   resolution 8) and NGSolve P3 (issue "field stage speed", measured side by side).
B. Free chain in 3D: two touching 15.875 mm 440C beads (saturating curve), alternating
   4 x 10 mm B_r = 1.37 T magnets with their top faces 10 mm below the bead centres: F0 and
   F_support. Reference: the same code far finer (curved P2, quarter model, 62k / 132k / 245k
   DOFs: F0 = 1.0136 / 1.0144 / 1.0138 N, F = 0.5948 / 0.5955 / 0.5956 N) -- NOT an independent
   code; the straight-sided full model converges towards it from below (0.987, 0.994, 0.999 N).
C. Field of a 6 x 3 mm cylinder magnet (B_r = 1.32 T, mu_r = 1) at 60 probes >= 0.5 mm from its
   surface, against magpylib (independent closed form), axisymmetric and 3D.
D. Infinite chain: periodic-cell F0 (3D and planar) next to the two-bead F0 and the contact loads
   of finite chains (planar 5-21 beads; 3D 3-9 beads with --chains3d).
F. A 6-point B_r sweep of the free chain (--sweep-only adds it to an existing JSON; --sweep-cli
   times `magran sweep` as a user runs it, two dask workers, and writes the target summary).
E. Time per stage before (the README's first command as it ran before this work: full 3D model,
   straight P1, resolution 0.7, Newton re-assembled each step, no verification) and after (the
   default of solve_forces: verified to 1 %).

Writes benchmarks/results/field_stage.{json,png}. Run: python benchmarks/field_stage.py [--quick] [--chains3d]
The machine load (os.getloadavg) is stored with the timings: on a shared 2-core machine,
absolute times drift; ratios measured in the same run are what to compare.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from magnetics.accuracy import Accuracy  # noqa: E402
from magnetics.bh import builtin_bh  # noqa: E402
from magnetics.fem import PermanentMagnet, SoftMagnetic  # noqa: E402
from magnetics.solve import FieldModel, probe_field, solve_forces, solve_periodic_F0  # noqa: E402
from meshes import Cylinder, Sphere  # noqa: E402

OUT = ROOT / "benchmarks" / "results"
D = 15.875e-3
REF_BEAD_8MM = 4.6955
REF_FREE_F0, REF_FREE_F = 1.0140, 0.5956


def load():
    return round(os.getloadavg()[0], 2)


def free_chain(n=2, Br=1.37):
    law = builtin_bh("440C")
    bodies, mats = [], {}
    xs = [(i - (n - 1) / 2) * D for i in range(n)]
    for i, x in enumerate(xs):
        bodies.append(Cylinder(f"m{i}", (x, -5e-3, 0.0), (0.0, 1.0, 0.0), 4e-3, 10e-3))
        mats[f"m{i}"] = PermanentMagnet((0.0, Br * (-1) ** i, 0.0), 1.05)
    for i, x in enumerate(xs):
        bodies.append(Sphere(f"b{i}", (x, 10e-3, 0.0), D))
        mats[f"b{i}"] = SoftMagnetic(law)
    return bodies, mats, [(i, i + 1) for i in range(n - 1)]


def est_row(e, ref):
    return {"value": e.value, "error_estimate": e.error, "true_error": abs(e.value - ref), "converged": e.converged,
            "levels": [list(x) for x in e.levels], "method": e.method,
            "bar_covers_truth": bool(abs(e.value - ref) <= e.error)}


def case_bead(tols):
    m = Cylinder("m0", (0.0, -5e-3, 0.0), (0.0, 1.0, 0.0), 4e-3, 10e-3)
    b = Sphere("b0", (0.0, 4e-3, 0.0), 8e-3)
    mats = {"m0": PermanentMagnet((0.0, 1.32, 0.0), 1.05), "b0": SoftMagnetic(700.0)}
    rows = []
    for tol in tols:
        t = time.perf_counter()
        ft = solve_forces([m, b], mats, accuracy=Accuracy(tolerance=tol, accept_unconverged=True, max_dofs=400_000))
        dt = time.perf_counter() - t
        r = {"tolerance": tol, "dofs": ft.dofs, "seconds": dt, "load": load(), "timings": _t(ft),
             **est_row(ft.supports[0].F, REF_BEAD_8MM)}
        r["relative_true_error"] = r["true_error"] / REF_BEAD_8MM
        print("A", tol, f"{ft.supports[0].F}", f"true {r['relative_true_error']:.2%}", ft.dofs, f"{dt:.2f}s", flush=True)
        rows.append(r)
    return rows


def _t(ft):
    return {k: round(v, 3) for k, v in ft.timings.items() if k != "levels"}


def case_free_chain(tols):
    bodies, mats, contacts = free_chain()
    rows = []
    for tol in tols:
        t = time.perf_counter()
        ft = solve_forces(bodies, mats, contacts=contacts,
                          accuracy=Accuracy(tolerance=tol, accept_unconverged=True, max_dofs=600_000))
        dt = time.perf_counter() - t
        r = {"tolerance": tol, "dofs": ft.dofs, "seconds": dt, "load": load(), "timings": _t(ft),
             "symmetry": ft.symmetry_reason, "F0": est_row(ft.contacts[0].F0, REF_FREE_F0),
             "F_support": est_row(ft.supports[0].F, REF_FREE_F), "converged": ft.converged}
        print("B", tol, f"F0 {ft.contacts[0].F0}", f"F {ft.supports[0].F}", ft.dofs, f"{dt:.2f}s", flush=True)
        rows.append(r)
    return rows


def cylinder_probes(n=60):
    rng = np.random.default_rng(3)
    P = rng.uniform([-8e-3, -6e-3, -8e-3], [8e-3, 6e-3, 8e-3], (6000, 3))
    r = np.hypot(P[:, 0], P[:, 2])
    dr = np.maximum(r - 3e-3, 0.0)
    dy = np.maximum(np.abs(P[:, 1]) - 1.5e-3, 0.0)
    inside = (r < 3e-3) & (np.abs(P[:, 1]) < 1.5e-3)
    dist = np.where(inside, 0.0, np.hypot(dr, dy))
    keep = (dist >= 0.5e-3) & (np.linalg.norm(P, axis=1) < 8e-3)
    return P[keep][:n]


def case_field(tols_axi, tols_3d):
    import magpylib as magpy

    m = Cylinder("m0", (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 6e-3, 3e-3)
    mats = {"m0": PermanentMagnet((0.0, 1.32, 0.0), 1.0)}
    P = cylinder_probes()
    cyl = magpy.magnet.Cylinder(polarization=(0, 0, 1.32), dimension=(6e-3, 3e-3))
    Bref = cyl.getB(P[:, [0, 2, 1]])[:, [0, 2, 1]] * [1, 1, 1]
    Bref = np.column_stack([Bref[:, 0], Bref[:, 1], Bref[:, 2]])
    nref = np.linalg.norm(cyl.getB(P[:, [0, 2, 1]]), axis=1)
    rows = []
    for dim, tols in (("axisym", tols_axi), ("3d", tols_3d)):
        for tol in tols:
            t = time.perf_counter()
            fp = probe_field([m], mats, P, model=FieldModel(dimension=dim),
                             accuracy=Accuracy(field_tolerance=tol, accept_unconverged=True, max_dofs=400_000))
            dt = time.perf_counter() - t
            nB = np.linalg.norm(fp.B, axis=1)
            rel = np.abs(nB / nref - 1)
            rel_est = fp.error / nB
            r = {"model": dim, "tolerance": tol, "dofs": fp.dofs, "seconds": dt, "load": load(), "probes": len(P),
                 "max_true_error": float(rel.max()), "max_estimated_error": float(rel_est.max()),
                 "fraction_of_probes_covered": float(np.mean(np.abs(nB - nref) <= fp.error)),
                 "converged": bool(fp.converged), "levels": [list(x) for x in fp.levels], "reason": fp.reason}
            print("C", dim, tol, f"true max {rel.max():.3%} est max {rel_est.max():.3%}", fp.dofs, f"{dt:.2f}s",
                  flush=True)
            rows.append(r)
    return rows


def case_infinite(chains3d=False):
    out = {}
    bead = Sphere("b", (0.0, 10e-3, 0.0), D)
    mag = Cylinder("m", (0.0, -5e-3, 0.0), (0.0, 1.0, 0.0), 4e-3, 10e-3)
    mats = {"b": SoftMagnetic(builtin_bh("440C")), "m": PermanentMagnet((0.0, 1.37, 0.0), 1.05)}
    for dim in ("3d", "planar"):
        t = time.perf_counter()
        e = solve_periodic_F0(bead, [mag], mats, pitch=D, model=FieldModel(dimension=dim),
                              accuracy=Accuracy(tolerance=0.01, accept_unconverged=True, max_dofs=600_000))
        out[f"periodic_{dim}"] = {"seconds": time.perf_counter() - t, "load": load(), **e.as_dict()}
        print("D periodic", dim, e, flush=True)
    # planar finite chains at one fixed resolution (same discretisation for all lengths)
    from meshes import build_mesh
    from magnetics.fem import solve_field
    from magnetics.forces import body_force, view_from_solution

    prof = {}
    for n in (2, 5, 9, 13, 17, 21):
        bodies, mats_n, _ = free_chain(n)
        sm = build_mesh(bodies, "planar", resolution=2.36, kelvin=True, contact_refinement=32, curved=True)
        sol = solve_field(sm, mats_n)
        v = view_from_solution(sol)
        Fx = [body_force(v, ("bead", i)).force[0] for i in range(n)]
        prof[n] = [float(-sum(Fx[i + 1:])) for i in range(n - 1)]
        print("D planar chain", n, [round(f, 1) for f in prof[n]], flush=True)
    out["planar_chains_F0_profile_N_per_m"] = prof
    if chains3d:
        prof3 = {}
        for n in (3, 5, 7, 9):
            bodies, mats_n, contacts = free_chain(n)
            t = time.perf_counter()
            ft = solve_forces(bodies, mats_n, contacts=contacts,
                              accuracy=Accuracy(tolerance=0.02, accept_unconverged=True, max_dofs=400_000))
            prof3[n] = {"seconds": time.perf_counter() - t, "F0": [c.F0.as_dict() for c in ft.contacts]}
            print("D 3d chain", n, [f"{c.F0}" for c in ft.contacts], flush=True)
        out["chains_3d"] = prof3
    return out


def case_before_after():
    """Per-stage time of the README's free-chain field stage: before and after (same run)."""
    from meshes import build_mesh
    from magnetics.fem import solve_field
    from magnetics.forces import body_force, view_from_solution

    bodies, mats, contacts = free_chain()
    t0 = time.perf_counter()
    sm = build_mesh(bodies, "3d", resolution=0.7, kelvin=True, contact_refinement=32)
    t1 = time.perf_counter()
    sol = solve_field(sm, mats, order=1, newton="full")
    t2 = time.perf_counter()
    v = view_from_solution(sol)
    F0 = -body_force(v, ("bead", 1)).force[0]
    t3 = time.perf_counter()
    before = {"mesh": t1 - t0, "solve": t2 - t1, "forces": t3 - t2, "total": t3 - t0, "dofs": int(sol.dofs),
              "F0": float(F0), "true_error": abs(F0 - REF_FREE_F0) / REF_FREE_F0, "verified": False,
              "load": load(), "note": "full 3D model, straight P1, resolution 0.7, Newton re-assembled by "
              "scikit-fem each step (AMG set-up of this version, OCC distances of the mesher replaced)"}
    t = time.perf_counter()
    ft = solve_forces(bodies, mats, contacts=contacts)
    after = {**_t(ft), "wall": time.perf_counter() - t, "dofs_finest": ft.dofs, "F0": ft.contacts[0].F0.as_dict(),
             "true_error": abs(ft.contacts[0].F0.value - REF_FREE_F0) / REF_FREE_F0, "verified": ft.converged,
             "load": load(), "levels": ft.timings["levels"], "symmetry": ft.symmetry_reason}
    print("E before", {k: round(v, 2) if isinstance(v, float) else v for k, v in before.items()}, flush=True)
    print("E after", _t(ft), ft.contacts[0].F0, flush=True)
    return {"before": before, "after": after,
            "before_at_session_start_idle": {"mesh": 3.66, "solve": 3.98, "forces": 0.67, "dofs": 14275,
                                             "F0": 1.02184, "load": 0.05,
                                             "note": "commit 97bee24 (mesher with OCC distances, AMG with spectral "
                                                     "radius estimates, threaded BLAS), measured on the idle machine"}}


def case_sweep(points=6):
    """B_r sweep of the free chain from geometry (sequential, one process): time per point."""
    rows = []
    t_all = time.perf_counter()
    for Br in np.linspace(1.20, 1.45, points):
        bodies, mats, contacts = free_chain(Br=float(Br))
        t = time.perf_counter()
        ft = solve_forces(bodies, mats, contacts=contacts)
        rows.append({"B_r": float(Br), "seconds": time.perf_counter() - t, "load": load(),
                     "F0": ft.contacts[0].F0.as_dict(), "F_support": ft.supports[0].F.as_dict()})
        print("F", round(float(Br), 3), ft.contacts[0].F0, f"{rows[-1]['seconds']:.1f}s", flush=True)
    return {"points": rows, "total_seconds": time.perf_counter() - t_all}


def case_sweep_cli(points=6):
    """The same sweep as a user runs it: ``magran sweep`` on the README's scene, two dask workers,
    a fresh cache, the whole chain per point; wall time of the command and the field stage per point."""
    import shutil
    import subprocess
    import tempfile

    scene = ROOT / "examples" / "free_chain_B2.toml"
    with tempfile.TemporaryDirectory() as td:
        env = dict(os.environ, MAGRAN_CACHE=str(Path(td) / "cache"))
        out = Path(td) / "sweep"
        cmd = ["magran", "sweep", str(scene), "--set", f"layout.magnet.remanence=1.20:1.45:{points}", "--out", str(out),
               "-q"]
        l0 = load()
        t = time.perf_counter()
        subprocess.run(cmd, check=True, env=env, capture_output=True)
        wall = time.perf_counter() - t
        rows = []
        for f in sorted((out / "points").glob("*/result.json")):
            summ = json.loads(f.read_text())["summary"]
            rows.append({"field_s": summ["timings_s"]["field"], "F0": summ["loads"]["F0"]})
        shutil.rmtree(out, ignore_errors=True)
    return {"command": "magran sweep examples/free_chain_B2.toml --set layout.magnet.remanence=1.20:1.45:6",
            "workers": 2, "wall_s": wall, "load_start": l0, "load_end": load(), "points": rows}


def targets(res) -> dict:
    """The issue's targets next to what the results show (met or not, and by how much)."""
    out = {}
    g = res.get("G_free_chain_speed", {}).get("runs", {}).get("after")
    if g:
        best = min(r["wall"] for r in g)
        out["free-chain F0 verified to 1 % in < 5 s field-stage time, idle"] = {
            "measured_s": best, "load": min(r["load"] for r in g), "met": best < 5.0,
            "why_not": None if best < 5.0 else "two sequential levels (24.8k + 62.7k DOFs); the second level's solve "
                                               "(~3.9 s: basis and fixed assembly of the curved P2 model, 4 Newton "
                                               "steps of AMG-CG) alone is most of the budget"}
    sw = res.get("F_sweep_Br_cli")
    if sw:
        out["6-point B_r sweep of the free chain from geometry < 60 s on 2 cores"] = {
            "measured_s": sw["wall_s"], "load": sw["load_start"], "met": sw["wall_s"] < 60.0}
    peer = OUT / "peer_fem_1thread.json"
    if peer.exists():
        r = json.loads(peer.read_text()).get("ratios", {})
        a3 = {x["threshold"]: x for x in r.get("a_3d_max_error", [])}
        if 0.02 in a3:
            out["3D field of one magnet at 2 %, verified, < 3 s incl. meshing"] = {
                "measured_s": a3[0.02]["magran_verified_s"], "met": a3[0.02]["magran_verified_s"] < 3.0}
        for case, rows in r.items():
            worst = max((x["ratio_single_level"] for x in rows if x.get("ratio_single_level")), default=None)
            out[f"no slower than NGSolve at equal accuracy: {case}"] = {
                "worst_ratio_single_level": worst,
                "worst_ratio_verified": max((x["ratio_verified"] for x in rows if x.get("ratio_verified")), default=None),
                "met_single_level": worst is not None and worst <= 1.0}
    return out


_SPEED_SNIPPET = r"""
import json, os, time
from magnetics.accuracy import Accuracy
from magnetics.bh import builtin_bh
from magnetics.fem import PermanentMagnet, SoftMagnetic
from magnetics.solve import solve_forces
from meshes import Cylinder, Sphere
D = 15.875e-3
law = builtin_bh("440C")
b = [Cylinder("m0", (-D / 2, -5e-3, 0.0), (0.0, 1.0, 0.0), 4e-3, 10e-3),
     Cylinder("m1", (D / 2, -5e-3, 0.0), (0.0, 1.0, 0.0), 4e-3, 10e-3),
     Sphere("b0", (-D / 2, 10e-3, 0.0), D), Sphere("b1", (D / 2, 10e-3, 0.0), D)]
m = {"m0": PermanentMagnet((0.0, 1.37, 0.0), 1.05), "m1": PermanentMagnet((0.0, -1.37, 0.0), 1.05),
     "b0": SoftMagnetic(law), "b1": SoftMagnetic(law)}
c = [(0, 1)]
solve_forces(b[:1] + b[2:3], {k: m[k] for k in ("m0", "b0")}, accuracy=Accuracy(tolerance=0.2))  # imports
t = time.perf_counter()
ft = solve_forces(b, m, contacts=c)
wall = time.perf_counter() - t
print("JSON" + json.dumps({"wall": wall, "load": os.getloadavg()[0], "F0": ft.contacts[0].F0.as_dict(),
                           "timings": ft.timings}))
"""


def case_speed(repeats=3, compare_with=None):
    """The README's free-chain F0 (verified to 1 %), per stage, in fresh processes: this code and
    optionally another checkout of magran (``compare_with``, e.g. the previous main), interleaved
    so that both see the same machine load; the minimum over ``repeats`` is the figure of merit."""
    import subprocess

    codes = {"after": str(ROOT)}  # fresh processes: each imports the magran of its PYTHONPATH
    if compare_with:
        codes["before"] = str(Path(compare_with).resolve())
    runs = {k: [] for k in codes}
    for _ in range(repeats):
        for name, path in codes.items():
            env = dict(os.environ, PYTHONPATH=path)
            out = subprocess.run([sys.executable, "-c", _SPEED_SNIPPET], cwd=path, env=env, capture_output=True,
                                 text=True, check=True).stdout
            r = json.loads(out.split("JSON", 1)[1])
            runs[name].append(r)
            print("G", name, f"{r['wall']:.2f} s", f"load {r['load']:.2f}",
                  {k: round(v, 2) for k, v in r["timings"].items() if k != "levels"}, flush=True)
    best = {name: min(rr, key=lambda r: r["wall"]) for name, rr in runs.items()}
    return {"runs": runs, "best": best, "note": "min wall over repeats; 'before' = the checkout given by "
            "--compare-with (same scene, same solve_forces call)"}


def plot(res, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(16, 5))
    a = ax[0]
    pts = []
    for r in res["A_bead_on_magnet"]:
        pts.append(("A: 8 mm bead F (axisym)", r["error_estimate"], r["true_error"], "o"))
    for r in res["B_free_chain"]:
        pts.append(("B: free chain F0 (3D)", r["F0"]["error_estimate"], r["F0"]["true_error"], "s"))
        pts.append(("B: free chain F_support (3D)", r["F_support"]["error_estimate"], r["F_support"]["true_error"], "^"))
    seen = set()
    for lab, est, true, mk in pts:
        a.loglog(max(est, 1e-7), max(true, 1e-7), mk, ms=8, label=None if lab in seen else lab)
        seen.add(lab)
    lim = [1e-5, 1e-1]
    a.loglog(lim, lim, "k--", lw=1, label="bar = true error")
    a.set_xlabel("reported error bar (N)")
    a.set_ylabel("true error against the reference (N)")
    a.set_title("error bars vs true errors (below the line: bar covers)")
    a.legend(fontsize=8)
    a = ax[1]
    for key, mk, lab in (("A_bead_on_magnet", "o", "A bead F axisym"),):
        rr = res[key]
        a.loglog([r["seconds"] for r in rr], [r["relative_true_error"] for r in rr], mk + "-", label=lab)
    rr = res["B_free_chain"]
    a.loglog([r["seconds"] for r in rr], [r["F0"]["true_error"] / REF_FREE_F0 for r in rr], "s-", label="B free-chain F0 3D")
    for dim, mk in (("axisym", "v-"), ("3d", "D-")):
        rr = [r for r in res["C_field_probes"] if r["model"] == dim]
        a.loglog([r["seconds"] for r in rr], [r["max_true_error"] for r in rr], mk, label=f"C field probes {dim} (max of 60)")
    a.set_xlabel(f"wall time (s), load average {res.get('load_start')}-{res.get('load_end')} on 2 cores")
    a.set_ylabel("relative error achieved")
    a.set_title("accuracy vs cost (one point per tolerance asked)")
    a.legend(fontsize=8)
    a = ax[2]
    prof = res["D_infinite"]["planar_chains_F0_profile_N_per_m"]
    for n, f in prof.items():
        n = int(n)
        x = np.arange(len(f)) - (len(f) - 1) / 2
        a.plot(x, f, "o-", ms=3, label=f"{n} beads")
    a.axhline(res["D_infinite"]["periodic_planar"]["value"], color="k", ls="--", label="periodic cell (face stress)")
    a.set_xlabel("contact position from the chain centre")
    a.set_ylabel("F0 (N/m, planar)")
    a.set_title("planar chains: contact loads vs periodic-cell face load")
    a.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--chains3d", action="store_true")
    ap.add_argument("--replot", action="store_true", help="redraw the PNG from the JSON")
    ap.add_argument("--sweep-only", action="store_true", help="run only the B_r sweep (F) and add it to the JSON")
    ap.add_argument("--speed", action="store_true", help="run only the free-chain per-stage timing (G)")
    ap.add_argument("--compare-with", default=None, help="with --speed: another magran checkout to time alongside")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--sweep-cli", action="store_true", help="time `magran sweep` of the free chain (2 workers) and "
                    "add it and the target summary to the JSON")
    ap.add_argument("--targets", action="store_true", help="only recompute the target summary from the JSON files")
    args = ap.parse_args(argv)
    if args.speed:
        res = json.loads((OUT / "field_stage.json").read_text())
        res["G_free_chain_speed"] = case_speed(args.repeats, args.compare_with)
        (OUT / "field_stage.json").write_text(json.dumps(res, indent=1, default=float))
        return
    if args.sweep_only:
        res = json.loads((OUT / "field_stage.json").read_text())
        res["F_sweep_Br"] = case_sweep()
        (OUT / "field_stage.json").write_text(json.dumps(res, indent=1, default=float))
        return
    if args.sweep_cli or args.targets:
        res = json.loads((OUT / "field_stage.json").read_text())
        if args.sweep_cli:
            res["F_sweep_Br_cli"] = case_sweep_cli()
        res["targets"] = targets(res)
        (OUT / "field_stage.json").write_text(json.dumps(res, indent=1, default=float))
        print(json.dumps(res["targets"], indent=1))
        return
    if args.replot:
        plot(json.loads((OUT / "field_stage.json").read_text()), OUT / "field_stage.png")
        return
    OUT.mkdir(parents=True, exist_ok=True)
    res = {"load_start": load()}
    res["A_bead_on_magnet"] = case_bead([0.02, 0.01, 0.005] if args.quick else [0.02, 0.01, 0.005, 0.002, 0.001])
    res["B_free_chain"] = case_free_chain([0.02, 0.01] if args.quick else [0.02, 0.01, 0.005])
    res["C_field_probes"] = case_field([0.005, 0.002], [0.02] if args.quick else [0.02, 0.01])
    res["D_infinite"] = case_infinite(args.chains3d)
    res["E_before_after"] = case_before_after()
    res["load_end"] = load()
    (OUT / "field_stage.json").write_text(json.dumps(res, indent=1, default=float))
    plot(res, OUT / "field_stage.png")
    print("wrote", OUT / "field_stage.json")


if __name__ == "__main__":
    main()

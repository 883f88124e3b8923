"""Accuracy versus cost of the magnetic force methods (volume-weighted, shell, surface).

Cases
-----
axisym-contact   8 mm 440C bead (mu = 700) resting on one B1 magnet (the thesis' F = 4.7 N):
                 methods volume and shell (the surface method cannot enclose a touching bead),
                 P1 and P2, resolution sweep. Target: 1 % in < 5 s.
axisym-gap       the same bead 0.5 mm above the magnet: all three methods, so the facet-surface
                 integration (what a user of a commercial code reaches for) is compared side by
                 side with the volume methods.
3d-two-cell      two 15.875 mm beads on two alternating B1 magnets, 1 mm apart (the thesis'
                 two-cell model, F = 6.0-6.4 N): volume and shell, P1 and P2. Target: 3 % in < 2 min.

Error = |F - F_ref| / |F_ref| with F_ref the finest P2 volume run of the same case (its own
convergence is shown by the curve). Wall time = meshing + field solve + force, on this 2-core
machine. Writes ``benchmarks/results/force_accuracy.json`` and ``force_accuracy.png``.
Run: ``python benchmarks/force_accuracy.py [--quick]`` (~15 min full).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from magnetics.fem import PermanentMagnet, SoftMagnetic, solve_field  # noqa: E402
from magnetics.forces import body_force, view_from_solution  # noqa: E402
from meshes.builders import build_mesh  # noqa: E402
from meshes.geometry import Cylinder, Sphere  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
B1 = 1.32


def case_bodies(case):
    if case.startswith("axisym"):
        lift = 0.5e-3 if case == "axisym-gap" else 0.0
        bodies = [Cylinder("m0", (0, -5e-3, 0), (0, 1, 0), 4e-3, 10e-3), Sphere("b0", (0, 4e-3 + lift, 0), 8e-3)]
        mats = {"m0": PermanentMagnet((0, B1, 0)), "b0": SoftMagnetic(700.0)}
        return bodies, mats, "axisym", ("bead", 0), 1
    R, gap = 15.875e-3 / 2, 1e-3
    xs = (-R - gap / 2, R + gap / 2)
    bodies = [Cylinder("m0", (xs[0], -5e-3, 0), (0, 1, 0), 4e-3, 10e-3),
              Cylinder("m1", (xs[1], -5e-3, 0), (0, 1, 0), 4e-3, 10e-3),
              Sphere("b0", (xs[0], R, 0), 2 * R), Sphere("b1", (xs[1], R, 0), 2 * R)]
    mats = {"m0": PermanentMagnet((0, B1, 0)), "m1": PermanentMagnet((0, -B1, 0)),
            "b0": SoftMagnetic(700.0), "b1": SoftMagnetic(700.0)}
    return bodies, mats, "3d", ("bead", 1), 1


def run_point(case, res, order, methods):
    bodies, mats, model, target, comp = case_bodies(case)
    t0 = time.perf_counter()
    sm = build_mesh(bodies, model, resolution=res, kelvin=True)
    sol = solve_field(sm, mats, order=order)
    t_field = time.perf_counter() - t0
    v = view_from_solution(sol)
    out = []
    for m in methods:
        t1 = time.perf_counter()
        try:
            F = float(body_force(v, target, m).force[comp])
        except ValueError:
            continue
        out.append({"case": case, "resolution": res, "order": order, "method": m, "F": F, "dofs": int(sol.dofs),
                    "seconds": t_field + time.perf_counter() - t1})
    return out


def run(quick, cases=("axisym", "3d"), previous=None):
    # points of cases not re-run are kept from the previous JSON
    pts = [p for p in (previous or {}).get("points", []) if p["case"].split("-")[0] not in cases]
    log = lambda *a: print(*a, flush=True)  # noqa: E731
    axi_res = [0.5, 0.7, 1, 1.4, 2, 3, 4, 6, 8] if not quick else [0.5, 1, 2, 4]
    for case, methods in (("axisym-contact", ("volume", "shell")), ("axisym-gap", ("volume", "shell", "surface"))):
        if "axisym" not in cases:
            break
        for order in (1, 2):
            for res in axi_res:
                pts += run_point(case, res * (2 if order == 1 else 1), order, methods)
                log(pts[-1])
    d3 = {2: [0.4, 0.5, 0.7, 1.0, 1.3], 1: [0.7, 1.0, 1.4]} if not quick else {2: [0.5, 0.7], 1: [0.7, 1.0]}
    for order in (2, 1):
        for res in (d3[order] if "3d" in cases else []):
            pts += run_point("3d-two-cell", res, order, ("volume", "shell"))
            log(pts[-1])
    # references: finest P2 volume value per case
    ref = {}
    for case in {p["case"] for p in pts}:
        cand = [p for p in pts if p["case"] == case and p["order"] == 2 and p["method"] == "volume"]
        best = max(cand, key=lambda p: p["dofs"])
        ref[case] = best["F"]
    for p in pts:
        p["error"] = abs(p["F"] - ref[p["case"]]) / abs(ref[p["case"]])
    summary = {}
    for case, target, budget in (("axisym-contact", 0.01, 5.0), ("3d-two-cell", 0.03, 120.0)):
        ok = [p for p in pts if p["case"] == case and p["error"] <= target and p["F"] != ref[case]]
        fastest = min(ok, key=lambda p: p["seconds"]) if ok else None
        summary[case] = {"reference_F": ref[case], "target_error": target, "budget_s": budget,
                         "fastest_within_target": fastest,
                         "met": bool(fastest and fastest["seconds"] <= budget)}
    # surface vs volume at equal mesh (the user's alternative): error ratio
    ratios = []
    for p in pts:
        if p["case"] == "axisym-gap" and p["method"] == "surface":
            q = next(x for x in pts if x["case"] == p["case"] and x["order"] == p["order"]
                     and x["resolution"] == p["resolution"] and x["method"] == "volume")
            if q["error"] > 0:
                ratios.append({"order": p["order"], "resolution": p["resolution"], "surface_error": p["error"],
                               "volume_error": q["error"], "ratio": p["error"] / q["error"]})
    return {"points": pts, "reference": ref, "summary": summary, "surface_vs_volume": ratios}


def plot(out, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts = out["points"]
    cases = ["axisym-contact", "axisym-gap", "3d-two-cell"]
    titles = {"axisym-contact": "8 mm bead on B1 magnet (axisym, touching)",
              "axisym-gap": "8 mm bead 0.5 mm above magnet (axisym)",
              "3d-two-cell": "two 15.875 mm cells, alternating (3D)"}
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8))
    colors = {"volume": "C0", "shell": "C1", "surface": "C3"}
    for ax, case in zip(axes, cases):
        for m in ("volume", "shell", "surface"):
            for order, ls in ((1, "--"), (2, "-")):
                sel = sorted([p for p in pts if p["case"] == case and p["method"] == m and p["order"] == order],
                             key=lambda p: p["seconds"])
                sel = [p for p in sel if p["error"] > 0]
                if sel:
                    ax.loglog([p["seconds"] for p in sel], [p["error"] for p in sel], ls, marker="o", ms=4,
                              color=colors[m], label=f"{m} P{order}")
        tgt = out["summary"].get(case)
        if tgt:
            ax.axhline(tgt["target_error"], color="k", lw=0.8, ls=":")
            ax.axvline(tgt["budget_s"], color="k", lw=0.8, ls=":")
        ax.set_title(titles[case] + f"\nF_ref = {out['reference'][case]:.4g} N", fontsize=9)
        ax.set_xlabel("wall time: mesh + solve + force (s)")
        ax.set_ylabel("relative force error vs finest P2 volume run")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Force accuracy versus cost (dotted: target error and time budget)")
    fig.tight_layout()
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=120)
    os.replace(tmp, path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--plot-only", action="store_true")
    ap.add_argument("--cases", default="axisym,3d", help="families to (re)run; others are kept from the JSON")
    args = ap.parse_args(argv)
    RESULTS.mkdir(exist_ok=True)
    jpath = RESULTS / "force_accuracy.json"
    if args.plot_only:
        out = json.loads(jpath.read_text())
    else:
        t0 = time.perf_counter()
        prev = json.loads(jpath.read_text()) if jpath.exists() else None
        out = run(args.quick, tuple(args.cases.split(",")), prev)
        out["seconds_total"] = time.perf_counter() - t0
        tmp = jpath.with_suffix(".tmp.json")
        tmp.write_text(json.dumps(out, indent=1))
        os.replace(tmp, jpath)
    plot(out, RESULTS / "force_accuracy.png")


if __name__ == "__main__":
    main()

"""Disorder ensembles of time-domain runs: random per-contact F0, averaged 2D-FFT dispersion map.

``python -m pipelines.ensemble SCENE --out DIR [--runs N --spread 0.15N --seed 1 --workers 2]``
or the scene's ``[ensemble]`` table:

.. code-block:: toml

    [ensemble]
    runs = 100
    spread = "0.15 N"          # around the scene's loads.F0 (a scalar)
    distribution = "uniform"   # uniform (F0 +- spread) | normal (std = spread, truncated at 3 std)
    seed = 1
    workers = 2

Each run is the scene with ``loads.F0`` replaced by one draw of per-contact loads
(:func:`dynamics.analysis.ensemble.random_contact_loads`, reproducible per run index). Workers
return only the map (a few MB), never the time series. Outputs: ``ensemble_map.png`` (averaged
map with the analytic branches for F0 - spread, F0, F0 + spread), ``ensemble.json``.
"""
from __future__ import annotations

import argparse
import copy
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from dynamics.analysis import dispersion_map
from dynamics.analysis.ensemble import average_maps, random_contact_loads

from .quantities import parse_quantity
from .scene_io import check_keys, load_toml

ENSEMBLE_KEYS = ("runs", "spread", "distribution", "seed", "workers")


def parse_ensemble_section(section: Mapping[str, Any]) -> dict:
    """Validate ``[ensemble]`` (SI)."""
    check_keys(section, ENSEMBLE_KEYS, "ensemble")
    runs = section.get("runs", 100)
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise ValueError(f"ensemble.runs = {runs!r}: an integer >= 1")
    seed = section.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"ensemble.seed = {seed!r}: an integer >= 0")
    workers = section.get("workers", 2)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"ensemble.workers = {workers!r}: an integer >= 1")
    dist = section.get("distribution", "uniform")
    if dist not in ("uniform", "normal"):
        raise ValueError(f"ensemble.distribution = {dist!r}: choose uniform or normal")
    spread = parse_quantity(section.get("spread", 0.0), "force", key="ensemble.spread")
    return {"runs": runs, "seed": seed, "workers": workers, "distribution": dist, "spread": spread}


def _map_options(scene) -> dict:
    from .analysis_stage import parse_analysis_section

    sec = dict(scene.get("analysis", {}))
    opts = parse_analysis_section(sec) if sec else parse_analysis_section({})
    m = opts.get("dispersion_map") or {"time_window": "hann", "space_window": "hann", "time_padding": 2.0,
                                       "space_padding": 8.0, "f_max": None, "db_range": 40.0}
    return {"variable": opts["variable"] or "velocity", "dof": opts["dof"] if isinstance(opts["dof"], str) else None,
            "beads": opts["beads"], "map": m}


def _one_run(args):
    """Worker: run the scene with the given per-contact loads, return the map amplitude (float32)."""
    scene, loads, mopts = args
    from .simulate_scene import run_simulation

    sc = copy.deepcopy(scene)
    sc["loads"] = dict(sc["loads"], F0=[float(x) for x in loads])
    sc.pop("analysis", None)
    sc.pop("ensemble", None)
    ds, summary = run_simulation(sc)
    dof = mopts["dof"] or str(ds["dof"].values[0])
    m = mopts["map"]
    dm = dispersion_map(ds, variable=mopts["variable"], dof=dof, beads=mopts["beads"], time_window=m["time_window"],
                        space_window=m["space_window"], time_padding=m["time_padding"],
                        space_padding=m["space_padding"], f_max_hz=m["f_max"])
    return dm.frequency_hz, dm.wavenumber_rad_m, dm.amplitude.astype(np.float32), dm.spacing_m, \
        dm.frequency_resolution_hz, dm.wavenumber_resolution_rad_m, float(summary.get("seconds", 0.0))


def run_ensemble(scene: Mapping[str, Any], out_dir, *, runs: int | None = None, spread_N: float | None = None,
                 seed: int | None = None, workers: int | None = None, distribution: str | None = None,
                 plots: bool = True) -> dict:
    """Run the disorder ensemble of ``scene`` and write the averaged map.

    Returns the ensemble summary (also written to ``ensemble.json``).
    """
    from dynamics.analysis.dispersion_map import DispersionMap
    from dynamics.analysis.plots import plot_dispersion_map, save_figure

    from .analysis_stage import AnalysisContext, chain_branches

    ens = parse_ensemble_section(scene.get("ensemble", {}))
    for k, v in (("runs", runs), ("spread", spread_N), ("seed", seed), ("workers", workers),
                 ("distribution", distribution)):
        if v is not None:
            ens[k] = v
    lay = scene.get("layout") or {}
    loads = scene.get("loads") or {}
    if "F0" not in loads:
        raise ValueError("the ensemble needs loads.F0 (the mean bead-bead load, a scalar)")
    F0 = loads["F0"]
    if isinstance(F0, list):
        raise ValueError("loads.F0 must be a scalar mean for an ensemble (the per-contact values are drawn)")
    F0 = parse_quantity(F0, "force", key="loads.F0")
    if lay.get("kind", "chain") != "chain":
        n_contacts = int(lay.get("count", 0)) - 1
    else:
        n_contacts = int(lay.get("count", 0)) - 1
    if n_contacts < 1:
        raise ValueError(f"layout.count = {lay.get('count')!r}: the ensemble needs a chain of at least 2 beads")
    all_loads = random_contact_loads(n_contacts, F0, ens["spread"], ens["runs"], seed=ens["seed"],
                                     distribution=ens["distribution"])
    mopts = _map_options(scene)
    jobs = [(dict(scene), all_loads[i], mopts) for i in range(ens["runs"])]
    t0 = time.perf_counter()
    if ens["workers"] == 1:
        results = [_one_run(j) for j in jobs]
    else:
        with ProcessPoolExecutor(max_workers=ens["workers"]) as pool:
            results = list(pool.map(_one_run, jobs, chunksize=max(1, ens["runs"] // (4 * ens["workers"]))))
    wall = time.perf_counter() - t0
    maps = [DispersionMap(r[0], r[1], r[2].astype(float), r[3], r[4], r[5]) for r in results]
    em = average_maps(maps)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = {"runs": ens["runs"], "F0_mean_N": F0, "F0_spread_N": ens["spread"], "distribution": ens["distribution"],
               "seed": ens["seed"], "workers": ens["workers"], "wall_seconds": wall,
               "simulate_seconds_total": float(sum(r[6] for r in results)),
               "loads_first_run_N": [float(x) for x in all_loads[0]],
               "loads_checksum": float(np.round(all_loads.sum(), 9))}
    fp, kp = em.mean.peak()
    summary["peak_hz"], summary["peak_k_rad_m"] = fp, kp
    if plots:
        radius = 0.5 * parse_quantity(lay.get("diameter", 15.875e-3), "length", key="layout.diameter")
        ctx = AnalysisContext(spacing_m=2 * radius, radius_m=radius)
        mat = lay.get("material") or (lay.get("bead") or {}).get("material")
        dof = mopts["dof"] or "ux"
        from .analysis_stage import _PLANE_OF

        plane = _PLANE_OF.get(dof, ("sagittal", "ux"))[0]
        branches = []
        for f0 in (F0 - ens["spread"], F0, F0 + ens["spread"]) if ens["spread"] > 0 else (F0,):
            cd = chain_branches(ctx, {"material": mat, "spacing": 2 * radius}, F0=f0)
            pd = cd.planes[plane]
            branches.append((pd.k, pd.f_hz, pd.polarisation))
        fig = plot_dispersion_map(em.mean, branches=branches, db_range=mopts["map"]["db_range"],
                                  title=f"{ens['runs']} runs, F0 = {F0:g} +- {ens['spread']:g} N ({ens['distribution']}), "
                                        f"power-averaged map of {dof}\nanalytic: F0 (thick), F0 - spread and F0 + spread (thin)")
        save_figure(fig, out / "ensemble_map.png")
        summary["png"] = "ensemble_map.png"
    tmp = out / "ensemble.json.part"
    tmp.write_text(json.dumps(summary, indent=2))
    os.replace(tmp, out / "ensemble.json")
    return summary


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m pipelines.ensemble", description=__doc__.splitlines()[0])
    p.add_argument("scene")
    p.add_argument("--out", required=True)
    p.add_argument("--runs", type=int)
    p.add_argument("--spread", help="F0 spread, e.g. '0.15 N'")
    p.add_argument("--seed", type=int)
    p.add_argument("--workers", type=int)
    p.add_argument("--distribution", choices=("uniform", "normal"))
    a = p.parse_args(argv)
    try:
        scene = load_toml(a.scene)
        s = run_ensemble(scene, a.out, runs=a.runs, seed=a.seed, workers=a.workers, distribution=a.distribution,
                         spread_N=None if a.spread is None else parse_quantity(a.spread, "force", key="--spread"))
    except (ValueError, KeyError, ArithmeticError, FileNotFoundError) as exc:
        sys.stderr.write(f"ensemble: error: {' '.join(str(exc).split())}\n")
        return 2
    print(f"ensemble: {s['runs']} runs in {s['wall_seconds']:.3g} s -> {a.out}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

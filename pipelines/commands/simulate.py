"""``magran simulate SCENE.toml --out DIR``: time-domain response of a bead chain or network.

Writes ``timeseries.nc`` (xarray/NetCDF: displacement and velocity over time, bead, dof; every
parameter and the package version in the attributes), ``summary.json`` and
``spacetime.png`` (spatio-temporal map of the velocity along the drive). Output is first
written into a temporary directory beside ``DIR`` and renamed at the end, so a failed run never
leaves files that look complete.
"""
from __future__ import annotations

import json
from pathlib import Path

from ..outputs import atomic_directory, json_safe

NAME = "simulate"
HELP = "time-domain response of a chain/network to a drive (linear or Hertz-nonlinear)"


def add_arguments(parser) -> None:
    parser.add_argument("scene", help="scene file (TOML) with [layout], [loads], [drive], [simulate]")
    parser.add_argument("--out", required=True, help="output directory (created; replaced if it holds a previous run)")
    parser.add_argument("--no-plot", action="store_true", help="skip the spatio-temporal map")


def spacetime_map(ds, path, drive_direction: str = "x") -> None:
    """Save the spatio-temporal map of the velocity component along the drive (bead x time)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    dofs = list(ds.dof.values)
    want = "u" + drive_direction.strip().lstrip("+-").lower()
    comp = want if want in dofs else dofs[0]
    vel = ds.velocity.sel(dof=comp).values  # (time, bead)
    t_ms = ds.time.values * 1e3
    beads = ds.bead.values
    lim = float(np.percentile(np.abs(vel), 99.5)) or 1.0
    fig, ax = plt.subplots(figsize=(7, 5), dpi=120)
    im = ax.pcolormesh(np.arange(beads.size + 1) - 0.5, np.append(t_ms, t_ms[-1] + (t_ms[-1] - t_ms[-2] if t_ms.size > 1 else 1)),
                       vel, cmap="RdBu_r", vmin=-lim, vmax=lim, shading="flat")
    step = max(1, beads.size // 10)
    ax.set_xticks(np.arange(0, beads.size, step))
    ax.set_xticklabels([str(b) for b in beads[::step]])
    ax.set_xlabel("bead index")
    ax.set_ylabel("time (ms)")
    a = ds.attrs
    ax.set_title(f"{a.get('model')} model, {a.get('integrator')}, {a.get('dofs')} DOFs: velocity {comp}")
    fig.colorbar(im, ax=ax, label=f"velocity {comp} (m/s)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def run(args) -> int:
    from ..scene_io import load_toml
    from ..simulate_scene import run_simulation

    scene_path = Path(args.scene)
    scene = load_toml(scene_path)
    if "analysis" in scene:  # validate the wave-analysis section before the (long) run
        from ..analysis_stage import parse_analysis_section
        parse_analysis_section(scene["analysis"])
    ds, summary = run_simulation(scene, base_dir=scene_path.parent)
    out = Path(args.out)
    with atomic_directory(out) as tmp:
        ds.to_netcdf(tmp / "timeseries.nc")
        if not args.no_plot:
            spacetime_map(ds, tmp / "spacetime.png", str(scene.get("drive", {}).get("direction", "x")))
        if "analysis" in scene:  # wave analyses (pipelines.analysis_stage) write their files into tmp
            from ..analysis_stage import run_analysis
            summary = dict(summary, **run_analysis(ds, scene["analysis"], tmp, plots=not args.no_plot))
        summary = dict(summary, scene=str(scene_path), files=sorted(p.name for p in tmp.iterdir()) + ["summary.json"])
        (tmp / "summary.json").write_text(json.dumps(json_safe(summary), indent=2) + "\n")
    s = summary
    drift = s.get("energy_relative_drift")
    print(f"simulate: {s['model']} model, {s['integrator']} ({s['kernel']}), {s['dofs']} DOFs ({s['n_dofs']}), "
          f"dt = {s['dt']:.4g} s, {s['steps']} steps in {s['seconds']:.3g} s "
          f"({s['dof_steps_per_second']:.3g} DOF-steps/s)"
          + (f", energy drift {drift:.2e}" if drift is not None else "") + f" -> {out}")
    return 0

"""The whole chain in one call: magnet geometry -> field -> loads -> stiffnesses -> dispersion ->
time-domain response -> analyses -> report.

``run(scene, out)`` is what ``magran run SCENE.toml --out DIR`` calls. Stages:

1. **field** (only when loads must come from the magnets): mesh + magnetostatic FEM of the
   scene's bodies (``[[magnets]]``/``[[beads]]`` or ``[layout]``), forces on every body;
2. **loads**: F0 per bead-bead contact and F per bead on its support (SPEC §3 definitions), or
   the values of ``[loads]`` when given (a given value always wins over a computed one);
3. **dispersion** of the infinite chain from the representative loads (the infinite-chain F0
   when the force stage computed one, else the median contact load);
4. **simulate** (when ``[simulate]`` is present) with the per-contact loads;
5. **analysis** (when ``[analysis]`` is present).

Each stage's result is cached by a hash of the scene sections it reads
(:mod:`pipelines.cache`), so changing only ``[drive]`` re-uses the FEM. Everything is written
into a temporary directory beside ``out`` and renamed at the end: a failed or interrupted run
never leaves a directory that looks complete.
"""
from __future__ import annotations

import copy
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from . import __version__
from .cache import StageCache
from .materials import get_material, scene_bead_material
from .outputs import atomic_directory, json_safe
from .quantities import parse_quantity
from .scene_io import check_keys, choice, load_toml

SECTIONS = ("title", "model", "magnets", "beads", "external", "layout", "support", "loads", "drive", "simulate",
            "analysis", "forces")
SUPPORT_KEYS = ("kind", "roughness", "substrate_material", "gravity")
SUPPORT_KINDS = ("free", "magnets")


@dataclass
class Result:
    """What :func:`run` produced: the summary (as in summary.json), the output directory and the
    in-memory stage results (``dispersion``: ChainDispersion, ``dataset``: xarray.Dataset or None,
    ``forces``: the force-stage dict or None)."""

    out: Path
    summary: dict
    dispersion: Any = None
    dataset: Any = None
    forces: Any = None
    files: list = field(default_factory=list)


def _as_scene(scene, base_dir):
    if isinstance(scene, (str, Path)):
        p = Path(scene)
        return load_toml(p), (Path(base_dir) if base_dir is not None else p.parent), str(p)
    if not isinstance(scene, Mapping):
        raise ValueError(f"scene must be a TOML path or a mapping, got {type(scene).__name__}")
    return copy.deepcopy(dict(scene)), Path(base_dir or "."), None


def parse_support(scene: Mapping[str, Any]) -> dict:
    """The ``[support]`` section: ``kind = "free"`` (beads on soft rubber: no substrate springs)
    or ``"magnets"`` (beads resting on the magnets' faces: substrate springs from F); optional
    ``roughness`` (m, multi-asperity K~_S = F / lambda), ``substrate_material`` (default NdFeB),
    ``gravity`` (add the bead weight m g to F; default true for "magnets")."""
    sec = scene.get("support", {})
    check_keys(sec, SUPPORT_KEYS, "support")
    lay = scene.get("layout", {}) or {}
    default = "magnets" if str(lay.get("magnet_gap", "")).lower() == "contact" else "free"
    kind = choice(sec.get("kind", default), SUPPORT_KINDS, "support.kind")
    rough = sec.get("roughness")
    rough = None if rough is None else parse_quantity(rough, "length", key="support.roughness")
    if rough is not None and not rough > 0:
        raise ValueError(f"support.roughness = {sec['roughness']!r} is not allowed; must be > 0 m")
    sub = get_material(sec.get("substrate_material", "NdFeB")).name
    grav = sec.get("gravity", kind == "magnets")
    if not isinstance(grav, bool):
        raise ValueError(f"support.gravity = {grav!r} is not allowed; true or false")
    return {"kind": kind, "roughness": rough, "substrate_material": sub, "gravity": grav}


def _needs_field(scene) -> bool:
    loads = scene.get("loads") or {}
    if "F0" not in loads:
        return True
    return parse_support(scene)["kind"] == "magnets" and "F" not in loads


def validate_scene(scene: Mapping[str, Any], *, base_dir: str | Path = ".") -> dict:
    """Check every section up front (unknown keys, units, ranges, consistency) without running.

    Returns a small description (which stages will run). Raises ``ValueError`` naming the key.
    """
    check_keys(scene, SECTIONS, "scene")
    info = {"support": parse_support(scene)}
    has_bodies = bool(scene.get("magnets") or scene.get("beads") or scene.get("layout"))
    if not has_bodies:
        raise ValueError("the scene has no bodies: give [layout] or [[magnets]]/[[beads]]")
    needs_field = _needs_field(scene)
    if "layout" in scene:
        if needs_field:
            from .layout import expand_layout
            info["n_beads"] = len(expand_layout(scene["layout"]).beads)
        elif isinstance(scene["layout"].get("count"), int):
            info["n_beads"] = scene["layout"]["count"]
    info["stages"] = (["field"] if needs_field else []) + ["loads", "dispersion"]
    if needs_field:
        from . import magnetic_stage
        magnetic_stage.validate(scene, base_dir=base_dir)
    if "drive" in scene or "simulate" in scene:
        if "drive" not in scene or "simulate" not in scene:
            raise ValueError("give both [drive] and [simulate] for a time-domain run (one of them is missing)")
        from .simulate_scene import DRIVE_KEYS, simulation_options
        check_keys(scene["drive"], DRIVE_KEYS, "drive")
        sim = dict(scene["simulate"])
        count = sim.pop("count", None)
        if count is not None:
            if isinstance(count, bool) or not isinstance(count, int) or count < 2:
                raise ValueError(f"simulate.count = {count!r} is not allowed; an integer >= 2 (beads of the simulated chain)")
            if (scene.get("layout") or {}).get("kind", "chain") != "chain":
                raise ValueError("simulate.count is only allowed for layout.kind = 'chain'")
            info["n_beads"] = count
        simulation_options(sim)
        drv = scene["drive"]
        n = info.get("n_beads")
        bead = drv.get("bead")
        if bead is not None and n is not None and not (0 <= int(bead) < n):
            raise ValueError(f"drive.bead = {bead!r} does not exist; the scene has beads 0..{n - 1}")
        info["stages"].append("simulate")
    if "analysis" in scene:
        if "simulate" not in scene:
            raise ValueError("[analysis] needs a time-domain run: add [drive] and [simulate]")
        from .analysis_stage import parse_analysis_section
        parse_analysis_section(scene["analysis"])
        info["stages"].append("analysis")
    return info


# --------------------------------------------------------------------------- stages
def _bead_radius(scene, forces=None):
    lay = scene.get("layout")
    if lay and "diameter" in lay:
        return 0.5 * parse_quantity(lay["diameter"], "length", key="layout.diameter")
    beads = scene.get("beads") or []
    if beads and "diameter" in beads[0]:
        return 0.5 * parse_quantity(beads[0]["diameter"], "length", key="beads[0].diameter")
    raise ValueError("cannot tell the bead diameter: give layout.diameter or beads[0].diameter")


def loads_stage(scene, forces, support) -> dict:
    """Combine given ``[loads]`` and computed forces into per-contact/per-bead loads (N)."""
    given = scene.get("loads") or {}
    out = {"source": {}}
    if forces is not None:
        out["F0_per_contact"] = [c["F0"] for c in forces["contacts"]]
        out["contacts"] = [[c["i"], c["j"]] for c in forces["contacts"]]
        out["F_per_bead"] = [b["F_support"] for b in forces["beads"]]
        out["F0_infinite"] = forces.get("F0_infinite")
    if "F0" in given:
        v = given["F0"]
        vals = [parse_quantity(x, "force", key="loads.F0") for x in v] if isinstance(v, list) else parse_quantity(v, "force", key="loads.F0")
        out["F0_per_contact"] = vals if isinstance(vals, list) else None
        out["F0_given"] = vals
        out["source"]["F0"] = "scene"
    else:
        out["source"]["F0"] = "fem"
    if support["kind"] == "magnets":
        if "F" in given:
            v = given["F"]
            vals = [parse_quantity(x, "force", key="loads.F") for x in v] if isinstance(v, list) else parse_quantity(v, "force", key="loads.F")
            out["F_given"] = vals
            out["F_per_bead"] = vals if isinstance(vals, list) else None
            out["source"]["F"] = "scene"
        else:
            out["source"]["F"] = "fem"
    if not out.get("F0_per_contact") and "F0_given" not in out:
        raise ValueError("no bead-bead contact to take F0 from: give [layout] with count >= 2 (touching beads) "
                         "or loads.F0")
    # representative values for the infinite chain
    if "F0_given" in out and not isinstance(out["F0_given"], list):
        F0 = out["F0_given"]
    elif out.get("F0_infinite"):
        F0 = out["F0_infinite"]
    else:
        F0 = float(np.median(out["F0_per_contact"]))
    out["F0"] = float(F0)
    if support["kind"] == "magnets":
        if "F_given" in out and not isinstance(out["F_given"], list):
            out["F"] = float(out["F_given"])
        else:
            out["F"] = float(np.median(out["F_per_bead"]))
    else:
        out["F"] = 0.0
    bad = [x for x in np.atleast_1d(out.get("F0_per_contact") or out["F0"]) if not x > 0]
    if bad or not out["F0"] > 0:
        raise ValueError(f"bead-bead load F0 = {bad[0] if bad else out['F0']!r} N is not positive: the beads are not "
                         "held together (aligned magnets or too large a gap); such a chain has no linear contact stiffness")
    if support["kind"] == "magnets" and not out["F"] > 0:
        raise ValueError(f"bead-support load F = {out['F']!r} N is not positive: the beads are not pressed onto the magnets")
    return out


def dispersion_stage(scene, loads, support):
    from dynamics.dispersion import chain_dispersion
    from dynamics.structures import ChainStiffness

    mat = scene_bead_material(scene)
    R = _bead_radius(scene)
    sub = get_material(support["substrate_material"])
    gl = scene.get("loads") or {}
    torsion = gl.get("torsion", "lubkin")
    rough = support["roughness"]
    if rough is None and "roughness" in gl:
        rough = parse_quantity(gl["roughness"], "length", key="loads.roughness")
    F = loads["F"] if support["kind"] == "magnets" else None
    st = ChainStiffness.from_loads(loads["F0"], R, mat.E, mat.nu, F=F, E_substrate=sub.E, nu_substrate=sub.nu,
                                   torsion=torsion, roughness=rough)
    return chain_dispersion(st, R, mat.rho, n_k=1001)


def extend_profile(values, n: int) -> list:
    """Stretch a load profile computed on a short chain to ``n`` entries.

    The first and last halves of ``values`` (the end effects seen by the field stage) are kept at
    the ends; the middle value (the interior of the chain) fills the rest. ``n`` smaller than
    ``len(values)`` is an error.
    """
    v = list(values)
    if n < len(v):
        raise ValueError(f"cannot shorten a load profile of {len(v)} values to {n}")
    if n == len(v):
        return v
    h = len(v) // 2
    mid = v[h] if len(v) % 2 else 0.5 * (v[h - 1] + v[h])
    return v[:h] + [mid] * (n - 2 * h) + v[len(v) - h:]


def _simulation_scene(scene, loads, support):
    """The scene handed to the time-domain stage: [loads] filled with the per-contact values.

    ``simulate.count`` (optional) simulates a longer chain than the one whose field was solved:
    the load profile is extended by :func:`extend_profile` (end effects kept at both ends).
    """
    sim = copy.deepcopy(dict(scene))
    sim_sec = dict(sim["simulate"])
    count = sim_sec.pop("count", None)
    sim["simulate"] = sim_sec
    lay = dict(sim.get("layout") or {})
    n = int(count or lay.get("count", 0))
    if count is not None:
        lay["count"] = n
    sim["layout"] = lay
    given = dict(scene.get("loads") or {})
    given.pop("F", None)
    F0 = loads["F0_per_contact"] if loads.get("F0_per_contact") else loads["F0"]
    given["F0"] = extend_profile(F0, n - 1) if isinstance(F0, list) and count else F0
    if support["kind"] == "magnets":
        F = loads["F_per_bead"] if loads.get("F_per_bead") else loads["F"]
        given["F"] = extend_profile(F, n) if isinstance(F, list) and count else F
        given.setdefault("substrate_material", support["substrate_material"])
        if support["roughness"] is not None:
            given["roughness"] = support["roughness"]
    sim["loads"] = given
    return sim


def _sections(scene, names):
    return {k: scene.get(k) for k in names}


def run(scene, out, *, base_dir=None, progress: bool = True, cache: StageCache | None = None,
        cache_dir=None, report: bool = True) -> Result:
    """Run a scene end to end and write its outputs into ``out`` (see module docstring).

    Parameters
    ----------
    scene : str | Path | Mapping
        Scene file or already-parsed scene.
    out : str | Path
        Output directory (replaced when it holds a previous run).
    base_dir : path, optional
        Where relative file names of the scene are resolved (default: the scene file's folder).
    progress : bool
        Show a progress display of the stages on stderr.
    cache : StageCache, optional
        Stage cache; default ``StageCache(cache_dir)``.
    """
    t_start = time.perf_counter()
    scene, base, scene_name = _as_scene(scene, base_dir)
    info = validate_scene(scene, base_dir=base)
    support = info["support"]
    cache = cache or StageCache(cache_dir)
    out = Path(out)
    stages = info["stages"]
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(stages), desc="magran run", unit="stage", leave=False)
    timings = {}
    summary: dict[str, Any] = {"magran_version": __version__, "scene": scene_name, "title": scene.get("title"),
                               "stages": stages, "support": support}
    res = Result(out=out, summary=summary)

    def step(name):
        if bar is not None:
            bar.set_postfix_str(name)

    def done(name, t0):
        timings[name] = time.perf_counter() - t0
        if bar is not None:
            bar.update(1)

    try:
        with atomic_directory(out) as tmp:
            forces = None
            if "field" in stages:
                from . import magnetic_stage
                step("field + forces")
                t0 = time.perf_counter()
                key_inputs = _sections(scene, ("model", "magnets", "beads", "external", "layout", "forces"))
                key_inputs["gravity"] = support["gravity"]
                forces = cache.get_or_compute("forces", key_inputs, lambda: magnetic_stage.compute(
                    scene, base_dir=base, gravity=support["gravity"]))
                magnetic_stage.write_outputs(forces, scene, tmp)
                summary["field"] = forces.get("summary", {})
                res.forces = forces
                done("field (cached)" if cache.hits and cache.hits[-1] == "forces" else "field", t0)
            step("loads")
            t0 = time.perf_counter()
            loads = loads_stage(scene, forces, support)
            summary["loads"] = loads
            done("loads", t0)
            step("dispersion")
            t0 = time.perf_counter()
            disp = dispersion_stage(scene, loads, support)
            from .plots import plot_dispersion
            plot_dispersion(disp, tmp / "dispersion.png")
            ds_sum = disp.summary()
            summary["stiffness"] = ds_sum["stiffness"]
            summary["eta"] = ds_sum["eta"]
            summary["dispersion"] = {p: {"gaps_hz": v["gaps_hz"], "zgv": v["zgv"], "bands": v["bands"]}
                                     for p, v in ds_sum["planes"].items()}
            res.dispersion = disp
            done("dispersion", t0)
            if "simulate" in stages:
                from .simulate_scene import run_simulation
                step("time domain")
                t0 = time.perf_counter()
                sim_scene = _simulation_scene(scene, loads, support)
                ds, sim_summary = run_simulation(sim_scene, base_dir=base)
                ds.to_netcdf(tmp / "timeseries.nc")
                if "analysis" not in stages:  # the analysis stage draws its own space-time map
                    from .commands.simulate import spacetime_map
                    spacetime_map(ds, tmp / "spacetime.png", str(scene["drive"].get("direction", "x")))
                summary["summary"] = sim_summary
                res.dataset = ds
                done("simulate", t0)
                if "analysis" in stages:
                    from .analysis_stage import context_from_dataset, run_analysis
                    step("analysis")
                    t0 = time.perf_counter()
                    ctx = context_from_dataset(ds)
                    ctx.dispersion = disp  # the branches computed above, not a second solve
                    ana = run_analysis(ds, scene["analysis"], tmp, context=ctx, summary=sim_summary)
                    summary["analysis"] = ana
                    # the headline numbers sit where `magran simulate` puts them: in the run summary
                    summary["summary"].update({k: v for k, v in (ana or {}).items()
                                               if k in ("h2_minima_sites", "h2_minima_predicted", "group_velocity_m_s")})
                    done("analysis", t0)
            summary["timings_s"] = timings
            summary["cache"] = {"hits": cache.hits, "misses": cache.misses, "directory": str(cache.directory)}
            summary["seconds"] = time.perf_counter() - t_start
            summary = json_safe(summary)
            (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
            if report:
                from .report import write_report
                write_report(tmp, summary, scene)
            res.summary = summary
            res.files = sorted(p.name for p in tmp.iterdir())
    finally:
        if bar is not None:
            bar.close()
    return res

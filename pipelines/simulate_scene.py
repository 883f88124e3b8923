"""Scene sections for the time-domain stage: [layout] (mechanics only), [loads], [drive], [simulate].

:func:`run_simulation` turns a parsed scene into a run of :func:`dynamics.timedomain.simulate`
and returns ``(dataset, summary)``; the ``magran simulate`` command writes them, and later
post-processing stages (wave analysis) can take the same pair.

Scene syntax
------------
.. code-block:: toml

    [layout]                 # magnet keys (polarity, magnet_gap, bead_gap, [layout.magnet]) are
    kind = "chain"           # read by the force stage and ignored here
    count = 38               # gamma: total number of beads; arms = [5, 5] optional
    diameter = "15.875 mm"
    material = "440C"        # or [layout.bead] material = ...
    [loads]
    F0 = 1.8                 # bead-bead load (N): scalar or one value per contact
    # F = 10.0               # bead-substrate load (N): scalar or one per bead; absent = free chain
    # torsion = "lubkin"     # lubkin | thesis
    # roughness = "3 um"     # multi-asperity substrate shear stiffness F / lambda
    # substrate_material = "NdFeB"
    [drive]
    kind = "gaussian"        # haversine | gaussian | ramped-sine | sweep | file
    frequency = 3000.0       # Hz (haversine, gaussian, ramped-sine)
    cycles = 5               # gaussian
    amplitude = 1e-9         # m, or amplitude_ratio = delta/delta0 of the driven contact
    direction = "x"          # x | y | z
    # start = 0.0            # s, delay
    # ramp = "1 ms"; stop = "5 ms"                    (ramped-sine)
    # f_start = 100; f_stop = 15e3; sweep_duration = "20 ms"; sweep = "linear" | "log"; taper = 0.05
    # file = "signal.csv"    # (file) two columns t (s), u (m); .npy (n, 2) or .npz (t, u)
    [simulate]
    model = "linear"         # linear | nonlinear | fpu
    duration = 10e-3
    dt = "auto"              # s, "auto" (0.25 x stability limit) or "accurate" (phase-error budget)
    integrator = "verlet"    # verlet | rk4 | exact | dop853 | verlet4 | verlet6 (Yoshida compositions)
    damping_tau = 2.4e-3     # s; absent = lossless chain
    record_every = 10
    # rotational_damping_tau, far_end = "free" | "fixed", dofs = "auto", record_beads = [0, 10],
    # driver_K_g, driver_tau_g, driver_K_g_shear, driver_tau_g_shear ("none" = undamped),
    # rtol (dop853), energy_tolerance
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np

from dynamics import contact as hm
from dynamics import drives as dr
from dynamics import structures as st
from dynamics import timedomain as td

from .materials import get_material, scene_bead_material
from .quantities import parse_quantity
from .scene_io import check_keys, choice, require

LAYOUT_KEYS = {"kind", "count", "arms", "diameter", "material",
               # read by the force stage (pipelines.layout); accepted and ignored here
               "polarity", "magnet_gap", "bead_gap", "magnet", "bead"}
LOADS_KEYS = {"F0", "F", "torsion", "roughness", "substrate_material"}
DRIVE_KEYS = {"kind", "frequency", "cycles", "amplitude", "amplitude_ratio", "direction", "start", "ramp", "stop",
              "f_start", "f_stop", "sweep_duration", "sweep", "taper", "file"}
SIMULATE_KEYS = {"model", "duration", "dt", "integrator", "damping_tau", "rotational_damping_tau", "record_every",
                 "record_beads", "far_end", "dofs", "driver_K_g", "driver_tau_g", "driver_K_g_shear",
                 "driver_tau_g_shear", "rtol", "energy_tolerance"}


def _q(section, key, dim, where, default=None, required=False):
    if key not in section:
        if required:
            require(section, key, where)
        return default
    return parse_quantity(section[key], dim, key=f"{where}.{key}")


def _per_value(section, key, dim, where):
    """Scalar or list of quantities."""
    v = section[key]
    if isinstance(v, list):
        return np.array([parse_quantity(x, dim, key=f"{where}.{key}[{i}]") for i, x in enumerate(v)])
    return parse_quantity(v, dim, key=f"{where}.{key}")


def _tau(section, key):
    """Damping time (s) or None ('none' / absent)."""
    if key not in section or (isinstance(section[key], str) and section[key].strip().lower() in ("none", "inf", "")):
        return None
    v = parse_quantity(section[key], "time", key=f"simulate.{key}")
    if not v > 0:
        raise ValueError(f"simulate.{key} = {section[key]!r} is not allowed; a damping time must be > 0 s (absent: lossless)")
    return v


def build_network(scene: Mapping[str, Any]):
    """Network of [layout] + [loads] with Hertz-Mindlin stiffnesses; also returns bead data."""
    lay = scene.get("layout")
    if lay is None:
        raise ValueError("missing section [layout] (required: kind, count, diameter)")
    check_keys(lay, LAYOUT_KEYS, "layout")
    kind = choice(lay.get("kind", "chain"), ("chain", "gamma"), "layout.kind")
    count = require(lay, "count", "layout")
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ValueError(f"layout.count = {count!r} is not allowed; must be an integer >= 1")
    diameter = _q(lay, "diameter", "length", "layout", required=True)
    if not diameter > 0:
        raise ValueError(f"layout.diameter = {lay['diameter']!r} is not allowed; must be > 0")
    R = 0.5 * diameter
    mat = scene_bead_material(scene)
    loads = scene.get("loads")
    if loads is None:
        raise ValueError("missing section [loads]: give loads.F0 (N) (taking loads from the force stage is not wired into 'simulate' yet)")
    check_keys(loads, LOADS_KEYS, "loads")
    F0 = _per_value(loads, "F0", "force", "loads") if "F0" in loads else require(loads, "F0", "loads")
    if np.any(~(np.asarray(F0) > 0)):
        raise ValueError(f"loads.F0 = {loads['F0']!r} is not allowed; every bead-bead load must be > 0 N")
    F = _per_value(loads, "F", "force", "loads") if "F" in loads else None
    torsion = choice(loads.get("torsion", "lubkin"), hm.TORSION_LAWS, "loads.torsion")
    rough = _q(loads, "roughness", "length", "loads")
    sub = get_material(loads["substrate_material"]) if "substrate_material" in loads else mat
    if kind == "chain":
        if "arms" in lay:
            raise ValueError("layout.arms is only allowed with kind = 'gamma'")
        if count < 2:
            raise ValueError(f"layout.count = {count} is not allowed for a time-domain chain; need at least 2 beads")
        net = st.hertz_chain(count, R, mat.E, mat.nu, mat.rho, F0, F=F, E_substrate=sub.E, nu_substrate=sub.nu,
                             torsion=torsion, roughness=rough)
    else:
        arms = lay.get("arms")
        if arms is None:
            a1 = (count + 2) // 2
            arms = [a1, count + 1 - a1]
        if (not isinstance(arms, list) or len(arms) != 2 or not all(isinstance(a, int) for a in arms)
                or arms[0] + arms[1] - 1 != count):
            raise ValueError(f"layout.arms = {arms!r} is not allowed; two integers (beads per arm, corner included) "
                             f"with arms[0] + arms[1] - 1 = count = {count}")
        if F is not None:
            raise ValueError("loads.F (substrate) is not supported with layout.kind = 'gamma' yet (free Gamma structure only)")
        m, I = st.ball_mass_inertia(R, mat.rho)
        nc = count - 1
        F0v = np.broadcast_to(np.asarray(F0, dtype=float), (nc,)) if np.ndim(F0) == 0 else np.asarray(F0)
        if F0v.shape != (nc,):
            raise ValueError(f"loads.F0: expected a scalar or {nc} values (one per contact), got {F0v.size}")
        kn = hm.normal_stiffness(F0v, R, mat.E, mat.nu, R)
        ks = hm.shear_stiffness(F0v, R, mat.E, mat.nu, R)
        kt = hm.torsion_stiffness(F0v, R, mat.E, mat.nu, R, law=torsion)
        A = np.full(nc, hm.hertz_coefficient(R, mat.E, mat.nu, R))
        net = st.gamma_structure(arms[0], arms[1], R, m, I, kn, ks, kt, loads=F0v, hertz_A=A)
    return net, {"kind": kind, "count": count, "radius": R, "material": mat.name, "E": mat.E, "nu": mat.nu, "rho": mat.rho}


def build_drive(section: Mapping[str, Any], delta0: float, base_dir: Path):
    """Drive of the [drive] section; ``delta0`` (m) converts amplitude_ratio."""
    check_keys(section, DRIVE_KEYS, "drive")
    kind = choice(require(section, "kind", "drive"), dr.DRIVE_KINDS, "drive.kind")
    if "amplitude" in section and "amplitude_ratio" in section:
        raise ValueError("give either drive.amplitude (m) or drive.amplitude_ratio (delta/delta0), not both")
    if "amplitude_ratio" in section:
        ratio = section["amplitude_ratio"]
        if isinstance(ratio, bool) or not isinstance(ratio, (int, float)):
            raise ValueError(f"drive.amplitude_ratio = {ratio!r} is not allowed; a number > 0 (delta/delta0)")
        amp = dr.amplitude_from_ratio(ratio, delta0)
    elif "amplitude" in section:
        amp = parse_quantity(section["amplitude"], "length", key="drive.amplitude")
    else:
        amp = None if kind == "file" else require(section, "amplitude", "drive")
    start = _q(section, "start", "time", "drive", 0.0)
    freq = lambda: _q(section, "frequency", "frequency", "drive", required=True)  # noqa: E731
    allowed_extra = {"haversine": set(), "gaussian": {"cycles"}, "ramped-sine": {"ramp", "stop"},
                     "sweep": {"f_start", "f_stop", "sweep_duration", "sweep", "taper"}, "file": {"file"}}
    common = {"kind", "amplitude", "amplitude_ratio", "direction", "start"}
    if kind != "sweep" and kind != "file":
        common |= {"frequency"}
    extra = set(section) - common - allowed_extra[kind]
    if extra:
        raise ValueError(f"drive.{sorted(extra)[0]} does not apply to drive.kind = {kind!r}; "
                         f"allowed: {', '.join(sorted(common | allowed_extra[kind]))}")
    if kind == "haversine":
        return dr.Haversine(freq(), amp, start)
    if kind == "gaussian":
        cycles = require(section, "cycles", "drive")
        if isinstance(cycles, bool) or not isinstance(cycles, (int, float)):
            raise ValueError(f"drive.cycles = {cycles!r} is not allowed; a number > 0")
        return dr.GaussianBurst(freq(), float(cycles), amp, start)
    if kind == "ramped-sine":
        return dr.RampedSine(freq(), amp, _q(section, "ramp", "time", "drive", required=True),
                             _q(section, "stop", "time", "drive", float("inf")), start)
    if kind == "sweep":
        law = choice(section.get("sweep", "linear"), dr.SWEEP_LAWS, "drive.sweep")
        return dr.Sweep(_q(section, "f_start", "frequency", "drive", required=True),
                        _q(section, "f_stop", "frequency", "drive", required=True),
                        _q(section, "sweep_duration", "time", "drive", required=True), amp, law,
                        float(section.get("taper", 0.05)), start)
    path = Path(require(section, "file", "drive"))
    if not path.is_absolute():
        path = base_dir / path
    sig = dr.SampledSignal.from_file(path, start=start)
    return sig.with_peak(amp) if amp is not None else sig


def simulation_options(section: Mapping[str, Any]) -> dict:
    """Keyword arguments of :func:`dynamics.timedomain.simulate` from [simulate]."""
    check_keys(section, SIMULATE_KEYS, "simulate")
    dt = section.get("dt", "auto")
    if not (isinstance(dt, str) and dt in ("auto", "accurate")):
        dt = parse_quantity(dt, "time", key="simulate.dt")
    rec = section.get("record_every", 1)
    if isinstance(rec, bool) or not isinstance(rec, int):
        raise ValueError(f"simulate.record_every = {rec!r} is not allowed; must be an integer >= 1")
    beads = section.get("record_beads")
    if beads is not None and (not isinstance(beads, list) or not all(isinstance(b, int) and not isinstance(b, bool) for b in beads)):
        raise ValueError(f"simulate.record_beads = {beads!r} is not allowed; a list of bead indices")
    driver_kw = {}
    for key, arg, dim in (("driver_K_g", "K_g", "stiffness"), ("driver_K_g_shear", "K_g_shear", "stiffness")):
        if key in section:
            driver_kw[arg] = parse_quantity(section[key], dim, key=f"simulate.{key}")
    for key, arg in (("driver_tau_g", "tau_g"), ("driver_tau_g_shear", "tau_g_shear")):
        if key in section:
            driver_kw[arg] = _tau(section, key)
    opts = dict(
        model=choice(section.get("model", "linear"), td.MODELS, "simulate.model"),
        duration=_q(section, "duration", "time", "simulate", required=True),
        dt=dt,
        integrator=choice(section.get("integrator", "verlet"), td.INTEGRATORS, "simulate.integrator"),
        damping_tau=_tau(section, "damping_tau"),
        rotational_damping_tau=_tau(section, "rotational_damping_tau"),
        record_every=rec,
        record_beads=beads,
        far_end=choice(section.get("far_end", "free"), td.FAR_ENDS, "simulate.far_end"),
        dofs=choice(section.get("dofs", "auto"), td.DOF_SETS, "simulate.dofs"),
        driver=td.Driver(**driver_kw),
    )
    if "rtol" in section:
        opts["rtol"] = float(section["rtol"])
        if not (0 < opts["rtol"] < 1):
            raise ValueError(f"simulate.rtol = {section['rtol']!r} is not allowed; must lie in (0, 1)")
    if "energy_tolerance" in section:
        opts["energy_tolerance"] = float(section["energy_tolerance"])
        if not opts["energy_tolerance"] > 0:
            raise ValueError(f"simulate.energy_tolerance = {section['energy_tolerance']!r} is not allowed; must be > 0")
    return opts


def run_simulation(scene: Mapping[str, Any], *, base_dir: str | Path = ".") -> tuple[Any, dict]:
    """Run the time-domain stage of a parsed scene.

    Returns
    -------
    dataset : xarray.Dataset
        Recorded time series (see :func:`dynamics.timedomain.simulate`), with the scene's
        mechanical parameters added to ``attrs``.
    summary : dict
        Run summary (integrator, model, dofs, dt, steps, seconds, dof_steps_per_second,
        energy_relative_drift, ...) plus the layout and loads used.
    """
    net, layout = build_network(scene)
    drive_sec = scene.get("drive")
    if drive_sec is None:
        raise ValueError("missing section [drive] (required: kind, amplitude or amplitude_ratio, ...)")
    sim_sec = scene.get("simulate")
    if sim_sec is None:
        raise ValueError("missing section [simulate] (required: duration)")
    # delta0 of the driven contact (the driver bead's first bead-bead contact)
    c0 = next(c for c in net.contacts if c.j >= 0 and 0 in (c.i, c.j))
    delta0 = float((c0.load / c0.hertz_A) ** (2.0 / 3.0))
    drive = build_drive(drive_sec, delta0, Path(base_dir))
    direction = drive_sec.get("direction", "x")
    opts = simulation_options(sim_sec)
    res = td.simulate(net, drive, drive_direction=direction, **opts)
    ds, summary = res.dataset, dict(res.summary)
    # the run's own interior stiffnesses, so analyses draw the matching infinite-chain branches
    ca = [c for c in net.contacts if c.j >= 0]
    cs = [c for c in net.contacts if c.j < 0]
    med = lambda items, name: float(np.median([getattr(c, name) for c in items])) if items else 0.0  # noqa: E731
    summary["chain_stiffness"] = {"K_N": med(ca, "k_n"), "K_S": med(ca, "k_s"), "K_T": med(ca, "k_t"),
                                  "Kt_N": med(cs, "k_n"), "Kt_S": med(cs, "k_s"), "Kt_T": med(cs, "k_t"),
                                  "F0": med(ca, "load"), "F": med(cs, "load")}
    summary.update({"layout": layout, "delta0_driven_contact": delta0,
                    "drive": drive.describe(), "amplitude": float(drive.amplitude),
                    "amplitude_ratio": float(drive.amplitude) / delta0})
    ds.attrs["layout"] = str(layout)
    ds.attrs["delta0_driven_contact"] = delta0
    ds.attrs["amplitude_ratio"] = summary["amplitude_ratio"]
    return ds, summary

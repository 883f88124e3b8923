"""The ``[analysis]`` scene section: wave analyses of a time-domain run or a measured dataset.

Runs the tools of :mod:`dynamics.analysis` on an xarray Dataset (the output of
``magran simulate``, or a measurement read by ``magran analyze``), writes figures and CSV/JSON
files into the output directory and returns the entries ``summary.json`` gains.

Scene syntax
------------
.. code-block:: toml

    [analysis]
    variable = "velocity"       # displacement (default) | velocity
    dof = "ux"                  # component analysed (default: the drive direction, else the first)
    beads = [0, 37]             # first and last bead analysed (inclusive; default: all)
    material = "440C"           # elastic constants for the analytic curves (default 440C)
    F0 = "1.8 N"                # load for the analytic curves (default: mean contact load of the run)
    spacing = "15.875 mm"       # bead spacing (default: from the data)
    source_bead = 0             # driven bead (default: the run's driver bead, else the first)
    far_end_bead = 37           # reflecting end (default: the last bead)
    plane = "sagittal"          # plane and component of the analytic branches drawn / used for
    component = "ux"            # group velocities (default: from dof for a chain along x)

    [analysis.dispersion_map]   # or dispersion_map = true
    f_max = "15 kHz"
    time_window = "hann"        # scipy window name or "none"
    space_window = "hann"
    time_padding = 2
    space_padding = 8
    frequency_resolution = "50 Hz"      # needed resolutions: too short a record / chain is an error
    wavenumber_resolution = "0.05 pi/a"

    [analysis.group_velocity]   # or group_velocity = true (carrier of the drive)
    carriers = ["3 kHz", "5 kHz"]
    bandwidth = "10 %"          # Gaussian band-pass std: "x %" of the carrier or a frequency
    beads = [2, 30]

    [analysis.harmonics]        # or harmonics = true (frequency and ramp of the drive)
    frequency = "3 kHz"
    n_harmonics = 3
    n_periods = 3
    ramp = "1 ms"
    window = ["4 ms", "6 ms"]   # force one window (checked for reflections)
    cutoff = "7.17 kHz"         # override the branch by the monatomic k a = 2 arcsin(f / f_c)

    [analysis.spectrum]         # or spectrum = true (last bead)
    beads = [37]
    spectrogram = "1 ms"        # segment length of a spectrogram (optional)
    resolution = "20 Hz"        # needed frequency resolution (optional)
    window = ["0 ms", "40 ms"]

    [analysis.complex_k]        # or complex_k = true
    frequencies = { start = "1 kHz", stop = "10 kHz", count = 19 }   # or a list
    n_waves = 2
    beads = [2, 35]
"""
from __future__ import annotations

import csv
import json
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from dynamics import analysis as wa
from dynamics.analysis import plots as wplots

from .quantities import parse_quantity
from .scene_io import check_keys

ANALYSIS_KEYS = ("variable", "dof", "beads", "material", "F0", "spacing", "source_bead", "far_end_bead", "plane",
                 "component", "dispersion_map", "group_velocity", "harmonics", "spectrum", "complex_k")
MAP_KEYS = ("f_max", "time_window", "space_window", "time_padding", "space_padding", "db_range",
            "frequency_resolution", "wavenumber_resolution")
GV_KEYS = ("carriers", "bandwidth", "beads")
HARM_KEYS = ("frequency", "n_harmonics", "n_periods", "ramp", "window", "cutoff", "onset", "beads")
SPEC_KEYS = ("beads", "spectrogram", "window", "f_max", "resolution")
CK_KEYS = ("frequencies", "n_waves", "beads")

_PLANE_OF = {"ux": ("sagittal", "ux"), "uy": ("sagittal", "uy"), "phiz": ("sagittal", "phiz"),
             "uz": ("horizontal", "uz"), "phix": ("horizontal", "phix"), "phiy": ("horizontal", "phiy")}


@dataclass
class AnalysisContext:
    """What the analyses know about the run besides the field (all optional, SI).

    Attributes
    ----------
    spacing_m : float | None
    radius_m, mass_kg : float | None
    drive : dict | None
        ``drive.describe()`` of :mod:`dynamics.drives` (kind, frequency, ramp, start, ...).
    source_bead, far_end_bead : int | None
    contact_loads_N : ndarray | None
        Per-contact F0 of the run.
    contact_k_n : ndarray | None
        Per-contact normal stiffness of the run (N/m).
    damping_tau_s : float | None
    elastic : dict | None
        Bead material of the run: ``{"name", "E", "nu", "rho"}`` (Pa, -, kg/m^3).
    dispersion : dynamics.dispersion.ChainDispersion | None
        Infinite-chain dispersion of the run's own stiffnesses (substrate springs included); used
        for the analytic curves unless ``analysis.F0`` asks for another load.
    notes : list of str
        Assumptions made (reported in the summary).
    """

    spacing_m: float | None = None
    radius_m: float | None = None
    mass_kg: float | None = None
    drive: dict | None = None
    source_bead: int | None = None
    far_end_bead: int | None = None
    contact_loads_N: np.ndarray | None = None
    contact_k_n: np.ndarray | None = None
    damping_tau_s: float | None = None
    elastic: dict | None = None
    notes: list = field(default_factory=list)
    dispersion: Any = None


def context_from_dataset(ds) -> AnalysisContext:
    """Read the run parameters the time-domain engine stores in ``ds.attrs['parameters']`` (JSON)."""
    ctx = AnalysisContext()
    attrs = getattr(ds, "attrs", {}) or {}
    params = {}
    if "parameters" in attrs:
        try:
            params = json.loads(attrs["parameters"])
        except (TypeError, ValueError):
            params = {}
    radii = params.get("bead_radius") or ([attrs["radius_m"]] if "radius_m" in attrs else None)
    if radii:
        ctx.radius_m = float(np.mean(radii))
        ctx.spacing_m = 2.0 * ctx.radius_m
    if "spacing_m" in attrs:
        ctx.spacing_m = float(attrs["spacing_m"])
    masses = params.get("bead_mass")
    if masses:
        ctx.mass_kg = float(np.mean(masses))
    ctx.drive = params.get("drive") if isinstance(params.get("drive"), dict) else None
    drv = params.get("driver")
    if isinstance(drv, dict) and "bead" in drv:
        ctx.source_bead = int(drv["bead"])
    if isinstance(params.get("n_beads"), int) and params["n_beads"] > 0:
        # the reflecting end is the chain's last bead even when only some beads were recorded
        ctx.far_end_bead = int(params["n_beads"]) - 1
    if params.get("contact_load"):
        ctx.contact_loads_N = np.asarray(params["contact_load"], dtype=float)
    if params.get("contact_k_n"):
        ctx.contact_k_n = np.asarray(params["contact_k_n"], dtype=float)
    lay = attrs.get("layout")
    if isinstance(lay, str):
        import ast

        try:
            lay = ast.literal_eval(lay)
        except (ValueError, SyntaxError):
            lay = None
    if isinstance(lay, dict) and all(k in lay for k in ("E", "nu", "rho")):
        ctx.elastic = {"name": lay.get("material", "?"), "E": float(lay["E"]), "nu": float(lay["nu"]),
                       "rho": float(lay["rho"])}
        if "radius" in lay and ctx.radius_m is None:
            ctx.radius_m = float(lay["radius"])
            ctx.spacing_m = 2 * ctx.radius_m
    tau = params.get("damping_tau", attrs.get("damping_tau"))
    if isinstance(tau, (int, float)) and tau > 0:
        ctx.damping_tau_s = float(tau)
    return ctx


# ----------------------------------------------------------------------------------- parsing
def _sub(section, key, allowed):
    """A sub-table, or True (defaults), or False/absent (None)."""
    v = section.get(key)
    if v is None or v is False:
        return None
    if v is True:
        return {}
    check_keys(v, allowed, f"analysis.{key}")
    return dict(v)


def _bead_range(value, key):
    if value is None:
        return None
    if (not isinstance(value, (list, tuple)) or len(value) != 2
            or not all(isinstance(x, int) and not isinstance(x, bool) for x in value) or value[1] < value[0]):
        raise ValueError(f"{key} = {value!r}: expected [first, last] bead indices (integers, first <= last)")
    return list(range(int(value[0]), int(value[1]) + 1))


def _freq_list(value, key):
    if isinstance(value, Mapping):
        check_keys(value, ("start", "stop", "count"), key)
        try:
            a = parse_quantity(value["start"], "frequency", key=f"{key}.start")
            b = parse_quantity(value["stop"], "frequency", key=f"{key}.stop")
            n = int(value["count"])
        except KeyError as exc:
            raise ValueError(f"{key} needs start, stop and count (missing {exc.args[0]})") from None
        if n < 1 or not 0 < a <= b:
            raise ValueError(f"{key} = {dict(value)!r}: need 0 < start <= stop and count >= 1")
        return list(np.linspace(a, b, n))
    if isinstance(value, (list, tuple)) and value:
        return [parse_quantity(v, "frequency", key=key) for v in value]
    return [parse_quantity(value, "frequency", key=key)]


def _positive_int(v, key, minimum=1):
    if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
        raise ValueError(f"{key} = {v!r}: expected an integer >= {minimum}")
    return v


def _window_pair(v, key):
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise ValueError(f"{key} = {v!r}: expected [start, end] times")
    a, b = (parse_quantity(x, "time", key=key) for x in v)
    if not b > a:
        raise ValueError(f"{key} = {v!r}: end must follow start")
    return a, b


def parse_analysis_section(section: Mapping[str, Any]) -> dict:
    """Validate ``[analysis]`` and convert quantities to SI. Returns a plain dict of options."""
    check_keys(section, ANALYSIS_KEYS, "analysis")
    out: dict[str, Any] = {}
    v = section.get("variable")  # None: displacement if present, else the data's only (time, bead) variable
    if v is not None and v not in ("displacement", "velocity"):
        raise ValueError(f"analysis.variable = {v!r} is not allowed; choose displacement or velocity")
    out["variable"] = v
    out["dof"] = section.get("dof")
    out["beads"] = _bead_range(section.get("beads"), "analysis.beads")
    out["material"] = section.get("material")
    out["F0"] = parse_quantity(section["F0"], "force", key="analysis.F0") if "F0" in section else None
    out["spacing"] = parse_quantity(section["spacing"], "length", key="analysis.spacing") if "spacing" in section else None
    for k in ("source_bead", "far_end_bead"):
        out[k] = _positive_int(section[k], f"analysis.{k}", 0) if k in section else None
    out["plane"] = section.get("plane")
    out["component"] = section.get("component")
    if out["plane"] is not None and out["plane"] not in ("sagittal", "horizontal"):
        raise ValueError(f"analysis.plane = {out['plane']!r} is not allowed; choose sagittal or horizontal")

    m = _sub(section, "dispersion_map", MAP_KEYS)
    if m is not None:
        m["f_max"] = parse_quantity(m["f_max"], "frequency", key="analysis.dispersion_map.f_max") if "f_max" in m else None
        m["frequency_resolution"] = (parse_quantity(m["frequency_resolution"], "frequency",
                                                    key="analysis.dispersion_map.frequency_resolution")
                                     if "frequency_resolution" in m else None)
        if "wavenumber_resolution" in m:
            wr = m["wavenumber_resolution"]
            if isinstance(wr, str) and wr.strip().endswith("pi/a"):
                m["wavenumber_resolution"] = ("pi/a", float(wr.strip()[:-4].strip() or 1.0))
            elif isinstance(wr, (int, float)) and not isinstance(wr, bool) and wr > 0:
                m["wavenumber_resolution"] = ("rad/m", float(wr))
            else:
                raise ValueError(f"analysis.dispersion_map.wavenumber_resolution = {wr!r}: a number (rad/m) "
                                 "or a fraction of the zone such as '0.05 pi/a'")
        else:
            m["wavenumber_resolution"] = None
        for k in ("time_window", "space_window"):
            w = m.get(k, "hann")
            m[k] = None if w in ("none", None) else w
        for k, dflt in (("time_padding", 2.0), ("space_padding", 8.0), ("db_range", 40.0)):
            val = m.get(k, dflt)
            if isinstance(val, bool) or not isinstance(val, (int, float)) or val < (1 if "padding" in k else 1e-9):
                raise ValueError(f"analysis.dispersion_map.{k} = {val!r}: expected a number"
                                 f"{' >= 1' if 'padding' in k else ' > 0'}")
            m[k] = float(val)
    out["dispersion_map"] = m

    g = _sub(section, "group_velocity", GV_KEYS)
    if g is not None:
        g["carriers"] = _freq_list(g["carriers"], "analysis.group_velocity.carriers") if "carriers" in g else None
        bw = g.get("bandwidth", "10 %")
        if isinstance(bw, str) and bw.strip().endswith("%"):
            frac = float(bw.strip()[:-1]) / 100
            if not 0 < frac < 1:
                raise ValueError(f"analysis.group_velocity.bandwidth = {bw!r}: a percentage in (0, 100)")
            g["bandwidth"] = ("relative", frac)
        else:
            g["bandwidth"] = ("absolute", parse_quantity(bw, "frequency", key="analysis.group_velocity.bandwidth"))
        g["beads"] = _bead_range(g.get("beads"), "analysis.group_velocity.beads")
    out["group_velocity"] = g

    h = _sub(section, "harmonics", HARM_KEYS)
    if h is not None:
        h["frequency"] = (parse_quantity(h["frequency"], "frequency", key="analysis.harmonics.frequency")
                          if "frequency" in h else None)
        h["n_harmonics"] = _positive_int(h.get("n_harmonics", 3), "analysis.harmonics.n_harmonics")
        h["n_periods"] = _positive_int(h.get("n_periods", 3), "analysis.harmonics.n_periods")
        h["ramp"] = parse_quantity(h["ramp"], "time", key="analysis.harmonics.ramp") if "ramp" in h else None
        h["onset"] = parse_quantity(h["onset"], "time", key="analysis.harmonics.onset") if "onset" in h else None
        h["window"] = _window_pair(h["window"], "analysis.harmonics.window") if "window" in h else None
        h["cutoff"] = parse_quantity(h["cutoff"], "frequency", key="analysis.harmonics.cutoff") if "cutoff" in h else None
        h["beads"] = _bead_range(h.get("beads"), "analysis.harmonics.beads")
    out["harmonics"] = h

    s = _sub(section, "spectrum", SPEC_KEYS)
    if s is not None:
        b = s.get("beads")
        if b is not None and (not isinstance(b, list) or not all(isinstance(x, int) and not isinstance(x, bool) for x in b)):
            raise ValueError(f"analysis.spectrum.beads = {b!r}: expected a list of bead indices")
        s["beads"] = b
        s["spectrogram"] = (parse_quantity(s["spectrogram"], "time", key="analysis.spectrum.spectrogram")
                            if "spectrogram" in s else None)
        s["window"] = _window_pair(s["window"], "analysis.spectrum.window") if "window" in s else None
        s["f_max"] = parse_quantity(s["f_max"], "frequency", key="analysis.spectrum.f_max") if "f_max" in s else None
        s["resolution"] = (parse_quantity(s["resolution"], "frequency", key="analysis.spectrum.resolution")
                           if "resolution" in s else None)
    out["spectrum"] = s

    c = _sub(section, "complex_k", CK_KEYS)
    if c is not None:
        c["frequencies"] = (_freq_list(c["frequencies"], "analysis.complex_k.frequencies")
                            if "frequencies" in c else None)
        c["n_waves"] = _positive_int(c.get("n_waves", 2), "analysis.complex_k.n_waves")
        c["beads"] = _bead_range(c.get("beads"), "analysis.complex_k.beads")
    out["complex_k"] = c
    return out


# --------------------------------------------------------------------------- analytic curves
def _material(name):
    from .materials import get_material

    return get_material(name or "440C")


def chain_branches(ctx: AnalysisContext, opts: dict, F0: float | None = None):
    """Analytic dispersion of the infinite chain for the run's (or the given) load, or None."""
    from dynamics.dispersion import chain_dispersion
    from dynamics.structures import ChainStiffness

    if ctx.radius_m is None:
        if opts.get("spacing") or ctx.spacing_m:
            ctx.radius_m = 0.5 * (opts.get("spacing") or ctx.spacing_m)
        else:
            return None
    if F0 is None:
        F0 = opts.get("F0")
    if F0 is None and ctx.dispersion is not None:
        return ctx.dispersion
    if F0 is None and ctx.contact_loads_N is not None and np.all(ctx.contact_loads_N > 0):
        F0 = float(np.mean(ctx.contact_loads_N))
    if F0 is None:
        return None
    if opts.get("material") is not None:
        mat = _material(opts["material"])
        E, nu, rho = mat.E, mat.nu, mat.rho
    elif ctx.elastic is not None:
        E, nu, rho = ctx.elastic["E"], ctx.elastic["nu"], ctx.elastic["rho"]
    else:
        mat = _material(None)
        E, nu, rho = mat.E, mat.nu, mat.rho
        note = "analytic curves assume material 440C (set analysis.material)"
        if note not in ctx.notes:
            ctx.notes.append(note)
    st = ChainStiffness.from_loads(F0, ctx.radius_m, E, nu)
    return chain_dispersion(st, ctx.radius_m, rho, n_k=401)


def _branch_interpolants(plane_disp, component: str, min_fraction: float = 0.15):
    """f -> |v_g| and f -> k a on the branches carrying ``component`` (fraction >= min_fraction)."""
    comps = list(plane_disp.components)
    if component not in comps:
        raise ValueError(f"component {component!r} is not in plane {plane_disp.plane!r} ({', '.join(comps)})")
    ci = comps.index(component)
    k = plane_disp.k
    a = plane_disp.a
    branches = []
    for j in range(plane_disp.f_hz.shape[1]):
        f = plane_disp.f_hz[:, j]
        frac = plane_disp.polarisation[:, j, ci]
        if np.nanmax(frac) < min_fraction or np.nanmax(f) <= 0:
            continue
        branches.append((f, np.abs(plane_disp.group_velocity[:, j]), frac))

    def vg(fq):
        best = 0.0
        for f, v, frac in branches:
            # every crossing of the level fq along the branch
            s = np.flatnonzero(np.diff(np.sign(f - fq)) != 0)
            for i in s:
                t = (fq - f[i]) / (f[i + 1] - f[i]) if f[i + 1] != f[i] else 0.0
                if frac[i] >= min_fraction:
                    best = max(best, float(v[i] + t * (v[i + 1] - v[i])))
        return best

    def ka(fq):
        # the branch of this component with the largest fraction at the level fq; first crossing
        cand = []
        for f, v, frac in branches:
            s = np.flatnonzero(np.diff(np.sign(f - fq)) != 0)
            for i in s[:1]:
                t = (fq - f[i]) / (f[i + 1] - f[i]) if f[i + 1] != f[i] else 0.0
                cand.append((frac[i], (k[i] + t * (k[i + 1] - k[i])) * a))
        return max(cand)[1] if cand else np.nan

    return vg, ka


# ------------------------------------------------------------------------------ the stage
def _write_csv(path: Path, header, columns):
    tmp = path.with_name(path.name + ".part")
    with tmp.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for row in zip(*columns):
            w.writerow([f"{x:.10g}" if isinstance(x, (float, np.floating)) else x for x in row])
    os.replace(tmp, path)


def _default_dof(ds, ctx):
    import xarray as xr

    if not isinstance(ds, (xr.Dataset, xr.DataArray)):
        return None
    if isinstance(ds, xr.DataArray):
        da = ds
    else:
        names = [n for n in ("displacement", "velocity") if n in ds.data_vars] or list(ds.data_vars)
        da = ds[names[0]]
    if "dof" not in da.dims:
        return None
    dofs = [str(x) for x in da["dof"].values]
    params = {}
    try:
        params = json.loads(ds.attrs.get("parameters", "{}"))
    except (TypeError, ValueError):
        pass
    d = params.get("drive_direction")
    if isinstance(d, list) and len(d) == 3:
        name = ("ux", "uy", "uz")[int(np.argmax(np.abs(d)))]
        if name in dofs:
            return name
    return dofs[0]


def context_from_summary(ctx: AnalysisContext, summary: Mapping[str, Any] | None) -> AnalysisContext:
    """Complete ``ctx`` from the time-domain run summary (``run_simulation``'s second value)."""
    if not summary:
        return ctx
    if ctx.drive is None and isinstance(summary.get("drive"), Mapping):
        ctx.drive = dict(summary["drive"])
    lay = summary.get("layout")
    if isinstance(lay, Mapping) and ctx.elastic is None and all(k in lay for k in ("E", "nu", "rho")):
        ctx.elastic = {"name": lay.get("material", "?"), "E": float(lay["E"]), "nu": float(lay["nu"]),
                       "rho": float(lay["rho"])}
        if ctx.radius_m is None and "radius" in lay:
            ctx.radius_m = float(lay["radius"])
            ctx.spacing_m = ctx.spacing_m or 2 * ctx.radius_m
    st = summary.get("chain_stiffness")
    if ctx.dispersion is None and isinstance(st, Mapping) and st.get("K_S", 0) > 0 and ctx.radius_m and ctx.elastic:
        from dynamics.dispersion import chain_dispersion
        from dynamics.structures import ChainStiffness

        ctx.dispersion = chain_dispersion(ChainStiffness(**{k: float(v) for k, v in st.items()}), ctx.radius_m,
                                          ctx.elastic["rho"], n_k=401)
    return ctx


def run_analysis(data, section: Mapping[str, Any], out_dir, *, context: AnalysisContext | None = None,
                 plots: bool = True, summary: Mapping[str, Any] | None = None) -> dict:
    """Run the analyses requested in ``section`` and write their files into ``out_dir``.

    ``analysis.dof`` may be a list (e.g. ``["uy", "phiz"]``: the transverse motion the vibrometer
    sees and the rotation it cannot): each component is analysed with file names suffixed
    ``_<dof>``; the top-level summary keys come from the first one, and
    ``analysis.polarisation_at_carrier`` compares the components' surface amplitudes (u, R phi)
    at the drive frequency with the analytic polarisation of the branch. ``summary`` (the run
    summary of :func:`pipelines.simulate_scene.run_simulation`) completes what the dataset's
    attributes say about the drive and the bead material.
    """
    ctx = context if context is not None else context_from_dataset(data)
    ctx = context_from_summary(ctx, summary)
    dof = section.get("dof") if isinstance(section, Mapping) else None
    if not isinstance(dof, list):
        return _run_analysis_one(data, section, out_dir, context=ctx, plots=plots, tag="")
    if not dof or not all(isinstance(d, str) for d in dof):
        raise ValueError(f"analysis.dof = {dof!r}: expected a component name or a list of names")
    per = {}
    for d in dof:
        per[d] = _run_analysis_one(data, dict(section, dof=d), out_dir, context=ctx, plots=plots, tag=f"_{d}")
    first = per[dof[0]]
    summary = {k: v for k, v in first.items() if k != "analysis"}
    summary["analysis"] = {"per_dof": {d: r["analysis"] for d, r in per.items()}}
    # a mode's polarisation mixes a translation with a rotation of the same plane; two translations of
    # different arms (Gamma structure) are not one mode, so no fraction is reported for them
    pol = _polarisation_at_carrier(data, section, dof, ctx) if any(d.startswith("phi") for d in dof) else None
    if pol is not None:
        summary["analysis"]["polarisation_at_carrier"] = pol
    summary["analysis"]["warnings"] = [w for r in per.values() for w in r["analysis"]["warnings"]]
    summary["analysis"]["notes"] = list(ctx.notes)
    return summary


def _polarisation_at_carrier(data, section, dofs, ctx) -> dict | None:
    """Surface-amplitude fractions |u|^2, |R phi|^2 at the drive frequency, summed over the analysed beads."""
    f1 = (ctx.drive or {}).get("frequency")
    if f1 is None or ctx.radius_m is None:
        return None
    opts = parse_analysis_section(dict(section, dof=None))
    amps = {}
    for d in dofs:
        fld = wa.as_space_time(data, variable=opts["variable"], dof=d, spacing_m=opts["spacing"] or ctx.spacing_m)
        if opts["beads"]:
            fld = fld.select_sites(opts["beads"])
        # sum over beads: in a standing pattern u ~ cos(k n) while R phi ~ sin(k n), so one bead's
        # ratio depends on its position; the sum over many beads does not
        lever = ctx.radius_m if d.startswith("phi") else 1.0
        amps[d] = sum((lever * wa.amplitude_spectrum(fld, int(b)).at(f1)) ** 2 for b in fld.sites)
        beads = [int(fld.sites[0]), int(fld.sites[-1])]
    tot = sum(amps.values())
    if not tot > 0:
        return None
    out = {"frequency_hz": float(f1), "beads": beads, "definition": "|u|^2 and |R phi|^2 fractions, summed over beads",
           "measured_fraction": {d: float(v / tot) for d, v in amps.items()}}
    try:
        disp = chain_branches(ctx, opts)
    except ValueError:
        disp = None
    if disp is not None:
        comp0 = dofs[0]
        plane = opts["plane"] or _PLANE_OF.get(comp0, ("sagittal", comp0))[0]
        pd = disp.planes.get(plane)
        if pd is not None and all(d in pd.components for d in dofs):
            idx = [list(pd.components).index(d) for d in dofs]
            best = None
            for j in range(pd.f_hz.shape[1]):
                f = pd.f_hz[:, j]
                cross = np.flatnonzero(np.diff(np.sign(f - f1)) != 0)
                for i in cross:
                    frac = pd.polarisation[i, j, idx]
                    share = float(frac.sum())
                    if best is None or share > best[0]:
                        best = (share, j, pd.polarisation[i, j])
            if best is not None:
                out["analytic_fraction"] = {d: float(best[2][list(pd.components).index(d)]) for d in dofs}
                out["analytic_branch"] = int(best[1])
    return out


def _run_analysis_one(data, section: Mapping[str, Any], out_dir, *, context: AnalysisContext | None = None,
                      plots: bool = True, tag: str = "") -> dict:
    """Run the analyses requested in ``section`` and write their files into ``out_dir``.

    Parameters
    ----------
    data : xarray.Dataset | SpaceTimeField
        The run (or measurement).
    section : mapping
        The ``[analysis]`` table (validated here).
    out_dir : path
        Existing directory for PNG/CSV outputs.
    context : AnalysisContext, optional
        Run parameters; default read from the dataset.

    Returns
    -------
    dict
        Entries for ``summary.json``: ``analysis`` (per-analysis details and file names) plus the
        top-level keys ``h2_minima_sites``, ``h2_minima_predicted`` (harmonics) and
        ``group_velocity_m_s`` (carrier in Hz as a string -> m/s) when those ran.
    """
    opts = parse_analysis_section(section)
    out = Path(out_dir)
    ctx = context if context is not None else context_from_dataset(data)
    dof = opts["dof"] or _default_dof(data, ctx)
    spacing = opts["spacing"] or ctx.spacing_m
    full = wa.as_space_time(data, variable=opts["variable"] if not isinstance(data, wa.SpaceTimeField) else None,
                            dof=dof, spacing_m=spacing)
    fld = full.select_sites(opts["beads"]) if opts["beads"] else full
    if ctx.radius_m is None:
        ctx.radius_m = 0.5 * fld.spacing_m
    comp = opts["component"] or (dof if dof in _PLANE_OF else "ux")
    plane = opts["plane"] or _PLANE_OF.get(comp, ("sagittal", "ux"))[0]
    src = opts["source_bead"] if opts["source_bead"] is not None else (
        ctx.source_bead if ctx.source_bead is not None and ctx.source_bead in fld.sites else int(fld.sites[0]))
    far = opts["far_end_bead"] if opts["far_end_bead"] is not None else (
        ctx.far_end_bead if ctx.far_end_bead is not None else int(full.sites[-1]))
    summary: dict[str, Any] = {}
    details: dict[str, Any] = {"field": {"quantity": fld.quantity, "dof": dof, "beads": [int(fld.sites[0]), int(fld.sites[-1])],
                                         "sampling_rate_hz": fld.sampling_rate_hz, "spacing_m": fld.spacing_m,
                                         "duration_s": fld.duration_s}}
    caught: list[str] = []
    disp = None
    need_branches = any(opts[k] is not None for k in ("dispersion_map", "group_velocity", "harmonics"))
    if need_branches:
        try:
            disp = chain_branches(ctx, opts)
        except ValueError as exc:
            ctx.notes.append(f"no analytic curves: {exc}")
    pdisp = disp.planes.get(plane) if disp is not None else None
    vg_fn = ka_fn = None
    if pdisp is not None and comp in pdisp.components:
        vg_fn, ka_fn = _branch_interpolants(pdisp, comp)
    drive = ctx.drive or {}

    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always", wa.AnalysisWarning)
        if plots:
            wplots.save_figure(wplots.plot_space_time(fld, title=f"{fld.quantity} along the chain"), out / f"space_time{tag}.png")
            details["space_time_png"] = f"space_time{tag}.png"
        if opts["dispersion_map"] is not None:
            m = opts["dispersion_map"]
            wr = m.get("wavenumber_resolution")
            if wr is not None:
                wr = wr[1] * np.pi / fld.spacing_m if wr[0] == "pi/a" else wr[1]
            dmap = wa.dispersion_map(fld, time_window=m["time_window"], space_window=m["space_window"],
                                     time_padding=m["time_padding"], space_padding=m["space_padding"],
                                     f_max_hz=m["f_max"], frequency_resolution_hz=m.get("frequency_resolution"),
                                     wavenumber_resolution_rad_m=wr)
            fp, kp = dmap.peak()
            entry = {"peak_hz": fp, "peak_k_rad_m": kp, "frequency_resolution_hz": dmap.frequency_resolution_hz,
                     "wavenumber_resolution_rad_m": dmap.wavenumber_resolution_rad_m}
            if plots:
                br = [(pdisp.k, pdisp.f_hz, pdisp.polarisation)] if pdisp is not None else None
                names = None if pdisp is None else [c.replace("phi", "R phi_") if c.startswith("phi") else c
                                                    for c in pdisp.components]
                fig = wplots.plot_dispersion_map(dmap, branches=br, db_range=m["db_range"], label_components=names,
                                                 title=f"2D-FFT of {fld.quantity}, beads {fld.sites[0]}-{fld.sites[-1]}"
                                                 + (f" ({plane} branches)" if br else ""))
                wplots.save_figure(fig, out / f"dispersion_map{tag}.png")
                entry["png"] = f"dispersion_map{tag}.png"
            if ka_fn is not None:
                # measured branch |k(f)| (strongest half-plane) against the analytic branch of this component
                fb, kb, _ = dmap.ridge(direction="both", rel_threshold=0.1)
                ka = np.array([ka_fn(x) for x in fb]) / fld.spacing_m
                ok = np.isfinite(ka)
                if ok.any():
                    dev = np.abs(np.abs(kb[ok]) - ka[ok]) / dmap.wavenumber_resolution_rad_m
                    entry["ridge_vs_analytic"] = {"f_range_hz": [float(fb[ok].min()), float(fb[ok].max())],
                                                  "points": int(ok.sum()),
                                                  "median_dk_over_resolution": float(np.median(dev)),
                                                  "max_dk_over_resolution": float(np.max(dev))}
            f_r, k_r, a_r = dmap.ridge(direction="forward", rel_threshold=0.1)
            _write_csv(out / f"dispersion_ridge{tag}.csv", ["f_hz", "k_rad_m", "amplitude"], [f_r, k_r, a_r])
            entry["ridge_csv"] = f"dispersion_ridge{tag}.csv"
            details["dispersion_map"] = entry

        if opts["group_velocity"] is not None:
            g = opts["group_velocity"]
            carriers = g["carriers"] or ([drive["frequency"]] if "frequency" in drive else None)
            if not carriers:
                raise ValueError("analysis.group_velocity.carriers is required (the run has no drive frequency)")
            res = {}
            gfld = fld.select_sites(g["beads"]) if g["beads"] else fld
            # continuous (ramped / swept) drives have no packet maximum: follow the front instead
            gv_method = "front" if drive.get("kind") in ("ramped-sine", "sweep") else "peak"
            for fc in carriers:
                bw = g["bandwidth"][1] * fc if g["bandwidth"][0] == "relative" else g["bandwidth"][1]
                r = wa.group_velocity_time_of_flight(gfld, carrier_hz=fc, bandwidth_hz=bw, method=gv_method,
                                                     whiten=gv_method == "peak")
                res[fc] = r
            summary["group_velocity_m_s"] = {f"{fc:g}": r.velocity_m_s for fc, r in res.items()}
            entry = {"carriers_hz": list(res), "method": gv_method, "measured_m_s": [r.velocity_m_s for r in res.values()],
                     "stderr_m_s": [r.stderr_m_s for r in res.values()]}
            if vg_fn is not None:
                entry["analytic_m_s"] = [vg_fn(fc) for fc in res]
            if plots:
                analytic = None
                if pdisp is not None:
                    ci = list(pdisp.components).index(comp)
                    analytic = [(pdisp.f_hz[:, j], np.abs(pdisp.group_velocity[:, j]), f"analytic branch {j} ({plane})")
                                for j in range(pdisp.f_hz.shape[1]) if np.nanmax(pdisp.polarisation[:, j, ci]) > 0.15
                                and np.nanmax(pdisp.f_hz[:, j]) > 0]
                fig = wplots.plot_group_velocity(list(res), [r.velocity_m_s for r in res.values()],
                                                 errors=[r.stderr_m_s for r in res.values()], analytic=analytic,
                                                 title=f"group velocity of {fld.quantity}")
                wplots.save_figure(fig, out / f"group_velocity{tag}.png")
                entry["png"] = f"group_velocity{tag}.png"
            details["group_velocity"] = entry

        if opts["harmonics"] is not None:
            h = opts["harmonics"]
            f1 = h["frequency"] or drive.get("frequency")
            if f1 is None:
                raise ValueError("analysis.harmonics.frequency is required (the run has no drive frequency)")
            ramp = h["ramp"] if h["ramp"] is not None else float(drive.get("ramp", 0.0) or 0.0)
            onset = h["onset"] if h["onset"] is not None else (float(drive["start"]) if "start" in drive else None)
            hfld = fld.select_sites(h["beads"]) if h["beads"] else fld
            kw: dict[str, Any] = {}
            if h["cutoff"] is not None:
                kw["cutoff_hz"] = h["cutoff"]
                pred = wa.predicted_h2_minima(f1, cutoff_hz=h["cutoff"], max_distance_sites=abs(far - src),
                                              source_site=src)
            elif vg_fn is not None:
                kw["group_velocity_m_s"] = vg_fn
                pred = wa.predicted_h2_minima(f1, wavenumber=ka_fn, max_distance_sites=abs(far - src), source_site=src)
            elif ctx.contact_k_n is not None and ctx.mass_kg:
                fc = float(np.sqrt(4 * np.mean(ctx.contact_k_n) / ctx.mass_kg) / (2 * np.pi))
                kw["cutoff_hz"] = fc
                ctx.notes.append(f"harmonics: monatomic branch with f_c = {fc:.1f} Hz from the run's mean K_N")
                pred = wa.predicted_h2_minima(f1, cutoff_hz=fc, max_distance_sites=abs(far - src), source_site=src)
            else:
                pred = np.array([])
                if h["window"] is None:
                    raise ValueError("analysis.harmonics needs the branch to place reflection-free windows: give "
                                     "analysis.harmonics.cutoff, analysis.F0 (+ material), or a forced window")
            ha = wa.harmonic_amplitudes(hfld, f1, n_harmonics=h["n_harmonics"], window=h["window"],
                                        n_periods=h["n_periods"], ramp_s=ramp, onset_s=onset, source_site=src,
                                        far_end_site=far, **kw)
            mins = wa.h2_minima_sites(ha) if h["n_harmonics"] >= 2 else []
            # keep predictions inside the analysed, reflection-free range
            free_sites = ha.sites[ha.reflection_free]
            last = int(free_sites.max()) if free_sites.size else src
            # predictions inside the analysed beads (even where reflections hide the beating)
            pred_in = [float(p) for p in pred if p <= int(np.max(ha.sites[np.isfinite(ha.of(1))]))]
            summary["h2_minima_sites"] = [int(x) for x in mins]
            summary["h2_minima_predicted"] = pred_in
            _write_csv(out / f"harmonics{tag}.csv", ["bead", "window_start_s", "window_end_s", "reflection_free"]
                       + [f"amplitude_h{o}" for o in ha.harmonic_orders],
                       [ha.sites, ha.window_start_s, ha.window_end_s, ha.reflection_free.astype(int)]
                       + [ha.amplitude[:, j] for j in range(ha.harmonic_orders.size)])
            entry = {"drive_hz": f1, "reflection_free_beads": [int(free_sites.min()), last] if free_sites.size else [],
                     "h2_minima_refined": wa.h2_minima_sites(ha, refine=True) if h["n_harmonics"] >= 2 else [],
                     # minima found when windows holding reflections are kept (not incident-wave nodes)
                     "h2_minima_all_windows": (wa.h2_minima_sites(ha, reflection_free_only=False)
                                               if h["n_harmonics"] >= 2 else []),
                     "max_normalised": {f"h{o}": float(np.nanmax(ha.normalised()[:, j])) if np.any(np.isfinite(ha.normalised()[:, j])) else None
                                        for j, o in enumerate(ha.harmonic_orders)},
                     "csv": f"harmonics{tag}.csv"}
            if plots:
                fig = wplots.plot_harmonics(ha, predicted_sites=pred_in, measured_minima=mins,
                                            title=f"harmonics of {f1 / 1e3:g} kHz in {fld.quantity}")
                wplots.save_figure(fig, out / f"harmonics{tag}.png")
                entry["png"] = f"harmonics{tag}.png"
            details["harmonics"] = entry

        if opts["spectrum"] is not None:
            s = opts["spectrum"]
            beads = s["beads"] or [int(fld.sites[-1])]
            entry = {}
            for b in beads:
                tw = s["window"] or (None, None)
                sp = wa.amplitude_spectrum(fld, b, t_start_s=tw[0], t_end_s=tw[1], resolution_hz=s["resolution"])
                j = int(np.argmax(sp.amplitude))
                e = {"peak_hz": float(sp.frequency_hz[j]), "peak_amplitude": float(sp.amplitude[j]),
                     "csv": f"spectrum_bead{b}{tag}.csv"}
                if "frequency" in drive:
                    # largest bin within one resolution cell of each harmonic of the drive
                    amps = {}
                    for h in (1, 2, 3):
                        fh = h * float(drive["frequency"])
                        if fh < sp.frequency_hz[-1]:
                            near = np.abs(sp.frequency_hz - fh) <= sp.resolution_hz
                            amps[f"h{h}"] = float(sp.amplitude[near].max())
                    e["harmonics_amplitude"] = amps
                _write_csv(out / e["csv"], ["f_hz", "amplitude"], [sp.frequency_hz, sp.amplitude])
                if plots:
                    marks = [h * drive["frequency"] for h in (1, 2, 3)] if "frequency" in drive else None
                    fig = wplots.plot_spectrum(sp, f_max_hz=s["f_max"], marks_hz=marks,
                                               title=f"spectrum of {fld.quantity} at bead {b}")
                    wplots.save_figure(fig, out / f"spectrum_bead{b}{tag}.png")
                    e["png"] = f"spectrum_bead{b}{tag}.png"
                if s["spectrogram"] is not None:
                    sg = wa.spectrogram(fld, b, segment_s=s["spectrogram"])
                    if plots:
                        fig = wplots.plot_spectrogram(sg, f_max_hz=s["f_max"],
                                                      title=f"spectrogram of {fld.quantity} at bead {b}")
                        wplots.save_figure(fig, out / f"spectrogram_bead{b}{tag}.png")
                        e["spectrogram_png"] = f"spectrogram_bead{b}{tag}.png"
                entry[str(b)] = e
            details["spectrum"] = entry

        if opts["complex_k"] is not None:
            c = opts["complex_k"]
            freqs = c["frequencies"]
            if freqs is None:
                top = min(0.45 * fld.sampling_rate_hz, 2.0 * (drive.get("frequency") or fld.sampling_rate_hz / 10))
                freqs = list(np.linspace(top / 20, top, 20))
            cfld = fld.select_sites(c["beads"]) if c["beads"] else fld
            ck = wa.complex_wavenumbers(cfld, freqs, n_waves=c["n_waves"])
            kf = ck.forward_rad_m
            entry = {"frequency_hz": list(map(float, ck.frequency_hz)), "re_k_rad_m": [float(np.real(x)) for x in kf],
                     "attenuation_np_m": [float(x) for x in ck.attenuation_np_m],
                     "residual": [float(x) for x in ck.residual], "csv": f"complex_k{tag}.csv"}
            _write_csv(out / f"complex_k{tag}.csv", ["f_hz", "re_k_rad_m", "attenuation_np_m", "residual"],
                       [ck.frequency_hz, np.real(kf), ck.attenuation_np_m, ck.residual])
            ref = None
            if comp == "ux" and plane == "sagittal" and ctx.contact_k_n is not None and ctx.mass_kg:
                fc = float(np.sqrt(4 * np.mean(ctx.contact_k_n) / ctx.mass_kg) / (2 * np.pi))
                ff = np.linspace(min(freqs), max(freqs), 300)
                ref = (ff, wa.monatomic_complex_wavenumber(ff, fc, fld.spacing_m, ctx.damping_tau_s),
                       f"monatomic chain, f_c = {fc / 1e3:.3f} kHz" + (f", tau = {ctx.damping_tau_s * 1e3:g} ms"
                                                                      if ctx.damping_tau_s else ""))
                entry["reference"] = ref[2]
            if plots:
                fig = wplots.plot_complex_k(ck, spacing_m=fld.spacing_m, reference=ref,
                                            title=f"complex k from {fld.quantity}")
                wplots.save_figure(fig, out / f"complex_k{tag}.png")
                entry["png"] = f"complex_k{tag}.png"
            details["complex_k"] = entry
        caught = [str(w.message) for w in rec if issubclass(w.category, wa.AnalysisWarning)]
    details["warnings"] = caught
    details["notes"] = list(ctx.notes)
    summary["analysis"] = details
    return summary

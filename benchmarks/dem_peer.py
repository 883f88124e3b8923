"""magran's Mindlin-Coulomb time domain side by side with a DEM code (LAMMPS, GRANULAR package).

Run:  python benchmarks/dem_peer.py            (a few minutes; needs the `lmp` executable,
      Debian package `lammps`; benchmark environment only, never a magran dependency)
      python benchmarks/dem_peer.py --quick    (shorter runs, smaller chains)

Same physics in both codes:
* beads: 440C (E = 200 GPa, nu = 0.30, rho = 7650 kg/m^3), R = 7.9375 mm;
* normal law: Hertz, F_N = (4/3) E* sqrt(R*) delta^(3/2) (LAMMPS `hertz/material`, no damping);
* tangential law: K_S = 8 G* a, a = sqrt(R* delta), incremental history rescaled on unloading,
  Coulomb limit mu F_N (LAMMPS `tangential mindlin_rescale/force NULL 0 mu`; magran
  `contact_law="mindlin-coulomb"`); no twisting/rolling resistance is excited by these in-plane
  drives (LAMMPS `twisting none`);
* static loads F0 of the scenes applied as constant external forces (LAMMPS `fix addforce`), so
  the static overlaps are the Hertz delta0 of F0 and q = 0 is the equilibrium in both;
* driver: the thesis' actuator spring K_g = 1.49e8 N/m on the driver bead along the actuator
  normal, damping tau_g = 0.17 ms on its translations (LAMMPS: `fix addforce` with an atom-style
  variable K_g (u_act(t) - (x - x0)), `fix viscous` per type), chain damping tau = 2.4 ms; the
  actuator's shear spring K'_g is left out in both (LAMMPS spheres carry no rotation angle);
* velocity Verlet with the same step in both codes.

Cases: the 38-bead chain of examples/chain38_pulse.toml (F0 = 1.8 N) driven by a 10 kHz
haversine at delta/delta0 = 1 (contacts open), and the Gamma structure of
examples/repro_gamma_filter3k.toml (9 beads, F0 = 1 N, 3 kHz ramped sine, delta/delta0 = 0.32,
mu = 0.3): the end bead's recorded velocity (all in-plane components), relative L2 difference
over the record, at dt = 125 ns (and at 500 ns, and lossless). Tolerance 1 %: the schemes are
the same (velocity Verlet, the same contact update) except (i) LAMMPS' `fix viscous` damping,
taken from the half-step velocity (first order in dt; magran's is trapezoidal), whose difference
falls with dt, and (ii) LAMMPS' finite kinematics (current normals, torque arm R - delta/2)
against the small-displacement lattice model, O(u/R, delta/R) ~ 1e-4, which the threshold events
of these runs (slip onset, opening) amplify: the benchmark measures that amplification on magran
itself (mu x (1 + 1e-4)). Throughput: DOF-steps per second of both codes on the same chains (LAMMPS
integrates 6 DOF per bead; magran's 6-DOF contact-law kernel with dofs="full", and its own
choice of DOFs), same machine, same run.

Writes benchmarks/results/dem_peer.json and benchmarks/results/dem_peer.png.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dynamics import contact as hm  # noqa: E402
from dynamics import drives as dr  # noqa: E402
from dynamics import structures as st  # noqa: E402
from dynamics import timedomain as td  # noqa: E402

R, E, NU, RHO = 7.9375e-3, 200e9, 0.30, 7650.0
TAU, K_G, TAU_G = 2.4e-3, 1.49e8, 0.17e-3
DRIVER = td.Driver(K_g=K_G, tau_g=TAU_G, K_g_shear=0.0, tau_g_shear=TAU_G)  # isotropic driver damping
LMP = shutil.which("lmp") or shutil.which("lmp_serial")
TIMER = "cpu_seconds"  # magran: process CPU time of the integration (LAMMPS: loop time x its CPU share)


def gamma_net(F0=1.0, mu=0.3):
    """The Gamma structure exactly as pipelines builds examples/repro_gamma_filter3k.toml."""
    m, I = st.ball_mass_inertia(R, RHO)
    kn = hm.normal_stiffness(F0, R, E, NU, R)
    ks = hm.shear_stiffness(F0, R, E, NU, R)
    kt = hm.torsion_stiffness(F0, R, E, NU, R)
    A = hm.hertz_coefficient(R, E, NU, R)
    return st.gamma_structure(5, 5, R, m, I, kn, ks, kt, loads=F0, hertz_A=A, friction=mu)


def delta0(net, c=0):
    con = net.contacts[c]
    return (con.load / con.hertz_A) ** (2.0 / 3.0)


def static_external_forces(net):
    """(nb, 3) constant forces that balance the static contact loads (the magnets' pull)."""
    f = np.zeros((net.n_beads, 3))
    for c in net.contacts:
        f[c.i] += c.load * c.normal
        if c.j >= 0:
            f[c.j] -= c.load * c.normal
    return f


def lammps_positions(net):
    """Bead centres with every bead-bead contact overlapped by its Hertz delta0 (tree networks:
    walk from bead 0 along the contacts)."""
    pos = {0: np.zeros(3)}
    todo = [0]
    while todo:
        b = todo.pop()
        for c in net.contacts:
            if c.j < 0:
                continue
            d0 = (c.load / c.hertz_A) ** (2.0 / 3.0)
            gap = net.beads[c.i].radius + net.beads[c.j].radius - d0
            if c.i == b and c.j not in pos:
                pos[c.j] = pos[b] + gap * c.normal
                todo.append(c.j)
            elif c.j == b and c.i not in pos:
                pos[c.i] = pos[b] - gap * c.normal
                todo.append(c.i)
    return np.array([pos[b] for b in range(net.n_beads)])


def drive_expr(drive):
    """LAMMPS equal-style expression of the actuator displacement u_act(t) (m)."""
    A = drive.amplitude
    if getattr(drive, "start", 0.0) != 0.0:
        raise ValueError("drive.start must be 0 here")
    if isinstance(drive, dr.Haversine):
        f = drive.frequency
        return f"{float(A)!r}*(time<{float(1.0 / f)!r})*sin(PI*{float(f)!r}*time)^2"
    if isinstance(drive, dr.RampedSine):
        f, ramp = drive.frequency, drive.ramp
        if drive.stop is not None and math.isfinite(drive.stop):
            raise ValueError("RampedSine.stop is not translated")
        return (f"{float(A)!r}*((time<{float(ramp)!r})*time/{float(ramp)!r}+(time>={float(ramp)!r}))"
                f"*sin(2.0*PI*{float(f)!r}*time)")
    raise ValueError(f"no LAMMPS expression for {type(drive).__name__}")


def lammps_input(net, drive, *, dt, steps, mu, record_every, record_bead, driver_normal, lossless=False):
    """Input script of the same run for LAMMPS (units si)."""
    pos = lammps_positions(net)
    lo, hi = pos.min(axis=0) - 0.1, pos.max(axis=0) + 0.1
    m = net.beads[0].mass
    fext = static_external_forces(net)
    lines = [
        "units si", "atom_style sphere", "atom_modify map array", "boundary f f f", "comm_modify vel yes",
        f"region box block {float(lo[0])!r} {float(hi[0])!r} {float(lo[1])!r} {float(hi[1])!r} {float(lo[2])!r} {float(hi[2])!r}", "create_box 2 box",
    ]
    for b, p in enumerate(pos):
        lines.append(f"create_atoms {2 if b == 0 else 1} single {float(p[0])!r} {float(p[1])!r} {float(p[2])!r}")
    lines += [
        f"set type * diameter {float(2 * R)!r} density {float(RHO)!r}",
        "pair_style granular",
        f"pair_coeff * * hertz/material {float(E)!r} 0.0 {float(NU)!r} tangential mindlin_rescale/force NULL 0.0 {float(mu)!r} "
        "damping viscoelastic",
        "neighbor 1.0e-4 bin", "neigh_modify every 1000 delay 0 check yes",
        "fix integ all nve/sphere",
    ]
    if not lossless:
        # on-site damping m/tau: tau on the chain, tau_g on the driver bead (type 2)
        lines.append(f"fix damp all viscous {float(m / TAU)!r} scale 2 {float(TAU / TAU_G)!r}")
    for b in range(net.n_beads):
        if np.any(fext[b] != 0):
            lines += [f"group ext{b} id {b + 1}", f"fix ext{b} ext{b} addforce {float(fext[b][0])!r} {float(fext[b][1])!r} {float(fext[b][2])!r}"]
    n = np.asarray(driver_normal, dtype=float)
    d = -n  # actuator pushes along the drive direction x = -n (the free side of bead 0)
    x0 = pos[0]
    lines += [
        f"variable u equal {drive_expr(drive)}",
        # the actuator spring K_g along its normal: F = K_g (u_act d - (x - x0)) . n n
        f"variable s atom ({float(d[0])!r}*v_u-(x-{float(x0[0])!r}))*{float(n[0])!r}+({float(d[1])!r}*v_u-(y-{float(x0[1])!r}))*{float(n[1])!r}+"
        f"({float(d[2])!r}*v_u-(z-{float(x0[2])!r}))*{float(n[2])!r}",
        f"variable fx atom {float(K_G)!r}*v_s*{float(n[0])!r}", f"variable fy atom {float(K_G)!r}*v_s*{float(n[1])!r}",
        f"variable fz atom {float(K_G)!r}*v_s*{float(n[2])!r}",
        "group drv id 1", "fix act drv addforce v_fx v_fy v_fz",
        f"timestep {float(dt)!r}",
        f"variable ve0 equal vx[{record_bead + 1}]", f"variable ve1 equal vy[{record_bead + 1}]",
        f"variable ve2 equal vz[{record_bead + 1}]",
        "variable st equal step",
        f"fix rec all print {record_every} \"${{st}} ${{ve0}} ${{ve1}} ${{ve2}}\" file vel.txt screen no",
        "thermo 1000000000",
        f"run {steps}",
    ]
    return "\n".join(lines) + "\n"


def run_lammps(net, drive, *, dt, steps, mu, record_every, record_bead, driver_normal, lossless=False):
    with tempfile.TemporaryDirectory() as tmp:
        inp = lammps_input(net, drive, dt=dt, steps=steps, mu=mu, record_every=record_every, record_bead=record_bead,
                           driver_normal=driver_normal, lossless=lossless)
        (Path(tmp) / "in.run").write_text(inp)
        t0 = time.perf_counter()
        p = subprocess.run([LMP, "-in", "in.run", "-log", "log.lammps", "-screen", "none"], cwd=tmp,
                           capture_output=True, text=True)
        wall = time.perf_counter() - t0
        log = (Path(tmp) / "log.lammps").read_text() if (Path(tmp) / "log.lammps").exists() else ""
        if p.returncode != 0:
            raise RuntimeError(f"LAMMPS failed: {(p.stdout + p.stderr + log)[-2000:]}")
        loop = re.search(r"Loop time of ([0-9.eE+-]+) on", log)
        cpu = re.search(r"([0-9.]+)% CPU use", log)
        data = np.loadtxt(Path(tmp) / "vel.txt", comments="#", ndmin=2)
        version = re.search(r"LAMMPS \(([^)]+)\)", log)
    loop_s = float(loop.group(1))
    # CPU time of the loop (LAMMPS prints the CPU share of its wall time): the machine is shared,
    # and CPU time is what "one core" means; magran's side uses its process CPU time likewise
    cpu_s = loop_s * float(cpu.group(1)) / 100.0 if cpu else loop_s
    return {"steps": data[:, 0].astype(int), "v": data[:, 1:4], "loop_seconds": loop_s, "loop_cpu_seconds": cpu_s,
            "process_seconds": wall, "version": version.group(1) if version else None, "input": inp}


def _pair(net, drive, *, duration, dt, mu, record_bead, comps, rec_dt, lossless=False, mu_scale=1.0):
    """One magran run and one LAMMPS run of the same set-up; returns aligned end-bead velocities."""
    steps = int(round(duration / dt))
    record_every = int(round(rec_dt / dt))
    drv = td.Driver(K_g=K_G, tau_g=None, K_g_shear=0.0, tau_g_shear=None) if lossless else DRIVER
    kw = dict(duration=steps * dt, dt=dt, model="nonlinear", contact_law="mindlin-coulomb", friction=mu * mu_scale,
              damping_tau=None if lossless else TAU, driver=drv, record_every=record_every, record_beads=[record_bead])
    mg = td.simulate(net, drive, **kw)
    ds = mg.dataset
    lm = run_lammps(net, drive, dt=dt, steps=steps, mu=mu, record_every=record_every, record_bead=record_bead,
                    driver_normal=np.array([-1.0, 0.0, 0.0]), lossless=lossless)
    rows = lm["steps"] // record_every
    ok = rows < ds.time.size
    rows = rows[ok]
    cidx = {"ux": 0, "uy": 1, "uz": 2}
    v_m = np.stack([ds.velocity.sel(dof=c).values[rows, 0] for c in comps], axis=1)
    v_l = lm["v"][ok][:, [cidx[c] for c in comps]]
    return {"t": rows * record_every * dt, "magran": v_m, "lammps": v_l, "summary": mg.summary, "lmp": lm}


def _rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def compare_case(name, net, drive, *, duration, dt, mu, record_bead, comps, rec_dt=1e-5):
    """magran and LAMMPS on the same run; relative L2 difference of the end bead's velocity.

    Variants: damped (the scene's tau, tau_g) at dt and dt/4 -- LAMMPS' `fix viscous` takes the
    damping force from the half-step velocity (first order in dt), magran's Verlet takes it
    implicitly (trapezoidal, second order), so their difference falls with dt; lossless at dt
    (identical schemes: what is left is the model, i.e. LAMMPS' finite kinematics against the
    small-displacement lattice model); and magran against itself with mu x (1 + 1e-4), the
    sensitivity of the run to an O(1e-4) perturbation (slip and opening are threshold events).
    """
    coarse = _pair(net, drive, duration=duration, dt=dt, mu=mu, record_bead=record_bead, comps=comps, rec_dt=rec_dt)
    fine = _pair(net, drive, duration=duration, dt=dt / 4, mu=mu, record_bead=record_bead, comps=comps, rec_dt=rec_dt)
    loss = _pair(net, drive, duration=duration, dt=dt, mu=mu, record_bead=record_bead, comps=comps, rec_dt=rec_dt,
                 lossless=True)
    pert = _pair(net, drive, duration=duration, dt=dt, mu=mu, record_bead=record_bead, comps=comps, rec_dt=rec_dt,
                 lossless=True, mu_scale=1.0 + 1e-4)
    n = min(len(coarse["t"]), len(fine["t"]))
    s = fine["summary"]
    return {
        "case": name, "n_beads": net.n_beads, "drive": drive.describe(), "duration": duration, "dt": dt / 4,
        "dt_coarse": dt, "friction": mu, "record_bead": record_bead, "components": list(comps),
        "relative_L2_magran_vs_lammps": _rel(fine["magran"], fine["lammps"]),
        "relative_L2_damped_dt_coarse": _rel(coarse["magran"], coarse["lammps"]),
        "relative_L2_lossless_dt_coarse": _rel(loss["magran"], loss["lammps"]),
        "relative_L2_magran_dt_coarse_vs_fine": _rel(coarse["magran"][:n], fine["magran"][:n]),
        "relative_L2_lammps_dt_coarse_vs_fine": _rel(coarse["lammps"][:n], fine["lammps"][:n]),
        "relative_L2_magran_mu_perturbed_1e-4": _rel(pert["magran"], loss["magran"]),
        "magran": {"kernel": s["kernel"], "dofs": s["dofs"], "n_dofs": s["n_dofs"], "seconds": s["seconds"],
                   "cpu_seconds": s["cpu_seconds"], "contacts_opened": s.get("contacts_opened"),
                   "contacts_slipped": s.get("contacts_slipped"), "slip_step_fraction_max": s.get("slip_step_fraction_max"),
                   "open_step_fraction_max": s.get("open_step_fraction_max"),
                   "contact_dissipation": s.get("contact_dissipation"),
                   "energy_balance_residual": s["energy_balance_residual"],
                   "contact_law_effective": s["contact_law_effective"]},
        "lammps": {"loop_seconds": fine["lmp"]["loop_seconds"], "loop_cpu_seconds": fine["lmp"]["loop_cpu_seconds"],
                   "version": fine["lmp"]["version"]},
        "series": {"t": fine["t"].tolist(), "magran": fine["magran"].tolist(), "lammps": fine["lammps"].tolist()},
    }


def throughput(sizes, steps_for, mu=0.3):
    """Same chain, same drive, same steps: LAMMPS (6 DOF per bead) versus magran's 6-DOF law
    kernel (dofs="full") and magran's automatic choice, in DOF-steps (and bead-steps) per second."""
    out = []
    for n in sizes:
        net = st.hertz_chain(n, R, E, NU, RHO, 1.8, friction=mu)
        d0 = delta0(net)
        drive = dr.Haversine(20e3, 0.1 * d0)
        dt = 5e-7
        steps = steps_for(n)
        rec = max(1, steps // 10)
        kw = dict(duration=steps * dt, dt=dt, model="nonlinear", contact_law="mindlin-coulomb", damping_tau=TAU,
                  driver=DRIVER, record_every=rec, record_beads=[n - 1])
        best_full = best_auto = best_lin = 0.0
        for _ in range(5):  # best of 5: the machine is shared, a run at N = 1e4 lasts a quarter second
            full = td.simulate(net, drive, dofs="full", **kw)
            best_full = max(best_full, full.summary["n_dofs"] * steps / full.summary[TIMER])
            auto = td.simulate(net, drive, **kw)
            best_auto = max(best_auto, auto.summary["n_dofs"] * steps / auto.summary[TIMER])
            # today's law on today's generic CSR kernel, 6 DOF: the reference for the law kernel's cost
            lin = td.simulate(net, drive, dofs="full", **dict(kw, contact_law="linear-tangential"))
            best_lin = max(best_lin, lin.summary["n_dofs"] * steps / lin.summary[TIMER])
        lm_best = math.inf
        for _ in range(3):
            lm = run_lammps(net, drive, dt=dt, steps=steps, mu=mu, record_every=rec, record_bead=n - 1,
                            driver_normal=np.array([-1.0, 0.0, 0.0]))
            lm_best = min(lm_best, lm["loop_cpu_seconds"])
        lm_rate = 6 * n * steps / lm_best
        row = {"n_beads": n, "steps": steps, "lammps_dof_steps_per_s": lm_rate, "lammps_bead_steps_per_s": n * steps / lm_best,
               "magran_full_dof_steps_per_s": best_full, "magran_full_kernel": full.summary["kernel"],
               "magran_linear_tangential_full_dof_steps_per_s": best_lin, "magran_linear_tangential_kernel": lin.summary["kernel"],
               "magran_auto_dof_steps_per_s": best_auto, "magran_auto_kernel": auto.summary["kernel"],
               "magran_auto_dofs": auto.summary["dofs"],
               "magran_auto_bead_steps_per_s": best_auto / (auto.summary["n_dofs"] / n),
               "ratio_full_vs_lammps": best_full / lm_rate,
               # CPU time per contact update and step, everything included (integration, drive,
               # energy checks): a chain of n beads has n - 1 contacts in both codes
               "magran_full_ns_per_contact_step": 1e9 * 6 * n / best_full / (n - 1),
               "lammps_ns_per_contact_step": 1e9 * lm_best / (steps * (n - 1)),
               "ratio_auto_vs_lammps_bead_steps": (best_auto / (auto.summary["n_dofs"] / n)) / (n * steps / lm_best)}
        out.append(row)
        print(f"  N = {n}: LAMMPS {lm_rate:.3g} DOF-steps/s ({row['lammps_ns_per_contact_step']:.0f} ns per contact "
              f"update), magran 6-DOF law kernel {best_full:.3g} ({row['magran_full_ns_per_contact_step']:.0f} ns; "
              f"{row['ratio_full_vs_lammps']:.1f}x), magran auto ({auto.summary['kernel']}) "
              f"{row['ratio_auto_vs_lammps_bead_steps']:.1f}x in bead-steps", flush=True)
    return out


def plot(result, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = result["cases"]
    fig, axes = plt.subplots(2, 2, figsize=(13, 9), dpi=110)
    for ax, c in zip(axes.flat[:2], cases):
        t = np.asarray(c["series"]["t"]) * 1e3
        vm, vl = np.asarray(c["series"]["magran"]), np.asarray(c["series"]["lammps"])
        for k, comp in enumerate(c["components"]):
            ax.plot(t, vl[:, k] * 1e3, "-", color=f"C{k}", lw=2.5, alpha=0.45, label=f"LAMMPS v_{comp[-1]}")
            ax.plot(t, vm[:, k] * 1e3, "--", color=f"C{k}", lw=1.0, label=f"magran v_{comp[-1]}")
        ax.set_xlabel("time (ms)")
        ax.set_ylabel(f"velocity of bead {c['record_bead']} (mm/s)")
        ax.set_title(f"{c['case']}\nrelative L2 difference {100 * c['relative_L2_magran_vs_lammps']:.3f} % at dt = "
                     f"{c['dt'] * 1e9:.0f} ns ({100 * c['relative_L2_damped_dt_coarse']:.2f} % at {c['dt_coarse'] * 1e9:.0f} ns; "
                     f"lossless {100 * c['relative_L2_lossless_dt_coarse']:.2g} %)\nslipping contacts "
                     f"{c['magran']['contacts_slipped'] if c['magran']['contacts_slipped'] is not None else 'n/a (longitudinal: no tangential DOFs)'}"
                     f", opened {c['magran']['contacts_opened'] if c['magran']['contacts_opened'] is not None else 'n/a'}", fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
    ax = axes.flat[2]
    c = cases[1]
    t = np.asarray(c["series"]["t"]) * 1e3
    vm, vl = np.asarray(c["series"]["magran"]), np.asarray(c["series"]["lammps"])
    for k, comp in enumerate(c["components"]):
        ax.plot(t, (vm[:, k] - vl[:, k]) * 1e3, color=f"C{k}", lw=0.8, label=f"magran - LAMMPS, v_{comp[-1]}")
    ax.set_xlabel("time (ms)")
    ax.set_ylabel("difference (mm/s)")
    ax.set_title(f"{c['case']}: difference of the two codes", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax = axes.flat[3]
    tp = result["throughput"]
    n = [r["n_beads"] for r in tp]
    ax.loglog(n, [r["lammps_dof_steps_per_s"] for r in tp], "D-", color="C3", label="LAMMPS granular (6 DOF/bead)")
    ax.loglog(n, [r["magran_full_dof_steps_per_s"] for r in tp], "o-", color="C0",
              label="magran Mindlin-Coulomb, 6-DOF law kernel")
    ax.loglog(n, [r["magran_linear_tangential_full_dof_steps_per_s"] for r in tp], "v:", color="C1",
              label="magran linear-tangential, generic CSR kernel, 6 DOF")
    ax.loglog(n, [r["magran_auto_dof_steps_per_s"] for r in tp], "s-", color="C2",
              label=f"magran, automatic DOFs ({tp[0]['magran_auto_dofs']}, {tp[0]['magran_auto_kernel']})")
    ax.axhline(3e7, color="k", ls=":", label="target 3e7 DOF-steps/s")
    ax.set_ylim(5e6, 1e9)
    for r in tp:
        ax.annotate(f"{r['ratio_full_vs_lammps']:.1f}x", (r["n_beads"], r["magran_full_dof_steps_per_s"]),
                    textcoords="offset points", xytext=(6, -12), fontsize=8, color="C0")
        ax.annotate(f"{r['ratio_auto_vs_lammps_bead_steps']:.0f}x in bead-steps", (r["n_beads"], r["magran_auto_dof_steps_per_s"]),
                    textcoords="offset points", xytext=(-30, 7), fontsize=8, color="C2")
    ax.set_xlabel("chain length (beads)")
    ax.set_ylabel("DOF-steps per CPU second (one core)")
    last = tp[-1]
    ns = (f"\nCPU ns per contact update at N = {last['n_beads']}: magran {last['magran_full_ns_per_contact_step']:.0f}, "
          f"LAMMPS {last['lammps_ns_per_contact_step']:.0f}" if "lammps_ns_per_contact_step" in last else "")
    ax.set_title("throughput, same chain and drive, same run" + ns, fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.suptitle(f"magran vs LAMMPS ({result['lammps_version']}), Hertz + Mindlin (rescaled, incremental) + Coulomb, "
                 f"velocity Verlet, same step; load average {result['load_average_at_start'][0]:.2f}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--replot", action="store_true", help="redraw the PNG from the JSON of the last run")
    a = ap.parse_args()
    if a.replot:
        res_dir = ROOT / "benchmarks" / "results"
        plot(json.loads((res_dir / "dem_peer.json").read_text()), res_dir / "dem_peer.png")
        return
    if LMP is None:
        sys.exit("dem_peer: no LAMMPS executable (lmp) on PATH: install the Debian package 'lammps'")
    outdir = ROOT / "benchmarks" / "results"
    outdir.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    result = {"machine": {"platform": platform.platform(), "python": platform.python_version(), "cpu_count": os.cpu_count()},
              "load_average_at_start": os.getloadavg(), "cases": []}
    chain = st.hertz_chain(38, R, E, NU, RHO, 1.8, friction=0.3)
    g = gamma_net()
    q = 0.5 if a.quick else 1.0
    print("chain38 ...", flush=True)
    result["cases"].append(compare_case("38-bead chain, 10 kHz haversine, delta/delta0 = 1 (contacts open)", chain,
                                        dr.Haversine(10e3, 1.0 * delta0(chain)), duration=3e-3 * q, dt=5e-7, mu=0.3,
                                        record_bead=37, comps=("ux",)))
    print("gamma ...", flush=True)
    result["cases"].append(compare_case("Gamma structure, 3 kHz ramped sine, delta/delta0 = 0.32, mu = 0.3", g,
                                        dr.RampedSine(3000.0, 0.32 * delta0(g), ramp=2e-3), duration=12e-3 * q, dt=5e-7,
                                        mu=0.3, record_bead=8, comps=("ux", "uz")))
    for c in result["cases"]:
        print(f"  {c['case']}: L2 {c['relative_L2_magran_vs_lammps']:.2e} at dt = {c['dt']:.3g} s "
              f"({c['relative_L2_damped_dt_coarse']:.2e} at 4 dt; lossless {c['relative_L2_lossless_dt_coarse']:.2e}; "
              f"magran's sensitivity to mu x (1 + 1e-4): {c['relative_L2_magran_mu_perturbed_1e-4']:.2e})")
    result["lammps_version"] = result["cases"][0]["lammps"]["version"]
    print("throughput ...", flush=True)
    sizes = [38, 1000, 10_000] if not a.quick else [38, 1000]
    result["throughput"] = throughput(sizes, lambda n: int(min(20000, max(200, 2e7 / (6 * n)))) if not a.quick
                                      else int(min(4000, max(100, 2e6 / (6 * n)))))
    big = [r for r in result["throughput"] if r["n_beads"] >= 1000]
    result["targets"] = {
        "relative_L2_target": 0.01,
        "relative_L2": {c["case"]: c["relative_L2_magran_vs_lammps"] for c in result["cases"]},
        "magran_full_dof_steps_per_s_N>=1000_min": min(r["magran_full_dof_steps_per_s"] for r in big) if big else None,
        "target_dof_steps_per_s": 3e7,
        "ratio_vs_lammps_same_chain_min": min(r["ratio_full_vs_lammps"] for r in result["throughput"]),
        "ratio_auto_dofs_vs_lammps_bead_steps_min": min(r["ratio_auto_vs_lammps_bead_steps"] for r in result["throughput"]),
        "target_ratio": 10,
    }
    result["load_average_at_end"] = os.getloadavg()
    result["benchmark_seconds"] = time.time() - t0
    t = result["targets"]
    result["closing_note"] = (
        "; ".join(f"{k}: relative L2 difference of the end bead's velocity {v:.2e}" for k, v in t["relative_L2"].items())
        + f" (target 1e-2); magran's 6-DOF Mindlin-Coulomb kernel {t['magran_full_dof_steps_per_s_N>=1000_min']:.3g} "
          f"DOF-steps/s at N >= 1000 (target 3e7), at least {t['ratio_vs_lammps_same_chain_min']:.1f}x LAMMPS's "
          f"DOF-steps/s on the same chains at the same 6 DOF per bead (target 10x: not met at equal DOF count; "
          f"CPU ns per contact update at the largest chain: magran {big[-1]['magran_full_ns_per_contact_step']:.0f}, "
          f"LAMMPS {big[-1]['lammps_ns_per_contact_step']:.0f}), "
          f"at least {t['ratio_auto_dofs_vs_lammps_bead_steps_min']:.0f}x LAMMPS in bead-steps when magran models "
          f"only the DOFs the axial drive moves; CPU times of the integration loops, load average "
          + ", ".join(f"{x:.2f}" for x in result["load_average_at_start"]) + " at start.")
    for c in result["cases"]:
        c["lammps"]["input_head"] = None
    (outdir / "dem_peer.json").write_text(json.dumps(result, indent=1, default=float) + "\n")
    plot(result, outdir / "dem_peer.png")
    print(json.dumps(result["targets"], indent=2))
    print(result["closing_note"])


if __name__ == "__main__":
    main()

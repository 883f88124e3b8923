"""Time-domain engine: accuracy versus cost, throughput versus chain length, memory at 10^6 beads.

Run:  python benchmarks/timedomain.py            (about 5-8 minutes on one core)
      python benchmarks/timedomain.py --quick    (smaller sweep, for a smoke test)

1. Work-precision (38-bead chain, F0 = 1.8 N, tau = 2.4 ms, driver K_g/tau_g of the thesis):
   error = max |u - u_ref| / max |u_ref| over all beads and recorded times (every 10 us) versus
   the wall time of the integration, for velocity Verlet, RK4, the exact propagator (linear
   only) and scipy solve_ivp DOP853 (the reference a user would otherwise reach for), all in
   this same run. Cases: linear (Gaussian burst 3 kHz, reference = exact propagator at
   dt = 0.25 us), weakly nonlinear Hertz (delta/delta0 = 0.1) and strongly nonlinear Hertz
   (haversine 10 kHz, delta/delta0 = 1, contacts open), both against DOP853 at rtol = 1e-13.
   The speed-up at equal accuracy is t_DOP853(eps) / min over compiled integrators t(eps),
   interpolated log-log on each curve.
2. Throughput of the nonlinear longitudinal chain (Verlet; fused chain kernel and generic CSR
   kernel; RK4) versus chain length 38 .. 10^5 beads, in DOF-steps per second.
3. A 10^6-bead nonlinear run with decimated recording in a fresh subprocess: peak resident
   memory (ru_maxrss) and throughput.

Writes benchmarks/results/timedomain.json and benchmarks/results/timedomain.png.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dynamics import drives as dr  # noqa: E402
from dynamics import structures as st  # noqa: E402
from dynamics import timedomain as td  # noqa: E402

R, E, NU, RHO, F0 = 7.9375e-3, 200e9, 0.30, 7650.0, 1.8
REC_DT = 1e-5  # recording interval, s (common to every run so errors compare like with like)
# CPU time of the process for the integration: the machine is shared (load > 2 on 2 cores
# during these runs), and CPU time is what "one core" means; wall time is also recorded
TIMER = "cpu_seconds"


def chain(n):
    return st.hertz_chain(n, R, E, NU, RHO, F0)


def delta0():
    c = chain(2).contacts[0]
    return (c.load / c.hertz_A) ** (2 / 3)


def run(net, drive, model, integrator, duration, *, dt=None, rtol=None, repeat=3):
    kw = dict(duration=duration, model=model, integrator=integrator, damping_tau=2.4e-3)
    if integrator == "dop853":
        kw.update(dt=REC_DT, record_every=1, rtol=rtol)
        repeat = min(repeat, 2)
    else:
        kw.update(dt=dt, record_every=int(round(REC_DT / dt)))
    best, res = math.inf, None
    for _ in range(repeat):
        res = td.simulate(net, drive, **kw)
        best = min(best, res.summary[TIMER])
    return res.dataset.displacement.values, best, res.summary


def work_precision(case, quick=False):
    net = chain(38)
    d0 = delta0()
    if case == "linear":
        drive, model, T = dr.GaussianBurst(3000.0, 5, 1e-9), "linear", 5e-3
    elif case == "nonlinear":
        drive, model, T = dr.GaussianBurst(3000.0, 5, 0.1 * d0), "nonlinear", 5e-3
    else:
        drive, model, T = dr.Haversine(10e3, 1.0 * d0), "nonlinear", 3e-3
    if model == "linear":
        ref, _, _ = run(net, drive, model, "exact", T, dt=REC_DT / 40, repeat=1)
        ref_name = "exact propagator, dt = 0.25 us"
    else:
        ref, _, _ = run(net, drive, model, "dop853", T, rtol=1e-13, repeat=1)
        ref_name = "DOP853, rtol = 1e-13"
        # the reference itself, checked against RK4 at a tiny step
        chk, _, _ = run(net, drive, model, "rk4", T, dt=REC_DT / 80, repeat=1)
    scale = np.abs(ref).max()
    out = {"case": case, "model": model, "drive": drive.describe(), "duration": T, "reference": ref_name, "curves": {}}
    if model != "linear":
        out["reference_vs_rk4_dt_0.125us"] = float(np.abs(chk - ref).max() / scale)
    div = [1, 2, 4, 8, 16, 32, 64] if not quick else [1, 4, 16]
    sweeps = {"verlet": [REC_DT / k for k in div], "rk4": [REC_DT / k for k in div[:-1]],
              "verlet4": [REC_DT / k for k in div[:-1]], "verlet6": [REC_DT / k for k in div[:-2]]}
    if model == "linear":
        sweeps["exact"] = [REC_DT / k for k in (1, 2, 4, 8, 16)]
    for integ, dts in sweeps.items():
        pts = []
        for dt in dts:
            try:
                x, sec, s = run(net, drive, model, integ, T, dt=dt)
            except (ValueError, ArithmeticError) as exc:  # beyond the stability limit
                pts.append({"dt": dt, "error": None, "seconds": None, "note": str(exc)[:120]})
                continue
            pts.append({"dt": dt, "error": float(np.abs(x - ref).max() / scale), "seconds": sec})
        out["curves"][integ] = pts
    pts = []
    for rtol in ([1e-3, 1e-5, 1e-7, 1e-9, 1e-11] if not quick else [1e-4, 1e-8]):
        x, sec, s = run(net, drive, model, "dop853", T, rtol=rtol)
        pts.append({"rtol": rtol, "error": float(np.abs(x - ref).max() / scale), "seconds": sec})
    out["curves"]["dop853"] = pts
    out["speedup_vs_dop853"] = speedups(out["curves"])
    return out


def _time_at(points, eps):
    """Wall time to reach error eps on a curve (log-log interpolation; None if out of range)."""
    p = sorted([(q["error"], q["seconds"]) for q in points if q.get("error") and q.get("seconds")], key=lambda t: -t[0])
    if not p:
        return None
    errs = np.log([a for a, _ in p])
    secs = np.log([b for _, b in p])
    le = math.log(eps)
    if le > errs[0]:
        return float(math.exp(secs[0]))  # already more accurate than eps at the cheapest point
    if le < errs[-1]:
        return None
    # cost can only grow as error falls: take the cheapest point reaching eps
    # (interpolated between the bracketing points)
    for k in range(len(p) - 1):
        if errs[k] >= le >= errs[k + 1]:
            w = (le - errs[k]) / (errs[k + 1] - errs[k]) if errs[k + 1] != errs[k] else 0.0
            return float(math.exp(secs[k] + w * (secs[k + 1] - secs[k])))
    return None


def speedups(curves):
    res = {}
    for eps in (1e-2, 1e-3, 1e-4, 1e-6):
        t_ref = _time_at(curves["dop853"], eps)
        best = None
        for name, pts in curves.items():
            if name == "dop853":
                continue
            t = _time_at(pts, eps)
            if t is not None and (best is None or t < best[1]):
                best = (name, t)
        res[f"{eps:.0e}"] = None if (t_ref is None or best is None) else {
            "dop853_seconds": t_ref, "best": best[0], "best_seconds": best[1], "ratio": t_ref / best[1]}
    return res


def throughput(quick=False):
    sizes = [38, 316, 1000, 10_000, 100_000] if not quick else [38, 1000]
    out = []
    d0 = delta0()
    for n in sizes:
        net = chain(n)
        drive = dr.Haversine(20e3, 0.1 * d0)
        steps = int(min(200_000, max(500, 3e8 / n)))
        if quick:
            steps //= 10
        row = {"n_beads": n, "steps": steps}
        rec = max(1, steps // 20)
        beads = [0, n // 2, n - 1]
        for label, integ, kernel, frac in (("verlet_chain", "verlet", "chain", 1), ("verlet_generic", "verlet", "generic", 1),
                                           ("rk4", "rk4", "auto", 4)):
            s = max(100, steps // frac)
            best = 0.0
            for _ in range(3 if not quick else 1):  # best of 3: the machine is shared
                res = td.simulate(net, drive, duration=s * 1.25e-6, dt=1.25e-6, model="nonlinear", integrator=integ,
                                  kernel=kernel, record_every=max(1, s // 20), record_beads=beads, damping_tau=2.4e-3)
                best = max(best, res.summary["n_dofs"] * res.summary["steps"] / max(res.summary[TIMER], 1e-9))
            row[label] = best
            row[label + "_kernel"] = res.summary["kernel"]
        out.append(row)
        print(f"  N = {n:>7}: " + ", ".join(f"{k} {v:.3g}" for k, v in row.items() if isinstance(v, float)), flush=True)
    return out


def million_child(n: int, steps: int):
    """Run in a fresh process: build, simulate with decimated recording, report peak RSS."""
    t0 = time.perf_counter()
    net = chain(n)
    t_net = time.perf_counter() - t0
    rss_net = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    d0 = delta0()
    t1 = time.perf_counter()
    res = td.simulate(net, dr.Haversine(20e3, 0.1 * d0), duration=steps * 1.25e-6, dt=1.25e-6, model="nonlinear",
                      record_every=steps // 4, damping_tau=2.4e-3)
    t_sim = time.perf_counter() - t1
    ds = res.dataset
    print(json.dumps({
        "n_beads": n, "steps": steps, "record_every": steps // 4, "recorded_shape": list(ds.displacement.shape),
        "recorded_MB": float((ds.displacement.nbytes + ds.velocity.nbytes) / 2**20),
        "network_build_seconds": t_net, "simulate_total_seconds": t_sim, "integration_seconds": res.summary["seconds"],
        "dof_steps_per_second": res.summary["dof_steps_per_second"],
        "dof_steps_per_cpu_second": res.summary["n_dofs"] * steps / res.summary["cpu_seconds"], "kernel": res.summary["kernel"],
        "integration_cpu_seconds": res.summary["cpu_seconds"],
        "peak_rss_MB_after_network": rss_net,
        "peak_rss_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "finite": bool(np.all(np.isfinite(ds.displacement.values))),
    }))


def plot(result, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    wp = result["work_precision"]
    fig, axes = plt.subplots(2, 2, figsize=(12, 9.5), dpi=110)
    styles = {"verlet": ("o-", "C0"), "rk4": ("s-", "C1"), "exact": ("^-", "C2"), "dop853": ("D--", "C3"),
              "verlet4": ("v-", "C4"), "verlet6": ("P-", "C5")}
    titles = {"linear": "linear chain (38 beads)", "nonlinear": "Hertz, delta/delta0 = 0.1",
              "strong": "Hertz, delta/delta0 = 1 (contacts open)"}
    for ax, case in zip(axes.flat[:3], wp):
        for name, pts in case["curves"].items():
            p = [(q["seconds"], q["error"]) for q in pts if q.get("error") and q.get("seconds")]
            if not p:
                continue
            x, y = zip(*p)
            m, c = styles[name]
            ax.loglog(x, y, m, color=c, label={"dop853": "scipy solve_ivp DOP853", "verlet4": "verlet4 (Yoshida)",
                                               "verlet6": "verlet6 (Yoshida)"}.get(name, name))
        parts = [f"{k}: {v['ratio']:.0f}x ({v['best']})" for k, v in case["speedup_vs_dop853"].items() if v]
        note = "\nspeed-up vs DOP853 at equal error " + ", ".join(parts[:2]) + ("\n" + ", ".join(parts[2:]) if parts[2:] else "")
        ax.set_title(titles[case["case"]] + note, fontsize=10)
        ax.set_xlabel("CPU time of the integration (s)")
        ax.set_ylabel("max relative error vs reference")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    ax = axes.flat[3]
    tp = result["throughput"]
    n = [r["n_beads"] for r in tp]
    for key, m, lab in (("verlet_chain", "o-", "Verlet, fused chain kernel"), ("verlet_generic", "s-", "Verlet, generic CSR kernel"),
                        ("rk4", "^-", "RK4, fused chain kernel (4 force evaluations/step)")):
        ax.loglog(n, [r[key] for r in tp], m, label=lab)
    mil = result.get("million")
    if mil and "dof_steps_per_cpu_second" in mil:
        ax.loglog([mil["n_beads"]], [mil["dof_steps_per_cpu_second"]], "*", ms=14, color="C0",
                  label=f"10^6 beads, peak RSS {mil['peak_rss_MB']:.0f} MB")
    ax.axhline(5e7, color="k", ls=":", label="target 5e7 DOF-steps/s")
    ax.set_xlabel("chain length (beads = DOFs, longitudinal)")
    ax.set_ylabel("DOF-steps per CPU second (one core)")
    ax.set_title("Hertz chain throughput versus length", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.suptitle("magran time-domain engine: accuracy versus cost (same run, same machine)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def closing_note(result) -> str:
    """One paragraph with the figures, for the JSON and the report."""
    t = result["targets"]
    parts = [f"Hertz chain, fused Verlet kernel: {t['dof_steps_per_second_N>=1000_min']:.3g} DOF-steps per CPU second at "
             f"N >= 1000 (target 5e7)"]
    mil = result.get("million") or {}
    if "peak_rss_MB" in mil:
        parts.append(f"10^6 beads, {mil['steps']} steps with decimated recording: peak RSS {mil['peak_rss_MB']:.0f} MB "
                     f"(target < 2048; {mil['peak_rss_MB_after_network']:.0f} MB of it is the lattice Network object), "
                     f"{mil['dof_steps_per_cpu_second']:.3g} DOF-steps per CPU second")
    for c in result["work_precision"]:
        sp = ", ".join(f"{k}: {v['ratio']:.0f}x ({v['best']})" for k, v in c["speedup_vs_dop853"].items() if v)
        parts.append(f"{c['case']}: speed-up over solve_ivp DOP853 at equal max relative error {sp}")
    parts.append("CPU times on a shared 2-core machine (load average "
                 + ", ".join(f"{x:.1f}" for x in result.get("load_average_at_start", [])) + "); DOP853 runs a NumPy "
                 "slicing right-hand side without a step bound, the compiled runs exclude compilation")
    return "; ".join(parts) + "."


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--million-child", type=int, nargs=2, metavar=("N", "STEPS"), help=argparse.SUPPRESS)
    ap.add_argument("--skip-million", action="store_true")
    a = ap.parse_args()
    if a.million_child:
        million_child(*a.million_child)
        return
    outdir = ROOT / "benchmarks" / "results"
    outdir.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    result = {"machine": {"platform": platform.platform(), "python": platform.python_version(), "cpu_count": os.cpu_count()},
              "note": "CPU times (time.process_time) of the integration only, compilation excluded (numba cache warm); "
                      "the machine is shared with other jobs, so wall times are noisier",
              "load_average_at_start": os.getloadavg()}
    wp = []
    for case in ("linear", "nonlinear", "strong"):
        print(f"work-precision: {case}", flush=True)
        wp.append(work_precision(case, a.quick))
        print("  speed-up vs DOP853:", json.dumps(wp[-1]["speedup_vs_dop853"]), flush=True)
    result["work_precision"] = wp
    print("throughput:", flush=True)
    result["throughput"] = throughput(a.quick)
    if not a.skip_million:
        n, steps = (1_000_000, 2000) if not a.quick else (100_000, 400)
        print(f"{n}-bead run in a subprocess ...", flush=True)
        p = subprocess.run([sys.executable, __file__, "--million-child", str(n), str(steps)], capture_output=True, text=True,
                           cwd=str(ROOT))
        try:
            result["million"] = json.loads(p.stdout.strip().splitlines()[-1])
        except (IndexError, json.JSONDecodeError):
            result["million"] = {"error": (p.stderr or p.stdout)[-500:]}
        print("  ", result["million"], flush=True)
    big = [r for r in result["throughput"] if r["n_beads"] >= 1000]
    sp = {c["case"]: c["speedup_vs_dop853"] for c in wp}
    result["targets"] = {
        "dof_steps_per_second_N>=1000_min": min(r["verlet_chain"] for r in big) if big else None,
        "target_dof_steps_per_second": 5e7,
        "speedup_vs_dop853_at_1e-4": {k: (v.get("1e-04") or {}).get("ratio") for k, v in sp.items()},
        "target_speedup": 100,
        "million_peak_rss_MB": result.get("million", {}).get("peak_rss_MB"),
        "target_peak_rss_MB": 2048,
    }
    result["benchmark_seconds"] = time.time() - t0
    result["closing_note"] = closing_note(result)
    (outdir / "timedomain.json").write_text(json.dumps(result, indent=2, default=float) + "\n")
    plot(result, outdir / "timedomain.png")
    print(json.dumps(result["targets"], indent=2))
    print(result["closing_note"])


if __name__ == "__main__":
    main()

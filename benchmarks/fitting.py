"""Inverse fits: calibration of the stated uncertainties, accuracy versus noise, cost versus the
alternative a user would reach for, and the band-edge inversion against its closed form.

    python benchmarks/fitting.py [--realisations 12]

Writes benchmarks/results/fitting.json and benchmarks/results/fitting.png.

Synthetic truth: 38-bead free chain, 15.875 mm 440C beads, F0 = 1.8 N, tau = 2.4 ms, 20 kHz
haversine of 1 nm, 4 ms at 100 kHz, simulated by velocity Verlet at dt = 0.5 us (linear model),
plus white noise; the fits use the exact matrix-exponential propagator.
"""
from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from dynamics import drives as dr
from dynamics import fitting as ft
from dynamics import timedomain as td
from dynamics.dispersion import analytic_cutoffs
from dynamics.structures import ChainStiffness, ball_mass_inertia, hertz_chain

R = 15.875e-3 / 2
E, NU, RHO = 200e9, 0.30, 7650.0
F0_TRUE, TAU_TRUE = 1.8, 2.4e-3
OUT = Path(__file__).resolve().parent / "results"


def clean_record():
    net = hertz_chain(38, R, E, NU, RHO, F0_TRUE)
    drive = dr.Haversine(20e3, 1e-9)
    res = td.simulate(net, drive, duration=4e-3, damping_tau=TAU_TRUE, integrator="verlet", dt=0.5e-6, record_every=20)
    # engine=None: fit with the exact propagator rather than rerunning the generating Verlet
    return replace(ft.ChainRecord.from_dataset(res.dataset), engine=None), drive


def noisy(rec, level, seed):
    rng = np.random.default_rng(seed)
    return replace(rec, values=rec.values + level * np.abs(rec.values).max() * rng.standard_normal(rec.values.shape))


def nelder_mead_fit(rec, setup, drive, F0_start, tau_start):
    """What a user would write first: Nelder-Mead on the sum of squares, the engine's default
    integrator (Verlet, dt auto) as the forward model, same parameters (ln F0, ln tau)."""
    idx = None
    n_eval = [0]

    def cost(p):
        nonlocal idx
        F0, tau = np.exp(p[0]), np.exp(p[1])
        res = td.simulate(setup.network(F0), drive, duration=rec.time_s[-1], damping_tau=tau, integrator="verlet",
                          dt=1.25e-6, record_every=8)
        n_eval[0] += 1
        y = res.dataset.displacement.values[:, :, 0]
        return float(np.sum((y[: rec.n_time] - rec.values) ** 2))

    t0 = time.perf_counter()
    r = minimize(cost, [np.log(F0_start), np.log(tau_start)], method="Nelder-Mead",
                 options={"xatol": 1e-5, "fatol": 1e-12 * cost([np.log(F0_start), np.log(tau_start)]), "maxfev": 400})
    return float(np.exp(r.x[0])), float(np.exp(r.x[1])), n_eval[0], time.perf_counter() - t0


def band_edge_accuracy():
    """Known K~_S -> closed-form k = 0 edge (SPEC §8) -> fitted K~_S, over three decades."""
    m, I = ball_mass_inertia(R, RHO)
    rows = []
    for Kt in np.geomspace(2e5, 1.2e7, 7):
        st = ChainStiffness.from_loads(4.0, R, E, NU, F=10.0, E_substrate=160e9, nu_substrate=0.24, Kt_S=float(Kt))
        f_edge = analytic_cutoffs(st, R, m, I)["sagittal"]["k0"][0]
        t0 = time.perf_counter()
        r = ft.fit_substrate_shear_stiffness(f_edge, F0=4.0, F=10.0, radius=R, E=E, nu=NU, rho=RHO,
                                             band_edge_sigma_hz=10.0, E_substrate=160e9, nu_substrate=0.24)
        rows.append({"Kt_S_true": float(Kt), "edge_hz": float(f_edge), "Kt_S_fit": r.Kt_S,
                     "relative_error": abs(r.Kt_S / Kt - 1), "sigma_per_10Hz": r.Kt_S_sigma,
                     "seconds": time.perf_counter() - t0})
    return rows


def plot(out: dict) -> None:
    """The 2 x 2 chart of benchmarks/results/fitting.png from the result dict."""
    calib, summary, sweep, cost = out["calibration"], out["calibration_summary"], out["noise_sweep"], out["cost"]
    F = np.array([c["F0"] for c in calib])
    Fs = np.array([c["F0_sigma"] for c in calib])
    T = np.array([c["tau"] for c in calib])
    Ts = np.array([c["tau_sigma"] for c in calib])
    zF, zT = (F - F0_TRUE) / Fs, (T - TAU_TRUE) / Ts
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 2, figsize=(11, 8), dpi=110)
    z = np.linspace(-3.5, 3.5, 200)
    for a, zz, name in ((ax[0, 0], zF, "F0"), (ax[0, 1], zT, "tau")):
        a.hist(zz, bins=np.linspace(-3.5, 3.5, 15), density=True, color="C0", alpha=0.6,
               label=f"{len(zz)} noise realisations (2 %)")
        a.plot(z, np.exp(-z**2 / 2) / np.sqrt(2 * np.pi), "k-", label="N(0, 1): stated sigma exact")
        a.set_xlabel(f"({name}_fit - {name}_true) / stated sigma")
        a.set_ylabel("density")
        a.set_title(f"{name}: spread / stated sigma = {summary[name + '_std_over_sigma']:.2f}", fontsize=10)
        a.legend(fontsize=8)
    lv = [s["noise"] * 100 for s in sweep]
    a = ax[1, 0]
    a.loglog(lv, [s["F0_error"] for s in sweep], "o-", color="C0", label="F0 error")
    a.loglog(lv, [s["F0_rel_sigma"] for s in sweep], "o--", color="C0", alpha=0.5, label="F0 stated sigma")
    a.loglog(lv, [s["tau_error"] for s in sweep], "s-", color="C3", label="tau error")
    a.loglog(lv, [s["tau_rel_sigma"] for s in sweep], "s--", color="C3", alpha=0.5, label="tau stated sigma")
    a.set_xlabel("noise (% of peak displacement, white)")
    a.set_ylabel("relative error / relative sigma")
    a.set_title("accuracy versus noise (one realisation each)", fontsize=10)
    a.grid(alpha=0.3, which="both")
    a.legend(fontsize=8)
    a = ax[1, 1]
    names = ["least squares\nexact propagator", "least squares\nVerlet", "Nelder-Mead\nVerlet"]
    secs = [cost["lsq_exact"]["seconds"], cost["lsq_verlet"]["seconds"], cost["nelder_mead_verlet"]["seconds"]]
    evs = [cost["lsq_exact"]["evaluations"], cost["lsq_verlet"]["evaluations"], cost["nelder_mead_verlet"]["evaluations"]]
    bars = a.bar(names, secs, color=["C2", "C1", "C7"])
    for b, n in zip(bars, evs):
        a.text(b.get_x() + b.get_width() / 2, b.get_height(), f"{n} runs", ha="center", va="bottom", fontsize=8)
    a.set_ylabel("wall time of the fit (s)")
    runs = cost["nelder_mead_verlet"]["evaluations"] / cost["lsq_verlet"]["evaluations"]
    a.set_title(f"one record, same Verlet model: least squares needs {runs:.1f}x fewer runs than\n"
                f"Nelder-Mead; the exact propagator (no time-step bias) takes "
                f"{cost['exact_over_verlet_time']:.1f}x Verlet's time", fontsize=9)
    fig.suptitle("magran fit: 38-bead free chain, F0 = 1.8 N, tau = 2.4 ms (synthetic, Verlet data, exact-model fit)")
    fig.tight_layout()
    fig.savefig(OUT / "fitting.png")
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--realisations", type=int, default=12)
    ap.add_argument("--plot-only", action="store_true", help="redraw the chart from results/fitting.json")
    args = ap.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    if args.plot_only:
        plot(json.loads((OUT / "fitting.json").read_text()))
        return
    rec0, drive = clean_record()
    setup = ft.ChainSetup(38, R, E, NU, RHO)
    # 1. calibration at 2 % noise
    calib = []
    for seed in range(args.realisations):
        rec = noisy(rec0, 0.02, 100 + seed)
        t0 = time.perf_counter()
        g = ft.time_of_flight_guess(rec, setup)
        t_guess = time.perf_counter() - t0
        f = ft.fit_load_and_damping(rec, setup, drive, guess=g)
        calib.append({"seed": 100 + seed, "F0": f.F0, "F0_sigma": f.F0_sigma, "tau": f.tau, "tau_sigma": f.tau_sigma,
                      "guess_F0": g.F0, "guess_tau": g.tau, "guess_seconds": t_guess, "fit_seconds": f.seconds,
                      "evaluations": f.n_evaluations, "residual": f.residual})
        print(f"seed {seed}: F0 {f.F0:.5f} +- {f.F0_sigma:.5f}, tau {f.tau * 1e3:.4f} +- {f.tau_sigma * 1e3:.4f} ms, "
              f"guess {g.F0:.3f} N / {g.tau * 1e3:.3f} ms, {f.seconds:.2f} s", flush=True)
    F = np.array([c["F0"] for c in calib])
    Fs = np.array([c["F0_sigma"] for c in calib])
    T = np.array([c["tau"] for c in calib])
    Ts = np.array([c["tau_sigma"] for c in calib])
    zF, zT = (F - F0_TRUE) / Fs, (T - TAU_TRUE) / Ts
    summary = {
        "F0_mean": float(F.mean()), "F0_std": float(F.std(ddof=1)), "F0_sigma_mean": float(Fs.mean()),
        "F0_std_over_sigma": float(F.std(ddof=1) / Fs.mean()), "F0_bias_over_sigma": float((F.mean() - F0_TRUE) / Fs.mean()),
        "tau_mean": float(T.mean()), "tau_std": float(T.std(ddof=1)), "tau_sigma_mean": float(Ts.mean()),
        "tau_std_over_sigma": float(T.std(ddof=1) / Ts.mean()), "tau_bias_over_sigma": float((T.mean() - TAU_TRUE) / Ts.mean()),
        "coverage_2sigma_F0": float(np.mean(np.abs(zF) < 2)), "coverage_2sigma_tau": float(np.mean(np.abs(zT) < 2)),
        "guess_F0_rel_error_rms": float(np.sqrt(np.mean((np.array([c["guess_F0"] for c in calib]) / F0_TRUE - 1) ** 2))),
        "guess_tau_rel_error_rms": float(np.sqrt(np.mean((np.array([c["guess_tau"] for c in calib]) / TAU_TRUE - 1) ** 2))),
        "fit_seconds_mean": float(np.mean([c["fit_seconds"] for c in calib])),
        "guess_seconds_mean": float(np.mean([c["guess_seconds"] for c in calib])),
        "evaluations_mean": float(np.mean([c["evaluations"] for c in calib])),
    }
    print(json.dumps(summary, indent=1), flush=True)
    # 2. accuracy versus noise
    sweep = []
    for level in (0.002, 0.01, 0.02, 0.05, 0.1, 0.2):
        rec = noisy(rec0, level, 7)
        try:
            g = ft.time_of_flight_guess(rec, setup)
            guess_ok, kw = True, {"guess": g}
        except ft.IllPosedFitError as exc:  # too noisy for the time of flight: start 30 % off
            guess_ok, kw = False, {"F0_guess": 1.3 * F0_TRUE, "tau_guess": 0.7 * TAU_TRUE}
            print("  time-of-flight guess failed:", exc)
        f = ft.fit_load_and_damping(rec, setup, drive, **kw)
        sweep.append({"noise": level, "F0_error": abs(f.F0 / F0_TRUE - 1), "F0_rel_sigma": f.F0_sigma / f.F0,
                      "tau_error": abs(f.tau / TAU_TRUE - 1), "tau_rel_sigma": f.tau_sigma / f.tau,
                      "guess_ok": guess_ok, "guess_F0": g.F0 if guess_ok else None,
                      "guess_tau": g.tau if guess_ok else None})
        print("noise", sweep[-1], flush=True)
    # 3. cost versus Nelder-Mead on the Verlet model (same record, same first guess)
    rec = noisy(rec0, 0.02, 100)
    g = ft.time_of_flight_guess(rec, setup)
    f = ft.fit_load_and_damping(rec, setup, drive, guess=g)
    fv = ft.fit_load_and_damping(rec, setup, drive, guess=g, integrator="verlet")
    nm_F0, nm_tau, nm_n, nm_s = nelder_mead_fit(rec, setup, drive, g.F0, g.tau)
    cost = {"lsq_exact": {"seconds": f.seconds, "evaluations": f.n_evaluations, "F0": f.F0, "tau": f.tau},
            "lsq_verlet": {"seconds": fv.seconds, "evaluations": fv.n_evaluations, "F0": fv.F0, "tau": fv.tau},
            "nelder_mead_verlet": {"seconds": nm_s, "evaluations": nm_n, "F0": nm_F0, "tau": nm_tau},
            "speedup_vs_nelder_mead": nm_s / f.seconds, "speedup_same_model": nm_s / fv.seconds,
            "exact_over_verlet_time": f.seconds / fv.seconds}
    print("cost", json.dumps(cost, indent=1), flush=True)
    edges = band_edge_accuracy()
    out = {"truth": {"F0": F0_TRUE, "tau": TAU_TRUE, "n_beads": 38, "noise_calibration": 0.02},
           "calibration": calib, "calibration_summary": summary, "noise_sweep": sweep, "cost": cost,
           "band_edge": edges, "band_edge_max_relative_error": max(e["relative_error"] for e in edges)}
    (OUT / "fitting.json").write_text(json.dumps(out, indent=1) + "\n")

    plot(out)
    print("wrote", OUT / "fitting.json", OUT / "fitting.png")


if __name__ == "__main__":
    main()

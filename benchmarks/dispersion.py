"""Dispersion throughput: batched Bloch eigen-solve versus a per-k-point scipy loop.

The alternative a user would write is a Python loop over k calling ``scipy.linalg.eigh`` on the
3x3 matrices (2.20)/(2.21). Both run side by side here on the same machine; the ratio is what
counts (absolute times drift). Also records the accuracy of the ZGV point versus n_k (against a
20,001-point reference) to show what resolution a user needs.

Writes ``benchmarks/results/dispersion.json`` and ``benchmarks/results/dispersion.png``.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import scipy.linalg as sla  # noqa: E402

from dynamics.dispersion import chain_dispersion  # noqa: E402
from dynamics.lattice import bloch_matrices  # noqa: E402
from dynamics.structures import ChainStiffness, ball_mass_inertia, periodic_chain_cell  # noqa: E402

OUT = Path(__file__).parent / "results"
R, RHO = 15.875e-3 / 2, 7650.0


def best_of(fn, repeat=7):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return min(ts)


def naive_loop(cell, k):
    """Per-k-point loop (what one writes without vectorising): assemble, scipy eigh, sort."""
    out = []
    for kk in k:
        mv, K = bloch_matrices(cell, [kk])
        for idx in ([0, 1, 5], [2, 3, 4]):
            s = 1 / np.sqrt(mv[idx])
            out.append(sla.eigh(K[0][np.ix_(idx, idx)] * np.outer(s, s), eigvals_only=True))
    return out


def main():
    OUT.mkdir(exist_ok=True)
    st = ChainStiffness.from_loads(4.0, R, 200e9, 0.3, F=10.0, E_substrate=160e9, nu_substrate=0.24, Kt_S=2.36e6)
    m, I = ball_mass_inertia(R, RHO)
    cell = periodic_chain_cell(R, m, I, st)
    nks = [101, 501, 2001, 8001]
    rows = []
    for nk in nks:
        k = np.linspace(0, np.pi / (2 * R), nk)
        t_vec = best_of(lambda: chain_dispersion(st, R, RHO, n_k=nk))
        t_loop = best_of(lambda: naive_loop(cell, k), repeat=3 if nk > 2000 else 5)
        rows.append({"n_k": nk, "magran_s": t_vec, "naive_scipy_loop_s": t_loop, "ratio": t_loop / t_vec})
        print(f"n_k={nk:6d}  magran {t_vec * 1e3:8.2f} ms   per-k scipy loop {t_loop * 1e3:9.1f} ms   ratio {t_loop / t_vec:6.1f}x")
    ref = chain_dispersion(st, R, RHO, n_k=20001).planes["sagittal"].zgv[0]
    acc = []
    for nk in (51, 101, 201, 501, 2001):
        z = chain_dispersion(st, R, RHO, n_k=nk).planes["sagittal"].zgv[0]
        acc.append({"n_k": nk, "zgv_k_error_pi_a": abs(z["k"] - ref["k"]), "zgv_f_rel_error": abs(z["f_hz"] - ref["f_hz"]) / ref["f_hz"]})
    res = {"case": "coupled chain F0=4 N, F=10 N, K~_S=2.36e6 N/m, both planes (tracking, polarisation, group velocity, gaps, ZGV included)",
           "timings": rows, "target": "2,001 k-points, both planes, well under 0.1 s",
           "zgv_reference": ref, "zgv_accuracy": acc}
    (OUT / "dispersion.json").write_text(json.dumps(res, indent=2))
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    ax[0].loglog(nks, [r["magran_s"] for r in rows], "o-", label="magran (batched eigh, full analysis)")
    ax[0].loglog(nks, [r["naive_scipy_loop_s"] for r in rows], "s--", label="per-k scipy.linalg.eigh loop (eigenvalues only)")
    ax[0].axhline(0.1, color="r", lw=0.8, ls=":", label="target 0.1 s at 2,001 points")
    ax[0].set_xlabel("k-points"); ax[0].set_ylabel("wall time (s), best of repeats"); ax[0].legend(fontsize=8); ax[0].grid(alpha=0.3, which="both")
    ax[0].set_title("dispersion of both planes")
    ax[1].loglog([a["n_k"] for a in acc], [a["zgv_k_error_pi_a"] for a in acc], "o-", label="ZGV k error (pi/a)")
    ax[1].loglog([a["n_k"] for a in acc], [max(a["zgv_f_rel_error"], 1e-16) for a in acc], "s-", label="ZGV f relative error")
    ax[1].set_xlabel("k-points"); ax[1].set_ylabel("error vs 20,001-point reference"); ax[1].legend(fontsize=8); ax[1].grid(alpha=0.3, which="both")
    ax[1].set_title("ZGV accuracy versus resolution")
    fig.tight_layout()
    fig.savefig(OUT / "dispersion.png", dpi=120)
    print(json.dumps(acc, indent=1))


if __name__ == "__main__":
    main()

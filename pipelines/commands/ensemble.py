"""``magran ensemble SCENE.toml --out DIR``: disorder ensembles (random per-contact F0)."""
from __future__ import annotations

NAME = "ensemble"
HELP = "ensemble of time-domain runs with random per-contact F0 and their averaged 2D-FFT dispersion map"


def add_arguments(p) -> None:
    p.add_argument("scene", help="scene with [layout], [loads] (scalar F0), [drive], [simulate], optional [ensemble]")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--runs", type=int, help="number of runs (overrides [ensemble].runs)")
    p.add_argument("--spread", help="F0 spread, e.g. '0.15 N' (overrides [ensemble].spread)")
    p.add_argument("--seed", type=int, help="seed of the load draws (reproducible)")
    p.add_argument("--workers", type=int, help="worker processes")
    p.add_argument("--distribution", choices=("uniform", "normal"))


def run(args) -> int:
    from ..ensemble import run_ensemble
    from ..quantities import parse_quantity
    from ..scene_io import load_toml

    scene = load_toml(args.scene)
    spread = None if args.spread is None else parse_quantity(args.spread, "force", key="--spread")
    s = run_ensemble(scene, args.out, runs=args.runs, spread_N=spread, seed=args.seed, workers=args.workers,
                     distribution=args.distribution)
    print(f"ensemble: {s['runs']} runs in {s['wall_seconds']:.3g} s -> {args.out}")
    return 0

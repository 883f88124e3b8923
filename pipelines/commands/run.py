"""``magran run SCENE.toml --out DIR``: magnet geometry to spectra in one command."""
from __future__ import annotations

NAME = "run"
HELP = "run a scene end to end: field -> loads -> stiffnesses -> dispersion -> time domain -> analyses -> report"


def add_arguments(p) -> None:
    p.add_argument("scene", help="scene file (TOML)")
    p.add_argument("--out", required=True, help="output directory (replaced when it holds a previous run)")
    p.add_argument("--no-cache", action="store_true", help="recompute every stage (ignore and do not fill the cache)")
    p.add_argument("--cache-dir", default=None, help="stage cache directory (default $MAGRAN_CACHE or ~/.cache/magran)")
    p.add_argument("--quiet", action="store_true", help="no progress display")


def run(args) -> int:
    from ..cache import StageCache
    from ..runner import run as run_scene

    cache = StageCache(args.cache_dir, enabled=not args.no_cache)
    res = run_scene(args.scene, args.out, progress=not args.quiet, cache=cache)
    s = res.summary
    loads = s.get("loads", {})
    print(f"run: {' -> '.join(s['stages'])} in {s['seconds']:.3g} s"
          + (f" (cached: {', '.join(s['cache']['hits'])})" if s.get("cache", {}).get("hits") else ""))
    print(f"  loads: F0 = {loads.get('F0'):.4g} N ({loads.get('source', {}).get('F0')})"
          + (f", F = {loads.get('F'):.4g} N ({loads.get('source', {}).get('F')})" if loads.get("F") else ", free chain"))
    for plane, d in s.get("dispersion", {}).items():
        gaps = ", ".join(f"[{lo:.0f}, {hi:.0f}]" for lo, hi in d["gaps_hz"]) or "none"
        print(f"  {plane} complete gaps (Hz): {gaps}")
    print(f"  report: {res.out / 'report.html'}")
    return 0

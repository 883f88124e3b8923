"""Parameter sweeps of a scene on dask.distributed, persisted point by point.

``magran sweep SCENE --set layout.magnet.remanence=1.20:1.45:6 --set loads.F0=1,2 --out DIR``

* every ``--set`` names a dotted key of the scene and its values: ``a:b:n`` (n evenly spaced
  numbers from a to b) or ``v1,v2,...`` (numbers or strings, e.g. ``"10 mm"``);
* the grid is the Cartesian product; each point is the scene with those keys replaced, run by
  :func:`pipelines.run` in its own directory ``DIR/points/<index>-<hash>/``;
* a finished point writes ``result.json`` (atomically) and is skipped by a re-run with the same
  scene and values; a failed point writes ``error.json`` with the message and does not stop the
  others (a re-run retries it);
* when every point has finished or failed, ``DIR/sweep.nc`` (one xarray Dataset on the grid) and
  ``DIR/band_edges.png`` (band edges versus the first swept parameter) are written; an
  interrupted sweep writes neither, only the points it finished.

The work runs on a ``dask.distributed.LocalCluster`` (worker processes, one thread each: gmsh
and the FEM assembly are not thread-safe) unless ``scheduler`` gives the address of an existing
cluster.
"""
from __future__ import annotations

import copy
import hashlib
import itertools
import json
import os
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from .scene_io import load_toml


@dataclass(frozen=True)
class SweepAxis:
    key: str
    values: tuple


def parse_set(spec: str) -> SweepAxis:
    """Parse ``key=a:b:n`` or ``key=v1,v2,...``."""
    if "=" not in spec:
        raise ValueError(f"--set {spec!r}: expected KEY=a:b:n or KEY=v1,v2,...")
    key, rhs = (s.strip() for s in spec.split("=", 1))
    if not key or any(not part for part in key.split(".")):
        raise ValueError(f"--set {spec!r}: the key must be a dotted scene key such as layout.magnet.remanence")
    if rhs.count(":") == 2 and "," not in rhs:
        a, b, n = rhs.split(":")
        try:
            a, b, n = float(a), float(b), int(n)
        except ValueError:
            raise ValueError(f"--set {spec!r}: a range is a:b:n with numbers a, b and an integer n >= 1") from None
        if n < 1:
            raise ValueError(f"--set {spec!r}: n = {n} must be >= 1")
        return SweepAxis(key, tuple(float(np.round(v, 12)) for v in np.linspace(a, b, n)))  # 1.32, not 1.3199999999999998
    vals = []
    for tok in rhs.split(","):
        tok = tok.strip()
        if not tok:
            raise ValueError(f"--set {spec!r}: empty value in the list")
        try:
            vals.append(int(tok) if tok.lstrip("+-").isdigit() else float(tok))
        except ValueError:
            vals.append(tok)
    return SweepAxis(key, tuple(vals))


def set_dotted(scene: Mapping[str, Any], key: str, value: Any) -> dict:
    """Deep copy of ``scene`` with the dotted ``key`` set to ``value``.

    Intermediate tables must exist (a typo in a section name is reported, not silently created);
    the leaf may be new (e.g. ``loads.F`` on a free-chain scene).
    """
    out = copy.deepcopy(dict(scene))
    parts = key.split(".")
    node = out
    for i, part in enumerate(parts[:-1]):
        if isinstance(node, list):
            try:
                node = node[int(part)]
                continue
            except (ValueError, IndexError):
                raise ValueError(f"--set {key}: {'.'.join(parts[:i + 1])} is not an index of the list") from None
        if part not in node or not isinstance(node[part], (dict, list)):
            raise ValueError(f"--set {key}: the scene has no table {'.'.join(parts[:i + 1])!r}")
        node = node[part]
    if isinstance(node, list):
        raise ValueError(f"--set {key}: cannot set a list element; give the table index, e.g. magnets.0.remanence")
    node[parts[-1]] = value
    return out


def _point_id(index: int, scene: Mapping[str, Any]) -> str:
    h = hashlib.sha256(json.dumps(scene, sort_keys=True, default=str).encode()).hexdigest()[:12]
    return f"{index:04d}-{h}"


def _write_json(path: Path, obj) -> None:
    tmp = path.with_name(path.name + f".{os.getpid()}.part")
    tmp.write_text(json.dumps(obj, indent=2, default=float))
    os.replace(tmp, path)


def run_point(scene: dict, point_dir: str, base_dir: str, values: dict) -> dict:
    """Run one grid point (executed on a dask worker); persists result.json or error.json."""
    from .runner import run  # imported on the worker

    pdir = Path(point_dir)
    pdir.mkdir(parents=True, exist_ok=True)
    (pdir / "error.json").unlink(missing_ok=True)
    t0 = time.perf_counter()
    try:
        res = run(scene, pdir / "run", base_dir=base_dir, progress=False)
        out = {"status": "ok", "values": values, "seconds": time.perf_counter() - t0, "summary": res.summary}
        _write_json(pdir / "result.json", out)
        return out
    except Exception as exc:  # recorded, never fatal for the sweep
        err = {"status": "error", "values": values, "seconds": time.perf_counter() - t0,
               "error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc(limit=8)}
        _write_json(pdir / "error.json", err)
        return err


@dataclass
class SweepResult:
    out: Path
    axes: tuple
    points: list  # dicts as written to result.json / error.json, grid order
    dataset: Any  # xarray.Dataset or None when interrupted

    @property
    def failed(self) -> list:
        return [p for p in self.points if p.get("status") != "ok"]


def _grid(axes):
    return list(itertools.product(*[ax.values for ax in axes]))


def run_sweep(scene_path: str | Path, sets: list[str], out: str | Path, *, scheduler: str | None = None,
              n_workers: int = 2, point_fn: Callable = run_point, progress: bool = True) -> SweepResult:
    """Run the grid of ``sets`` over the scene on dask.distributed (see module docstring)."""
    scene_path = Path(scene_path)
    base = load_toml(scene_path)
    if not sets:
        raise ValueError("sweep: give at least one --set KEY=a:b:n or KEY=v1,v2,...")
    axes = tuple(parse_set(s) for s in sets)
    if len({a.key for a in axes}) != len(axes):
        raise ValueError("sweep: the same key is given twice in --set")
    out = Path(out)
    (out / "points").mkdir(parents=True, exist_ok=True)
    grid = _grid(axes)
    jobs = []
    for idx, combo in enumerate(grid):
        scene = base
        for ax, v in zip(axes, combo):
            scene = set_dotted(scene, ax.key, v)
        values = {ax.key: v for ax, v in zip(axes, combo)}
        jobs.append((idx, scene, values, out / "points" / _point_id(idx, scene)))
    # validate every point before any heavy work (a bad value fails fast, naming the key)
    from .runner import validate_scene
    for idx, scene, values, _ in jobs:
        try:
            validate_scene(scene, base_dir=scene_path.parent)
        except ValueError as exc:
            raise ValueError(f"sweep point {values}: {exc}") from None
    results: dict[int, dict] = {}
    todo = []
    for idx, scene, values, pdir in jobs:
        done = pdir / "result.json"
        if done.is_file():
            results[idx] = json.loads(done.read_text())
        else:
            todo.append((idx, scene, values, pdir))
    if todo:
        _execute(todo, results, point_fn, scene_path.parent, scheduler, n_workers, progress, len(jobs))
    points = [results[i] for i in range(len(jobs))]
    ds = sweep_dataset(axes, points)
    tmp = out / "sweep.nc.part"
    ds.to_netcdf(tmp)
    os.replace(tmp, out / "sweep.nc")
    try:
        plot_band_edges(ds, axes, out / "band_edges.png")
    except Exception as exc:  # a plot problem must not hide finished results
        (out / "band_edges.error.txt").write_text(str(exc))
    return SweepResult(out, axes, points, ds)


def _execute(todo, results, point_fn, base_dir, scheduler, n_workers, progress, total):
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=40)
        client = Client(cluster)
    bar = None
    try:
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=total, initial=total - len(todo), desc="sweep points", unit="pt")
        futs = {client.submit(point_fn, scene, str(pdir), str(base_dir), values, pure=False, retries=0): (idx, values, pdir)
                for idx, scene, values, pdir in todo}
        for fut in as_completed(futs):
            idx, values, pdir = futs[fut]
            try:
                results[idx] = fut.result()
            except Exception as exc:  # worker killed, scheduler lost: record it, keep going
                err = {"status": "error", "values": values, "error": f"{type(exc).__name__}: {exc}"}
                pdir.mkdir(parents=True, exist_ok=True)
                _write_json(pdir / "error.json", err)
                results[idx] = err
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        client.close()
        if cluster is not None:
            cluster.close()


def sweep_dataset(axes, points):
    """One xarray Dataset on the sweep grid: loads, stiffnesses and band edges per point."""
    import xarray as xr

    shape = tuple(len(a.values) for a in axes)
    dims = tuple(a.key for a in axes)
    coords = {a.key: list(a.values) for a in axes}
    n = len(points)
    ok = np.array([p.get("status") == "ok" for p in points])

    def scalar(path):
        arr = np.full(n, np.nan)
        for i, p in enumerate(points):
            node = p.get("summary") if ok[i] else None
            for part in path:
                node = node.get(part) if isinstance(node, dict) else None
            if isinstance(node, (int, float)) and node is not None:
                arr[i] = float(node)
        return arr.reshape(shape)

    data = {
        "F0": (dims, scalar(("loads", "F0")), {"units": "N", "long_name": "bead-bead load used for the dispersion"}),
        "F": (dims, scalar(("loads", "F")), {"units": "N", "long_name": "bead-substrate load (0: free chain)"}),
        "status_ok": (dims, ok.reshape(shape).astype(np.int8), {"long_name": "1 = point finished, 0 = failed"}),
        "seconds": (dims, np.array([p.get("seconds", np.nan) for p in points], dtype=float).reshape(shape), {"units": "s"}),
    }
    for key in ("K_N", "K_S", "K_T", "Kt_N", "Kt_S", "Kt_T"):
        data[key] = (dims, scalar(("stiffness", key)), {"units": "N m/rad" if key.endswith("T") else "N/m"})
    for plane in ("sagittal", "horizontal"):
        nb = 0
        for i, p in enumerate(points):
            if ok[i]:
                nb = max(nb, len(p["summary"].get("dispersion", {}).get(plane, {}).get("bands", [])))
        edges = np.full((n, nb, 2), np.nan)
        for i, p in enumerate(points):
            if ok[i]:
                for b, band in enumerate(p["summary"].get("dispersion", {}).get(plane, {}).get("bands", [])):
                    edges[i, b] = band["f_min_hz"], band["f_max_hz"]
        data[f"{plane}_band_edges"] = (dims + (f"{plane}_branch", "edge"), edges.reshape(shape + (nb, 2)),
                                       {"units": "Hz", "long_name": f"{plane} band edges [f_min, f_max] per branch"})
    ds = xr.Dataset(data, coords={**coords, "edge": ["min", "max"]})
    errors = {json.dumps(p["values"], default=str): p.get("error", "") for p in points if p.get("status") != "ok"}
    from . import __version__
    ds.attrs.update({"magran_version": __version__, "failed_points": json.dumps(errors), "n_failed": len(errors)})
    return ds


def plot_band_edges(ds, axes, path):
    """Band edges of both planes versus the first swept parameter (other axes: first value)."""
    from .plots import plt, save_figure

    key = axes[0].key
    sel = {a.key: 0 for a in axes[1:]}
    sub = ds.isel(sel) if sel else ds
    x = np.asarray(sub[key].values, dtype=float)
    fig, axs = plt.subplots(1, 2, figsize=(11, 4.3))
    for ax, plane in zip(axs, ("sagittal", "horizontal")):
        ed = sub[f"{plane}_band_edges"].values  # (nx, nb, 2)
        for b in range(ed.shape[1]):
            line, = ax.plot(x, ed[:, b, 0] / 1e3, "o-", lw=1.6, ms=4, label=f"branch {b}")
            ax.plot(x, ed[:, b, 1] / 1e3, "s--", lw=1.2, ms=3, color=line.get_color())
            ax.fill_between(x, ed[:, b, 0] / 1e3, ed[:, b, 1] / 1e3, color=line.get_color(), alpha=0.15)
        ax.set_xlabel(key)
        ax.set_ylabel("band edges (kHz): o lower, s upper")
        ax.set_title(f"{plane} plane")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    failed = int(ds.attrs.get("n_failed", 0))
    fig.suptitle(f"band edges versus {key}" + (f"  ({failed} failed point(s) left blank)" if failed else ""))
    fig.tight_layout()
    return save_figure(fig, path)

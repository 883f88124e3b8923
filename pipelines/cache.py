"""Content-addressed cache of stage results.

Each stage's result is stored under ``<cache_dir>/<stage>/<key>.pkl`` where ``key`` is the
SHA-256 of the stage's inputs (canonical JSON of the scene sections it reads, plus the package
version and a stage schema version). Re-running a scene after changing only the drive therefore
re-uses the field and force stages. Entries are written to a temporary name and renamed, so an
interrupted run never leaves a truncated entry that a later run would trust.

The cache directory is ``$MAGRAN_CACHE`` if set, else ``~/.cache/magran``.
"""
from __future__ import annotations

import hashlib
import json
import os
import pickle
from pathlib import Path
from typing import Any, Callable

import numpy as np

from . import __version__


def default_cache_dir() -> Path:
    return Path(os.environ.get("MAGRAN_CACHE", Path.home() / ".cache" / "magran"))


def _canonical(obj: Any):
    if isinstance(obj, dict):
        return {str(k): _canonical(v) for k, v in sorted(obj.items(), key=lambda kv: str(kv[0]))}
    if isinstance(obj, (list, tuple)):
        return [_canonical(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [_canonical(v) for v in obj.tolist()]
    if isinstance(obj, (np.floating, float)):
        return float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj


def stage_key(stage: str, inputs: Any, schema: int = 1) -> str:
    """Hash of a stage's inputs (dict/list of plain values)."""
    blob = json.dumps({"stage": stage, "schema": schema, "version": __version__, "inputs": _canonical(inputs)},
                      sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


class StageCache:
    """Pickle store keyed by (stage, inputs). ``enabled=False`` always recomputes."""

    def __init__(self, directory: str | Path | None = None, enabled: bool = True):
        self.directory = Path(directory) if directory is not None else default_cache_dir()
        self.enabled = enabled
        self.hits: list[str] = []
        self.misses: list[str] = []

    def path(self, stage: str, key: str) -> Path:
        return self.directory / stage / f"{key}.pkl"

    def get_or_compute(self, stage: str, inputs: Any, compute: Callable[[], Any], schema: int = 1) -> Any:
        key = stage_key(stage, inputs, schema)
        p = self.path(stage, key)
        if self.enabled and p.is_file():
            try:
                with p.open("rb") as fh:
                    value = pickle.load(fh)
                self.hits.append(stage)
                return value
            except Exception:  # unreadable entry (older version, disk trouble): recompute
                p.unlink(missing_ok=True)
        value = compute()
        self.misses.append(stage)
        if self.enabled:
            p.parent.mkdir(parents=True, exist_ok=True)
            tmp = p.with_name(p.name + f".{os.getpid()}.part")
            with tmp.open("wb") as fh:
                pickle.dump(value, fh, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, p)
        return value

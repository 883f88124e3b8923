"""Composition layer of magran: scenes, stages joining magnetics -> loads -> dynamics, CLI.

Python API mirroring the CLI (imported lazily, so ``import pipelines`` stays light):

* ``pipelines.run(scene, out)`` -> :class:`pipelines.runner.Result` (``magran run``)
* ``pipelines.sweep(scene, sets, out)`` -> :class:`pipelines.sweeps.SweepResult` (``magran sweep``)
* ``pipelines.validate_scene(scene_dict)`` (what every command checks first)
* ``pipelines.load_scene(path)`` -> dict (TOML)
"""
from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("magran")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"

_API = {
    "run": ("runner", "run"),
    "validate_scene": ("runner", "validate_scene"),
    "Result": ("runner", "Result"),
    "sweep": ("sweeps", "run_sweep"),
    "SweepResult": ("sweeps", "SweepResult"),
    "load_scene": ("scene_io", "load_toml"),
}


def __getattr__(name):
    if name in _API:
        import importlib

        mod, attr = _API[name]
        return getattr(importlib.import_module(f"{__name__}.{mod}"), attr)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = sorted(_API) + ["__version__"]

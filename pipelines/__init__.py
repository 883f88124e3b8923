"""Composition layer of magran: scenes, stages joining magnetics -> loads -> dynamics, CLI."""
from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("magran")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"

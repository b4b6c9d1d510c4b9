"""sphcli: a batch simulator for 2D particle-based fluids that produces trajectory datasets."""

from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _version

try:
    __version__ = _version("sphcli")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"

"""sphcli: a batch simulator for 2D particle-based fluids that produces trajectory datasets."""

from sphcli import jit_cache as _jit_cache

_jit_cache.configure()  # before numba is imported: a read-only install still caches


def __getattr__(name: str):
    # __version__ is looked up on first use: importlib.metadata costs ~40 ms, and the CLI
    # installs its SIGINT/SIGTERM handlers only after this package has been imported
    # (sphcli/cli/__init__.py), so nothing slow may run here.
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError
        from importlib.metadata import version as _version

        try:
            value = _version("sphcli")
        except PackageNotFoundError:  # running from a source tree without installation
            value = "0.0.0+unknown"
        globals()["__version__"] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

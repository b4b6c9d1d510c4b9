"""Where numba keeps its compiled-kernel cache. numba writes next to the sources
(__pycache__) or, failing that, in the user's cache folder; in a read-only install with no
writable HOME (containers, shared HPC modules) both fail and the first cached kernel raises
"cannot cache function ...: no locator available". `configure()` runs before numba is
imported (sphcli/__init__.py) and, only then, points NUMBA_CACHE_DIR at the first writable
place: the user's cache folder, else the temporary folder. NUMBA_CACHE_DIR set by the user
is never changed."""

from __future__ import annotations

import os

# os.path only at import: the CLI installs its interrupt handlers right after this package
# is imported (sphcli/cli/__init__.py), and pathlib + tempfile cost 20-45 ms (-X importtime)
PACKAGE = os.path.dirname(os.path.realpath(__file__))


def _writable(folder) -> bool:
    """Whether a file can be created in `folder` (created if missing)."""
    try:
        os.makedirs(folder, exist_ok=True)
        probe = os.path.join(folder, f".sphcli-probe-{os.getpid()}")
        with open(probe, "wb"):
            pass
        os.unlink(probe)
        return True
    except OSError:
        return False


def cache_dir(env: dict, package=PACKAGE) -> str | None:
    """The NUMBA_CACHE_DIR to set for `env`, or None to leave numba's own choice."""
    if env.get("NUMBA_CACHE_DIR"):
        return None
    if _writable(os.path.join(package, "__pycache__")):
        return None
    import tempfile  # only when neither the environment nor the package decides

    home = env.get("XDG_CACHE_HOME") or (os.path.join(env["HOME"], ".cache")
                                          if env.get("HOME") else "")
    candidates = [os.path.join(home, "sphcli", "numba")] if home else []
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    candidates.append(os.path.join(tempfile.gettempdir(), f"sphcli-numba-{uid}"))
    for c in candidates:
        if _writable(c):
            return str(c)
    return None  # nowhere writable: numba then compiles without a cache


def configure() -> None:
    folder = cache_dir(dict(os.environ))
    if folder is not None:
        os.environ["NUMBA_CACHE_DIR"] = folder

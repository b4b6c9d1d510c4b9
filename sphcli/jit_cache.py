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


def make_numba_cache_process_safe() -> None:
    """Serialise numba's on-disk cache between processes (numba issues #4807 and #10128,
    open). A save reads the function's index, picks the first free data-file number, writes
    the index, then the data: two processes compiling different specialisations of one
    function at once pick the same number, and the index that survives can point at the
    other signature's machine code (a segfault, seen in a two-worker test run); a load
    between the index and data writes reads a stale data file. Here each save holds an
    exclusive flock on `<index>.lock` and each load a shared one. Where the file system has
    no locks, numba's own behaviour is kept. Also keys every sphcli entry on all the
    package's compiled sources (key_cache_on_compiled_sources) and compiles the
    callees of a fresh compile afresh (compile_callees_afresh).
    Idempotent; call before the first compile."""
    key_cache_on_compiled_sources()
    compile_callees_afresh()
    try:
        import fcntl
    except ImportError:  # not POSIX: numba's own behaviour
        return
    from numba.core import caching

    index_file = caching.IndexDataCacheFile
    if getattr(index_file, "_sphcli_locked", False):
        return

    def locked(method, mode):
        def call(self, *args):
            try:
                fd = os.open(self._index_path + ".lock", os.O_RDWR | os.O_CREAT, 0o644)
            except OSError:  # a read-only cache: nothing is written, nothing races
                return method(self, *args)
            try:
                try:
                    fcntl.flock(fd, mode)
                except OSError:  # no locks on this file system
                    pass
                return method(self, *args)
            finally:
                os.close(fd)  # closing releases the lock
        call.__name__ = method.__name__
        call.__doc__ = method.__doc__
        return call

    index_file.save = locked(index_file.save, fcntl.LOCK_EX)
    index_file.load = locked(index_file.load, fcntl.LOCK_SH)
    index_file._sphcli_locked = True


def compile_callees_afresh() -> None:
    """While numba compiles a kernel afresh, compile its jitted callees afresh too instead
    of loading them from the disk cache.

    A fresh compile links the machine code of every callee into the kernel's library, and
    numba takes a callee from the disk cache when it can. A library saved with callee code
    loaded that way could segfault when a later process loaded it: a dam break with
    summation density, run after one with continuity density had filled the cache,
    called a null pointer in its second run (CPython's PyArg_UnpackTuple, unresolved;
    2026-12-18, `tests/validation/test_jit_cache_links.py`; the open numba issues #10128
    and #10486 describe such mixing of two processes' code). Compiled with its callees,
    the library is what a first run on an empty cache saves, which loads fine. The price
    is the callees' compile time when a new specialisation is first compiled (45 s
    instead of 5 s for that dam break, once; a fresh-clone `make test` took 542-618 s
    against 482 s before; not saving such kernels instead left some uncached for good).
    The cause inside numba/LLVM is not known: of that kernel's nine callees, none of
    four subsets linked from the cache (the rest compiled afresh) crashed; all nine did.
    Idempotent; call before the first compile."""
    import threading

    from numba.core import caching, dispatcher

    if getattr(caching.Cache, "_sphcli_fresh_callees", False):
        return
    state = threading.local()
    compile_fresh = dispatcher._FunctionCompiler.compile

    def compile_counted(self, args, return_type):
        state.depth = getattr(state, "depth", 0) + 1
        try:
            return compile_fresh(self, args, return_type)
        finally:
            state.depth -= 1

    load = caching.Cache.load_overload

    def load_unless_a_callee(self, sig, target_context):
        if getattr(state, "depth", 0):  # inside a fresh compile: compile this one too
            return None
        return load(self, sig, target_context)

    dispatcher._FunctionCompiler.compile = compile_counted
    caching.Cache.load_overload = load_unless_a_callee
    caching.Cache._sphcli_fresh_callees = True


_FINGERPRINTS: dict[str, str] = {}


def compiled_sources_fingerprint(package: str = PACKAGE) -> str:
    """SHA-256 over the path and contents of every .py file below `package` that mentions
    numba: the code a compiled kernel can inline or freeze (jitted callees, module constants).
    Computed once per process and package (about 2 ms)."""
    if package not in _FINGERPRINTS:
        import hashlib

        digest = hashlib.sha256()
        for folder, dirs, files in os.walk(package):
            dirs[:] = sorted(d for d in dirs if d != "__pycache__")
            for name in sorted(files):
                if not name.endswith(".py"):
                    continue
                path = os.path.join(folder, name)
                with open(path, "rb") as f:
                    text = f.read()
                if b"numba" in text:
                    digest.update(os.path.relpath(path, package).encode() + b"\0" + text + b"\0")
        _FINGERPRINTS[package] = digest.hexdigest()
    return _FINGERPRINTS[package]


def key_cache_on_compiled_sources(package: str = PACKAGE) -> None:
    """Make a cached kernel of a file below `package` stale when any compiled source of the
    package changes, not only its own file. numba stamps an entry with its defining file's
    mtime and size alone, yet the machine code holds every jitted callee inlined from other
    files: after an edit or a `git pull` of such a callee (sph_kernels.py, say) the old
    code keeps loading, with stale results or a segfault (an index layout that moved).
    Idempotent; call before the first compile."""
    from numba.core import caching

    mixin = caching._SourceFileBackedLocatorMixin
    keyed = getattr(mixin, "_sphcli_keyed", set())
    root = os.path.realpath(package)
    if root in keyed:
        return
    own_stamp = mixin.get_source_stamp

    def get_source_stamp(self):
        stamp = own_stamp(self)
        py_file = os.path.realpath(getattr(self, "_py_file", "") or "")
        for folder in mixin._sphcli_keyed:
            if py_file.startswith(folder + os.sep):
                return (stamp, compiled_sources_fingerprint(folder))
        return stamp

    if not keyed:  # the first package: install the wrapper once
        mixin.get_source_stamp = get_source_stamp
    mixin._sphcli_keyed = keyed | {root}

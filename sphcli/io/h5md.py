"""H5MD 1.1 trajectory files (de Buyl, Colberg, Hoefling, CPC 185 (2014) 1546).

Layout written by sphcli (2D data stored with z = 0 so MDAnalysis can read it)::

    /h5md                       attrs version=[1,1]; author/name; creator/name,version
    /particles/fluid/box        attrs dimension=3, boundary=["none","none","none"]
    /particles/fluid/position   step [F] int64, time [F] float64, value [F, N, 3]
    /particles/fluid/velocity   same step/time (hard links), value [F, N, 3]
    /particles/fluid/<field>    density, pressure, ... value [F, N]
    /particles/walls/position   wcsph only: static boundary particles [Nw, 3] (a
                                time-independent H5MD element), with its own box
    /observables/<name>         step, time, value [F]
    /parameters                 attrs: scenario (resolved TOML), model, seed, threads,
                                versions, cpu, git_commit, status, completed,
                                frames_committed, expected_frames, summary, resumes,
                                started_from, domain_size, particle_radius, ...
    /parameters/geometry        attrs rectangles [M, 4], circles [K, 3]
    /parameters/divergence      attrs step, criterion, message; dataset particle_ids
    /checkpoint                 the model's state in two slots (io/checkpoint.py)

Crash consistency (docs/crash-safety.md): the file is built under a temporary
name and renamed into place once its skeleton (every group, dataset, chunk index and
attribute a run changes) is on disk; afterwards objects are only modified in place. Every
frame is appended to all time-dependent datasets and flushed, and only then is
`frames_committed` raised and flushed again, so readers trust at most `frames_committed`
frames and those are on disk. The chunk-index B-tree nodes are sized for the whole run
(`chunk_btree_k`): a node split is the one flush during which a SIGKILL can make frames
already committed unreadable. Writes go through `_DiskFile` (h5py's file-object driver),
which stops passing writes to the disk after the first failure (a full disk).
Particles are written in id order.

Per-particle datasets are chunked one frame per chunk, shuffle + deflate ("gzip"). At the
default level 1 a frame's chunks are compressed here with ISA-L (the isal package: 4.8 ms
instead of zlib's 45 ms for the 2.4 MB of a 1e5-particle frame, 1.48 vs 1.49 MB) and
stored with HDF5's direct chunk write: the same byte shuffle and zlib stream the filter
pipeline reads, so every HDF5 reader decodes them unchanged.
"""

from __future__ import annotations

import ctypes
import errno
import functools
import io
import json
import os
import re
import socket
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np
from isal import isal_zlib

from sphcli.core import Frame
from sphcli.errors import InputError, OutputError
from sphcli.io import checkpoint, superblock

try:
    import fcntl
except ImportError:  # not POSIX: no lock
    fcntl = None

H5MD_VERSION = (1, 1)
FLUID_GROUP = "fluid"
VECTOR_FIELDS = ("position", "velocity", "displacement")

# Units per model, recorded as text in /parameters/units. Datasets carry no H5MD `unit`
# attribute: MDAnalysis's H5MD reader rejects units it does not know even with
# convert_units=False - the thesis model's time in steps, and "m" for the SI model (it knows
# only Angstrom/nm/pm/fm lengths) - and the files must stay readable by it.
DDR_UNITS: dict[str, str] = {}

# Chunk-index B-tree fan-out: a v1 B-tree node holds 2K chunks. HDF5's default K = 32 splits
# a node every 32-64 frames; the metadata cache flushes by address, so the old node is
# rewritten before its new sibling exists on disk, and a SIGKILL between the two writes
# makes every frame of that dataset unreadable (measured: 8 of 2,336 kill points of a
# 100-frame run). Nodes of 2K >= the run's frames never split. Each node costs about
# 48 bytes x 2K in every chunked dataset of the file (docs/crash-safety.md).
DEFAULT_BTREE_K = 32
MAX_BTREE_K = 32767  # HDF5's limit (H5Pset_istore_k)
# What h5py raises when HDF5 cannot write (a full disk, a file size limit, a damaged file).
_WRITE_ERRORS = (OSError, RuntimeError)


@dataclass
class RunInfo:
    """Metadata written into /parameters."""

    model: str
    scenario_toml: str
    seed: int
    threads: int
    domain_size: tuple[float, float]
    particle_radius: float
    rectangles: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    circles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    extra: dict = field(default_factory=dict)


def _make_box(grp) -> None:
    box = grp.create_group("box")
    box.attrs["dimension"] = np.int32(3)
    box.attrs["boundary"] = np.array([b"none"] * 3, dtype="S4")


def _vec3(a: np.ndarray, dtype) -> np.ndarray:
    out = np.zeros((a.shape[0], 3), dtype=dtype)
    out[:, :2] = a
    return out


def _shuffle_deflate(data: np.ndarray, level: int) -> bytes:
    """One chunk as HDF5's shuffle + deflate filters store it: the shuffle filter's byte
    planes (byte j of every element, j = 0 .. itemsize - 1), then a zlib stream (ISA-L)."""
    data = np.ascontiguousarray(data)
    return isal_zlib.compress(data.view(np.uint8).reshape(-1, data.itemsize).T.tobytes(),
                              level)


_POOL: tuple[int, ThreadPoolExecutor] | None = None


def _compress_pool() -> ThreadPoolExecutor:
    """A process's pool of compression threads (a forked child makes its own)."""
    global _POOL
    if _POOL is None or _POOL[0] != os.getpid():
        _POOL = (os.getpid(), ThreadPoolExecutor(max_workers=min(4, os.cpu_count() or 1)))
    return _POOL[1]


def chunk_btree_k(expected_frames: int) -> int:
    """B-tree K for a file of `expected_frames` frames (one chunk per frame)."""
    return min(MAX_BTREE_K, max(DEFAULT_BTREE_K, expected_frames // 2 + 1))


@functools.cache
def _hdf5_function(name: str):
    """A C function of the libhdf5 that h5py itself loaded, or None (h5py does not wrap
    H5Pset_istore_k). Linux: the library is found in /proc/self/maps; elsewhere None, and
    files keep HDF5's default K."""
    try:
        maps = Path("/proc/self/maps").read_text()
    except OSError:
        return None
    for lib in sorted(set(re.findall(r"(/\S+/libhdf5(?:-[0-9a-f]+)?\.so[.\d]*)$", maps, re.M))):
        try:
            return getattr(ctypes.CDLL(lib), name)
        except (OSError, AttributeError):
            continue
    return None


def _file_create_plist(expected_frames: int):
    fcpl = h5py.h5p.create(h5py.h5p.FILE_CREATE)
    k = chunk_btree_k(expected_frames)
    set_k = _hdf5_function("H5Pset_istore_k") if k != DEFAULT_BTREE_K else None
    if set_k is not None:
        set_k.argtypes = [ctypes.c_int64, ctypes.c_uint]
        set_k.restype = ctypes.c_int
        set_k(fcpl.id, k)  # on failure the default K stays
    return fcpl


def create_empty(path: Path, expected_frames: int) -> None:
    """An empty HDF5 file (truncating `path`) whose chunk B-trees fit `expected_frames`;
    open it with `open_rw`."""
    fid = h5py.h5f.create(os.fsencode(path), h5py.h5f.ACC_TRUNC,
                          fcpl=_file_create_plist(expected_frames))
    fid.close()


class _DiskFile(io.FileIO):
    """The bytes under a file the writer appends to (h5py's file-object driver).

    A write that fails (a full disk, a size limit) is remembered in `error` and reported to
    HDF5 as done, and so is every write after it: the file on disk stays as it was when
    the write failed (the state a kill at that moment leaves, which resume and repair
    handle), while HDF5 stays consistent in memory and can close the file. The writer
    checks `error` after every operation. (Reporting the failure to HDF5 instead leaves a
    metadata cache that cannot flush again: the file never closes and HDF5 2.0 crashes at
    exit.) Holds an exclusive lock: HDF5's own locking does not apply to this driver."""

    def __init__(self, path: Path):
        super().__init__(path, "r+b")
        self.error: OSError | None = None
        try:
            if fcntl is not None:
                fcntl.flock(self.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self.close()
            raise OutputError(f"{path}: in use (another sphcli process is writing it)") \
                from None
        except OSError:  # a file system without locks
            pass

    def write(self, data) -> int:
        view = memoryview(data).cast("B")
        if self.error is not None:
            return len(view)
        done = 0
        try:
            while done < len(view):
                n = super().write(view[done:])
                if not n:
                    raise OSError(errno.EIO, "short write")
                done += n
        except OSError as exc:
            self.error = exc
        return len(view)

    def truncate(self, size=None):
        size = self.tell() if size is None else size
        if self.error is None:
            try:
                super().truncate(size)
            except OSError as exc:
                self.error = exc
        return size


def open_rw(path: Path, fix_eoa: bool = False) -> tuple[h5py.File, _DiskFile]:
    """Open an existing file for writing: the one place the writer does (the crash tests
    record every write made through `_DiskFile`). fix_eoa: first raise an end-of-allocation
    address a kill left behind the file's end (io/superblock.py), which HDF5 would
    otherwise allocate from, over the objects beyond it."""
    raw = _DiskFile(path)
    try:
        if fix_eoa:
            superblock.raise_eoa_to_file_size(raw)
        return h5py.File(raw, "r+"), raw
    except BaseException:
        raw.close()
        raise


def os_reason(exc: BaseException) -> str:
    """The operating-system reason inside an HDF5 error ("No space left on device")."""
    text = str(exc)
    m = re.search(r"error message = '([^']+)'", text)
    if m:
        return m.group(1)
    m = re.search(r"errno = (\d+)", text)
    if m:
        return os.strerror(int(m.group(1)))
    if getattr(exc, "strerror", None):
        return exc.strerror
    return text.splitlines()[0][:120] if text else type(exc).__name__


def is_disk_full(exc: BaseException) -> bool:
    """A full disk, a size limit or a quota (as opposed to a damaged file)."""
    full = (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)
    if getattr(exc, "errno", None) in full:
        return True
    m = re.search(r"errno = (\d+)", str(exc))
    return bool(m) and int(m.group(1)) in full


def creating_name(path: Path) -> Path:
    """Where a file is built before it appears under `path` (same directory: atomic rename)."""
    return path.with_name(f".{path.name}.creating-{os.getpid()}")


# --- one owner per output name --------------------------------------------------------------
#
# A command that writes an output (run, resume, a sweep member, render, export) first claims
# its name: `.NAME.lock` beside it, created with O_CREAT|O_EXCL and held with an exclusive
# flock(2) until the command has put its result under NAME. The lock is on the claim file,
# which is never renamed over (os.replace of the output swaps NAME's inode, not the claim's),
# and its holder removes it, still locked, when it is done. A killed holder's lock goes with
# its process, so its leftover claim file is unlocked: the next claimant takes it over (and
# removes the dead holder's `.NAME.creating-PID`). A claimant that opened a claim file just
# before its holder removed it sees that the name now points elsewhere and starts again. On a
# file system without flock the O_EXCL create decides, and a claim whose process is gone
# (same host, no such pid) is removed and made again.

IN_USE = "in use (another sphcli process is writing it)"


class OutputInUse(OutputError):
    """Another live process holds the claim of an output name."""


def claim_name(path: Path) -> Path:
    """The claim file of the output name `path` (same directory)."""
    return path.with_name(f".{path.name}.lock")


class Claim:
    """This process's claim of an output name (see `claim_output`). `release()` gives it up
    (also on leaving a `with` block); it never raises."""

    def __init__(self, path: Path, lock: Path, fd: int):
        self.path = path
        self.lock = lock
        self._fd: int | None = fd

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self) -> None:
        fd, self._fd = self._fd, None
        if fd is None:
            return
        try:
            if _same_file(fd, self.lock):  # remove only our own claim file, still locked
                os.unlink(self.lock)
        except OSError:
            pass
        finally:
            os.close(fd)

    def __enter__(self) -> "Claim":
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def _same_file(fd: int, path: Path) -> bool:
    try:
        a, b = os.fstat(fd), os.stat(path)
    except FileNotFoundError:
        return False
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def _try_lock(fd: int) -> bool | None:
    """An exclusive lock without waiting: True got it, False another process holds it,
    None the file system has no locks."""
    if fcntl is None:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except BlockingIOError:
        return False
    except OSError:
        return None


def _holder(fd: int) -> tuple[int, str]:
    """(pid, host) written in a claim file; (0, "") if it names none."""
    try:
        words = os.pread(fd, 256, 0).decode("utf-8", "replace").split()
        return int(words[0]), (words[1] if len(words) > 1 else "")
    except (OSError, ValueError, IndexError):
        return 0, ""


def _may_be_alive(pid: int, host: str) -> bool:
    if host and host != socket.gethostname():
        return True  # cannot tell: another machine's process
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: it exists
        return True
    return True


def _drop_leftovers(path: Path, pid: int) -> None:
    """What a dead holder of the claim of `path` may have left: its `.NAME.creating-PID`."""
    if pid > 0 and pid != os.getpid():
        try:
            path.with_name(f".{path.name}.creating-{pid}").unlink(missing_ok=True)
        except OSError:
            pass


def claim_output(path: str | os.PathLike, mkdir: bool = True) -> Claim:
    """Claim the output name `path` for this process until `Claim.release()`: the one
    owner of that name for a whole command. Creates the parent directories (`mkdir`).
    Raises OutputInUse if a live process holds the claim, OutputError if the directory
    cannot be written."""
    path = Path(path)
    lock = claim_name(path)

    def cannot(exc: OSError) -> OutputError:
        return OutputError(f"{path}: cannot write output ({exc.strerror or exc})")

    try:
        if mkdir:
            path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise cannot(exc) from None
    for _ in range(100):
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
            fresh = True
        except FileExistsError:
            fresh = False
            try:
                fd = os.open(lock, os.O_RDWR)
            except FileNotFoundError:  # released in between: try again
                continue
            except PermissionError:  # another user's claim file: a lock needs no writing
                try:
                    fd = os.open(lock, os.O_RDONLY)
                except OSError as exc:
                    raise cannot(exc) from None
            except OSError as exc:
                raise cannot(exc) from None
        except OSError as exc:
            raise cannot(exc) from None
        locked = _try_lock(fd)
        if locked is False:
            os.close(fd)
            raise OutputInUse(f"{path}: {IN_USE}")
        if locked is None and not fresh:  # no locks here: the holder's pid decides
            pid, host = _holder(fd)
            os.close(fd)
            if _may_be_alive(pid, host):  # the lock file is all there is to tell
                raise OutputInUse(f"{path}: in use (claimed by pid {pid} on {host or '?'}; "
                                  f"if no sphcli process writes it, delete {lock})")
            try:
                os.unlink(lock)
            except FileNotFoundError:
                pass
            except OSError as exc:
                raise cannot(exc) from None
            _drop_leftovers(path, pid)
            continue
        if locked and not _same_file(fd, lock):  # its holder removed it after our open
            os.close(fd)
            continue
        if not fresh:  # an unlocked claim file: its holder died; take it over
            _drop_leftovers(path, _holder(fd)[0])
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()} {socket.gethostname()}\n".encode(), 0)
        except OSError:  # a read-only claim file still locks
            pass
        return Claim(path, lock, fd)
    raise OutputError(f"{path}: cannot write output (its claim file {lock.name} keeps "
                      "changing)")


class H5MDWriter:
    """Appends frames to an H5MD file, committing each one (see the module docstring)."""

    def __init__(self, path: str | os.PathLike, info: RunInfo, n_particles: int,
                 fields: list[str], observables: list[str], precision: str = "float32",
                 compression: str = "gzip", compression_level: int = 4,
                 units: dict[str, str] | None = None,
                 static_groups: dict[str, np.ndarray] | None = None, force: bool = False,
                 expected_frames: int = 0,
                 checkpoint_template: dict[str, np.ndarray] | None = None,
                 checkpoint_every: int = 0, publish: bool = True):
        """The file is built under `creating_name(path)` and put under `path` when its
        skeleton is on disk, or with publish=False when `publish()` is called (after the
        first frame and a checkpoint of a run's start: `run --from`). It never replaces an
        existing `path` unless `force` (the caller holds the name's claim)."""
        self.path = Path(path)
        if self.path.exists() and not force:
            raise InputError(f"{self.path}: output exists; pass --force to overwrite it")
        tmp = creating_name(self.path)
        self._force = force
        self._tmp: Path | None = None
        self.n = n_particles
        self.dtype = np.dtype(precision)
        self.units = dict(DDR_UNITS if units is None else units)
        self._comp = {} if compression == "none" else (
            {"compression": "gzip", "compression_opts": compression_level}
            if compression == "gzip" else {"compression": compression})
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            tmp.unlink(missing_ok=True)  # a leftover may be a hard link to a placed file
            create_empty(tmp, expected_frames)
            self.file, self._raw = open_rw(tmp)
            self._write_skeleton(info, fields, observables, expected_frames, static_groups)
            if checkpoint_template is not None:
                checkpoint.create(self.file, checkpoint_template, checkpoint_every)
            self.file.flush()
            error = self._raw.error
            self.close()
            if error is not None:
                raise error
            if publish:
                self._place(tmp)
        except _WRITE_ERRORS as exc:
            self._drop(tmp)
            raise OutputError(f"{self.path}: cannot write output ({os_reason(exc)})") from None
        except InputError:
            self._drop(tmp)
            raise
        if publish:
            self._open_existing()
        else:
            self._tmp = tmp
            self._open_existing(at=tmp)

    def _place(self, tmp: Path) -> None:
        """Put the built file `tmp` under its name. Without `force`, link(2): it fails if
        the name exists, so a file that appeared meanwhile is never replaced; then the
        temporary name is removed (a kill in between leaves a second name of the same
        file, which a later build unlinks before it creates its own)."""
        if self._force:
            os.replace(tmp, self.path)
            return
        try:
            os.link(tmp, self.path)
        except FileExistsError:
            raise InputError(f"{self.path}: output exists; pass --force to overwrite it") \
                from None
        except OSError as exc:
            if exc.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.ENOSYS, errno.EMLINK):
                raise
            if self.path.exists():  # no hard links on this file system: check, then rename
                raise InputError(f"{self.path}: output exists; pass --force to overwrite "
                                 "it") from None
            os.replace(tmp, self.path)
            return
        try:
            os.unlink(tmp)
        except OSError:
            pass

    @property
    def published(self) -> bool:
        """The file is under its name (False: built with publish=False, not yet put)."""
        return self._tmp is None

    def publish(self) -> None:
        """Put a file built with publish=False under its name, with everything written
        to it so far; it stays open for appending."""
        if self._tmp is None:
            return
        tmp = self._tmp
        self.flush()
        self.close()
        try:
            self._place(tmp)
        except _WRITE_ERRORS as exc:
            self._drop(tmp)
            raise OutputError(f"{self.path}: cannot write output ({os_reason(exc)})") from None
        except InputError:
            self._drop(tmp)
            raise
        self._tmp = None
        self._open_existing()

    def discard(self) -> None:
        """Close and remove a file that was never put under its name (publish=False)."""
        if self._tmp is not None:
            self._drop(self._tmp)
            self._tmp = None

    def _write_skeleton(self, info: RunInfo, fields: list[str], observables: list[str],
                        expected_frames: int, static_groups: dict | None = None) -> None:
        """Every group, attribute and (empty) dataset of the layout."""
        f = self.file
        h5 = f.create_group("h5md")
        h5.attrs["version"] = np.array(H5MD_VERSION, dtype=np.int32)
        h5.create_group("author").attrs["name"] = os.environ.get("USER", "sphcli user")
        creator = h5.create_group("creator")
        from sphcli import __version__
        creator.attrs["name"] = "sphcli"
        creator.attrs["version"] = __version__

        grp = f.create_group(f"particles/{FLUID_GROUP}")
        _make_box(grp)
        for name, pos in (static_groups or {}).items():
            g = f.create_group(f"particles/{name}")
            _make_box(g)
            g.create_dataset("position", data=_vec3(pos, self.dtype))
        self._step = None
        self._time = None
        for name in ["position"] + [x for x in fields if x != "position"]:
            self._make_element(grp, name, vector=name in VECTOR_FIELDS)
        obs = f.create_group("observables")
        for name in observables:
            g = obs.create_group(name)
            g["step"] = self._step
            g["time"] = self._time
            g.create_dataset("value", shape=(0,), maxshape=(None,), dtype=np.float64,
                             chunks=(256,))
        self._write_parameters(info)
        f["parameters"].attrs["expected_frames"] = np.int64(expected_frames)
        for ds in _time_dependent(f):
            # Create each chunk index now: its root node would otherwise appear during the
            # first frame's flush, and a kill after the dataset's header points at the root
            # but before the root is written leaves a dataset that cannot be appended to.
            ds.resize((1,) + ds.shape[1:])
            ds[0] = np.zeros(ds.shape[1:], ds.dtype)
            ds.resize((0,) + ds.shape[1:])

    @classmethod
    def append(cls, path: str | os.PathLike) -> "H5MDWriter":
        """Open an existing sphcli file (perhaps left by a kill) to append frames after its
        committed ones."""
        self = cls.__new__(cls)
        self.path = Path(path)
        self._force = False
        self._tmp = None
        self._open_existing(fix_eoa=True)
        return self

    def _open_existing(self, fix_eoa: bool = False, at: Path | None = None) -> None:
        try:
            self.file, self._raw = open_rw(self.path if at is None else at, fix_eoa)
        except _WRITE_ERRORS as exc:
            raise OutputError(f"{self.path}: cannot open for writing ({os_reason(exc)})") from None
        f = self.file
        grp = f["particles"][FLUID_GROUP]
        self._elements = {name: grp[name]["value"] for name in grp
                          if isinstance(grp[name], h5py.Group) and "value" in grp[name]}
        self._step = grp["position"]["step"]
        self._time = grp["position"]["time"]
        self._observables = {name: f["observables"][name]["value"] for name in f["observables"]}
        pos = self._elements["position"]
        self.n = pos.shape[1]
        self.dtype = pos.dtype
        # gzip level 1 with the shuffle filter: chunks compressed here (see _put_frame)
        self._isal_level = (1 if pos.compression == "gzip" and pos.compression_opts == 1
                            and pos.shuffle else None)
        self.has_checkpoints = checkpoint.has_slots(f)
        self.frames = int(f["parameters"].attrs["frames_committed"])

    def _drop(self, tmp: Path) -> None:
        if getattr(self, "file", None) is not None:
            self.close()
        try:
            tmp.unlink(missing_ok=True)
        except OSError:  # e.g. the directory is a file: nothing was created
            pass

    def truncate(self, frames: int) -> None:
        """Forget every frame after the first `frames` (resume recomputes them)."""
        for ds in _time_dependent(self.file):
            if ds.shape[0] > frames:
                ds.resize((frames,) + ds.shape[1:])
        self.frames = frames
        self.file["parameters"].attrs.modify("frames_committed", np.int64(frames))
        self.flush()

    def flush(self) -> None:
        """Flush; raise OutputError if any write so far did not reach the disk."""
        try:
            self.file.flush()
        except _WRITE_ERRORS as exc:
            raise self._write_failed(exc) from None
        if self._raw.error is not None:
            raise self._write_failed(self._raw.error)

    def _write_failed(self, exc: BaseException) -> OutputError:
        if not self.published:  # nothing is under the name yet (discard() removes it)
            err = OutputError(f"{self.path}: cannot write output ({os_reason(exc)})")
            err.disk_full = is_disk_full(exc)
            return err
        err = OutputError(f"{self.path}: cannot write ({os_reason(exc)}); the "
                          f"{self.frames} frames committed before are safe in the file")
        err.disk_full = is_disk_full(exc)
        return err

    def _make_element(self, grp, name: str, vector: bool) -> None:
        g = grp.create_group(name)
        if self._step is None:
            self._step = g.create_dataset("step", shape=(0,), maxshape=(None,), dtype=np.int64,
                                          chunks=(256,))
            self._time = g.create_dataset("time", shape=(0,), maxshape=(None,),
                                          dtype=np.float64, chunks=(256,))
        else:
            g["step"] = self._step
            g["time"] = self._time
        shape = (0, self.n, 3) if vector else (0, self.n)
        g.create_dataset("value", shape=shape, maxshape=(None,) + shape[1:],
                         dtype=self.dtype, chunks=(1,) + shape[1:], shuffle=bool(self._comp),
                         **self._comp)

    def _write_parameters(self, info: RunInfo) -> None:
        import platform
        import sys

        import numba

        from sphcli import __version__

        p = self.file.create_group("parameters")
        a = p.attrs
        a["model"] = info.model
        a["scenario"] = info.scenario_toml
        a["seed"] = np.int64(info.seed)
        a["threads"] = np.int32(info.threads)
        a["domain_size"] = np.asarray(info.domain_size, dtype=np.float64)
        a["particle_radius"] = float(info.particle_radius)
        a["sphcli_version"] = __version__
        a["numba_version"] = numba.__version__
        a["numpy_version"] = np.__version__
        a["h5py_version"] = h5py.__version__
        a["hdf5_version"] = h5py.version.hdf5_version
        a["python_version"] = sys.version.split()[0]
        a["cpu"] = _cpu_name() or platform.processor() or platform.machine()
        a["git_commit"] = _git_commit()
        a["units"] = ("screen units: length as in the scenario, time in steps" if not self.units
                      else ", ".join(f"{k}: {v}" for k, v in self.units.items()))
        # Attributes changed while the file is written exist from the start and are only
        # modified in place: a new attribute can move /parameters' header to a new block,
        # and a kill in the middle of that flush makes the whole group unreadable.
        a["status"] = "running"
        a["completed"] = False
        a["frames_committed"] = np.int64(0)
        a["summary"] = ""
        a["resumes"] = np.int64(0)
        a["started_from"] = ""
        for k, v in info.extra.items():
            a[k] = v
        geo = p.create_group("geometry")
        geo.attrs["rectangles"] = np.asarray(info.rectangles, dtype=np.float64).reshape(-1, 4)
        geo.attrs["circles"] = np.asarray(info.circles, dtype=np.float64).reshape(-1, 3)

    def write(self, frame: Frame) -> None:
        """Append one frame, flush it, then commit it (raise frames_committed, flush)."""
        try:
            self._append(frame)
            self.flush()
            self.file["parameters"].attrs.modify("frames_committed", np.int64(self.frames + 1))
            self.flush()
        except _WRITE_ERRORS as exc:
            raise self._write_failed(exc) from None
        self.frames += 1

    def checkpoint(self, state: dict[str, np.ndarray], step: int, time: float) -> str:
        """Save a model state with the frames written so far (see io/checkpoint.py)."""
        try:
            slot = checkpoint.save(self.file, state, step, time, self.frames)
            if self._raw.error is not None:
                raise self._raw.error
            return slot
        except _WRITE_ERRORS as exc:
            if not self.published:
                raise self._write_failed(exc) from None
            err = OutputError(f"{self.path}: cannot write a checkpoint at step {step} "
                              f"({os_reason(exc)}); the {self.frames} frames committed "
                              "before are safe in the file")
            err.disk_full = is_disk_full(exc)
            raise err from None

    def _append(self, frame: Frame) -> None:
        k = self.frames
        self._step.resize((k + 1,))
        self._time.resize((k + 1,))
        self._step[k] = frame.step
        self._time[k] = frame.time
        pos = self._elements["position"]
        pos.resize((k + 1,) + pos.shape[1:])
        chunks = [(pos, _vec3(frame.position, self.dtype))]
        for name, ds in self._elements.items():
            if name == "position":
                continue
            data = frame.fields[name]
            ds.resize((k + 1,) + ds.shape[1:])
            chunks.append((ds, _vec3(data, self.dtype) if ds.ndim == 3
                           else data.astype(self.dtype)))
        self._put_frame(chunks, k)
        for name, ds in self._observables.items():
            ds.resize((k + 1,))
            ds[k] = frame.observables[name]

    def _put_frame(self, chunks: list[tuple[h5py.Dataset, np.ndarray]], k: int) -> None:
        """Frame k of each per-particle dataset (one chunk each): at gzip level 1 shuffled
        and compressed with ISA-L in a small thread pool (the stepping threads are idle
        while a frame is written; ISA-L releases the GIL), then written in dataset order;
        else through HDF5's filters."""
        if self._isal_level is None:
            for ds, data in chunks:
                ds[k] = data
            return
        level = self._isal_level
        payloads = _compress_pool().map(lambda c: _shuffle_deflate(c[1], level), chunks)
        for (ds, _), payload in zip(chunks, list(payloads)):
            ds.id.write_direct_chunk((k,) + (0,) * (ds.ndim - 1), payload)

    def set_attrs(self, **attrs) -> None:
        """Modify /parameters attributes in place (provenance: resumes, start frame), flush."""
        try:
            for key, value in attrs.items():
                self.file["parameters"].attrs.modify(key, value)
        except _WRITE_ERRORS as exc:
            raise self._write_failed(exc) from None
        self.flush()

    def finish(self, status: str, divergence: dict | None = None, summary: dict | None = None):
        """Record the outcome ("completed", "diverged", "interrupted") and close."""
        try:
            p = self.file["parameters"]
            if summary:
                p.attrs.modify("summary", json.dumps(summary))
            p.attrs.modify("status", status)
            p.attrs.modify("completed", status == "completed")
            self.flush()
            if divergence is not None:  # last: a new group (the outcome is already on disk)
                g = p.create_group("divergence")
                for key in ("step", "criterion", "message", "value", "limit"):
                    g.attrs[key] = divergence[key]
                g.create_dataset("particle_ids", data=np.asarray(divergence["particle_ids"],
                                                                 dtype=np.int64))
            self.flush()
        except OutputError:
            self.close()
            raise
        except _WRITE_ERRORS as exc:
            self.close()
            raise self._write_failed(exc) from None
        self.close()

    def close(self) -> None:
        """Close without recording an outcome (after a write error); never raises."""
        try:
            if self.file.id.valid:
                self.file.close()
        except _WRITE_ERRORS:  # HDF5 keeps the file; leave it the bytes it may still ask for
            return
        raw = getattr(self, "_raw", None)
        if raw is not None and not raw.closed:
            raw.close()


def _time_dependent(f: h5py.File) -> list[h5py.Dataset]:
    """Every per-frame dataset (first axis unlimited) under /particles and /observables."""
    out: list[h5py.Dataset] = []

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset) and obj.maxshape and obj.maxshape[0] is None:
            out.append(obj)

    for top in ("particles", "observables"):
        if top in f:
            f[top].visititems(visit)
    return out


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return ""


def _git_commit() -> str:
    import subprocess

    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=5)
        return out.stdout.strip() if out.returncode == 0 else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"

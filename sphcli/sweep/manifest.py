"""The sweep folder and its manifest.

Layout of `<out>/`::

    manifest.json     sweep source, members (run id, series, parameters, seed, path, status,
                      error, worker; resumed_from_step for a member this sweep continued
                      from a checkpoint), rewritten atomically after every member
    manifest.csv      the same members as a table (one column per varied key)
    scenarios/<id>.toml   each member's resolved scenario (`sphcli run` accepts it)
    runs/<id>.h5      each member's ordinary `sphcli run` output (+ .xdmf sidecar)
    summary.csv       end-state metrics, one row per member (summary.py)
    contact_sheet.png last frame of every member

The manifest is written before anything runs. A member counts as done when its file
exists, says status "completed" and holds the member's resolved scenario; anything else
(missing, diverged, failed, interrupted, killed mid-write) is run again: from its file's
newest valid checkpoint when it has one (execute.run_member), else from step 0.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import io
import json
import os
import socket
import time
from pathlib import Path

from sphcli import __version__
from sphcli.errors import InputError, OutputError
from sphcli.sweep.expand import Member

MANIFEST_JSON = "manifest.json"
MANIFEST_CSV = "manifest.csv"
RUNS_DIR = "runs"
SCENARIOS_DIR = "scenarios"
STATUSES = ("pending", "completed", "diverged", "failed", "interrupted")


def run_path(out_dir: Path, run_id: str) -> Path:
    return Path(out_dir) / RUNS_DIR / f"{run_id}.h5"


PROBE_BYTES = 64 * 1024  # written and removed by check_out_dir: room for the manifest
PROBE_PREFIX = ".sphcli-write-probe-"
SWEEP_CLAIM = "sweep"  # the sweep process's claim of its folder: .sweep.lock (io.h5md)


def _own_files(name: str) -> bool:
    """A sweep's transient files, which do not make a folder non-empty: another sweep's
    write probe and claim file (it is refused by the claim, not by the folder's contents)."""
    return name.startswith(PROBE_PREFIX) or name == f".{SWEEP_CLAIM}.lock"


def check_out_dir(out_dir: Path) -> None:
    """Refuse a file, a non-empty folder that is not a sweep folder (no manifest), and a
    folder that cannot be written (read-only, permission denied, full disk or quota:
    creating it and writing a small probe file must succeed), before anything runs."""
    out_dir = Path(out_dir)
    try:
        if out_dir.exists() and not out_dir.is_dir():
            raise InputError(f"{out_dir}: exists and is not a folder; -o names the sweep "
                             "folder")
        if out_dir.is_dir() and any(not _own_files(p.name) for p in out_dir.iterdir()) \
                and not (out_dir / MANIFEST_JSON).exists():
            raise InputError(f"{out_dir}: folder exists, is not empty and holds no "
                             f"{MANIFEST_JSON}; choose another -o")
    except OSError as exc:  # e.g. a folder we may not list
        raise OutputError(f"{out_dir}: cannot use the folder ({exc.strerror or exc})") from None
    probe = out_dir / f"{PROBE_PREFIX}{os.getpid()}"
    created = not out_dir.exists()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        with open(probe, "wb") as fh:
            fh.write(bytes(PROBE_BYTES))
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as exc:
        with contextlib.suppress(OSError):
            probe.unlink(missing_ok=True)
            if created:
                out_dir.rmdir()
        err = OutputError(f"{out_dir}: cannot write the sweep folder ({exc.strerror or exc}); "
                          "nothing was run")
        err.disk_full = exc.errno in (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)
        raise err from None
    finally:
        with contextlib.suppress(OSError):
            probe.unlink(missing_ok=True)


def file_status(path: Path, toml: str) -> tuple[str, str]:
    """(status, reason) of an existing member file: "completed" only if the file is a
    finished run of exactly this scenario."""
    from sphcli.io.reader import Trajectory

    if not path.exists():
        return "pending", ""
    try:
        with Trajectory(path) as tr:
            status = tr.status
            same = tr.scenario_toml == toml
            div = tr.divergence
    except InputError as exc:
        return "pending", str(exc).splitlines()[0]
    if not same:
        return "pending", "file holds another scenario"
    if status == "completed":
        return "completed", ""
    if status == "diverged":
        return "diverged", div["message"] if div else "diverged"
    return "pending", f"file status {status}"


def _atomic_write(path: Path, text: str) -> None:
    """Write `path` under a temporary name, then rename it into place: a failed write
    (a full disk) leaves the previous version, and is one OutputError line."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        err = OutputError(f"{path}: cannot write ({exc.strerror or exc})")
        err.disk_full = exc.errno in (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)
        raise err from None


class Manifest:
    """Members and their state; `write()` persists both manifest files atomically."""

    def __init__(self, out_dir: Path, members: list[Member], source: str,
                 description: str = ""):
        self.out_dir = Path(out_dir)
        self.source = source
        self.description = description
        self.created = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        self.param_keys = list(dict.fromkeys(k for m in members for k in m.params))
        self.rows: dict[str, dict] = {}
        for m in members:
            self.rows[m.run_id] = {
                "run_id": m.run_id, "series": m.series, "label": m.label,
                "params": dict(m.params), "seed": m.seed,
                "path": f"{RUNS_DIR}/{m.run_id}.h5", "scenario": f"{SCENARIOS_DIR}/{m.run_id}.toml",
                "status": "pending", "error": "", "reused": False, "worker": "",
            }

    def update(self, run_id: str, **fields) -> None:
        self.rows[run_id].update(fields)

    def counts(self) -> dict[str, int]:
        out = {s: 0 for s in STATUSES}
        for r in self.rows.values():
            out[r["status"]] = out.get(r["status"], 0) + 1
        return out

    def as_dict(self) -> dict:
        return {"sphcli_version": __version__, "source": self.source,
                "description": self.description, "created": self.created,
                "sweep_process": {"host": socket.gethostname(), "pid": os.getpid()},
                "varied": self.param_keys, "members": list(self.rows.values())}

    def csv_text(self) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["run_id", "series", *self.param_keys, "seed", "path", "status", "error",
                    "worker"])
        for r in self.rows.values():
            w.writerow([r["run_id"], r["series"],
                        *[_cell(r["params"].get(k, "")) for k in self.param_keys],
                        r["seed"], r["path"], r["status"], r["error"], r["worker"]])
        return buf.getvalue()

    def write(self) -> None:
        try:
            self.out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{self.out_dir}: cannot write the sweep folder "
                              f"({exc.strerror or exc})") from None
        _atomic_write(self.out_dir / MANIFEST_JSON, json.dumps(self.as_dict(), indent=2) + "\n")
        _atomic_write(self.out_dir / MANIFEST_CSV, self.csv_text())


def _cell(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, dict)):
        return json.dumps(v)
    return str(v)


MAX_MANIFEST_BYTES = 256 * 2**20  # a manifest of a million members is ~400 MB less


def read_manifest(out_dir: Path) -> dict:
    """manifest.json of a sweep folder, checked: an object whose members are objects with
    a string run_id and status, an integer seed and a relative path inside the folder
    (what export and the studies read); anything else is one InputError line."""
    path = Path(out_dir) / MANIFEST_JSON
    try:
        if not path.is_file():
            if not path.exists():
                raise FileNotFoundError
            raise InputError(f"{path}: not a regular file")
        if path.stat().st_size > MAX_MANIFEST_BYTES:
            raise InputError(f"{path}: larger than {MAX_MANIFEST_BYTES // 2**20} MiB; not a "
                             "sweep manifest")
        man = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (OSError, ValueError, RecursionError) as exc:
        reason = str(exc).splitlines()[0][:120] if str(exc) else type(exc).__name__
        raise InputError(f"{path}: not a readable sweep manifest ({reason})") from None
    problem = _manifest_problem(man)
    if problem:
        raise InputError(f"{path}: not a sweep manifest ({problem})")
    return man


def _manifest_problem(man) -> str | None:
    if not isinstance(man, dict):
        return f"expected a JSON object, got {type(man).__name__}"
    members = man.get("members", [])
    if not isinstance(members, list):
        return "members: expected a list"
    for key in ("source", "description"):
        if not isinstance(man.get(key, ""), str):
            return f"{key}: expected a string"
    for i, row in enumerate(members):
        where = f"members[{i}]"
        if not isinstance(row, dict):
            return f"{where}: expected an object"
        if not isinstance(row.get("run_id"), str) or not row["run_id"]:
            return f"{where}.run_id: expected a non-empty string"
        seed = row.get("seed")
        if not isinstance(seed, int) or isinstance(seed, bool):
            return f"{where}.seed: expected an integer, got {json.dumps(seed)[:40]}"
        for key in ("status", "error"):
            if not isinstance(row.get(key, ""), str):
                return f"{where}.{key}: expected a string"
        rel = row.get("path", f"{RUNS_DIR}/{row['run_id']}.h5")
        if not isinstance(rel, str) or not rel or Path(rel).is_absolute() \
                or ".." in Path(rel).parts or "\0" in rel:
            return f"{where}.path: expected a relative path inside the folder"
    return None

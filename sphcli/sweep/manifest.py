"""The sweep folder and its manifest.

Layout of `<out>/`::

    manifest.json     sweep source, members (run id, series, parameters, seed, path, status,
                      error, worker), rewritten atomically after every member
    manifest.csv      the same members as a table (one column per varied key)
    scenarios/<id>.toml   each member's resolved scenario (`sphcli run` accepts it)
    runs/<id>.h5      each member's ordinary `sphcli run` output (+ .xdmf sidecar)
    summary.csv       end-state metrics, one row per member (summary.py)
    contact_sheet.png last frame of every member

The manifest is written before anything runs. A member counts as done when its file
exists, says status "completed" and holds the member's resolved scenario; anything else
(missing, diverged, failed, interrupted, killed mid-write) is run again.
"""

from __future__ import annotations

import csv
import io
import json
import os
import socket
import time
from pathlib import Path

from sphcli import __version__
from sphcli.errors import InputError
from sphcli.sweep.expand import Member

MANIFEST_JSON = "manifest.json"
MANIFEST_CSV = "manifest.csv"
RUNS_DIR = "runs"
SCENARIOS_DIR = "scenarios"
STATUSES = ("pending", "completed", "diverged", "failed", "interrupted")


def run_path(out_dir: Path, run_id: str) -> Path:
    return Path(out_dir) / RUNS_DIR / f"{run_id}.h5"


def check_out_dir(out_dir: Path) -> None:
    """Refuse a file, or a non-empty folder that is not a sweep folder (no manifest)."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"{out_dir}: exists and is not a folder; -o names the sweep folder")
    if out_dir.is_dir() and any(out_dir.iterdir()) and not (out_dir / MANIFEST_JSON).exists():
        raise InputError(f"{out_dir}: folder exists, is not empty and holds no "
                         f"{MANIFEST_JSON}; choose another -o")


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
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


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
        self.out_dir.mkdir(parents=True, exist_ok=True)
        _atomic_write(self.out_dir / MANIFEST_JSON, json.dumps(self.as_dict(), indent=2) + "\n")
        _atomic_write(self.out_dir / MANIFEST_CSV, self.csv_text())


def _cell(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, dict)):
        return json.dumps(v)
    return str(v)


def read_manifest(out_dir: Path) -> dict:
    path = Path(out_dir) / MANIFEST_JSON
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: not a readable sweep manifest ({exc})") from None

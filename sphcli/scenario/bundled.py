"""The scenarios shipped with sphcli (the top-level scenarios/ folder, installed as the
package data of sphcli.bundled): found by name from any working directory, so
`sphcli run thesis` works from an installed wheel as `sphcli run scenarios/thesis.toml`
does in a checkout."""

from __future__ import annotations

import importlib.resources
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Bundled:
    name: str        # path under the folder without .toml: "thesis", "validation/dam_break"
    path: Path
    summary: str     # the first comment line of the file


def bundled_root() -> Path | None:
    try:
        root = importlib.resources.files("sphcli.bundled")
    except ModuleNotFoundError:
        return None
    path = Path(str(root))
    return path if path.is_dir() else None


def _summary(path: Path) -> str:
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        if line.startswith("#"):
            return line.lstrip("# ").strip()
        if line.strip():
            break
    return ""


def bundled() -> list[Bundled]:
    """Every shipped scenario and sweep file, by name."""
    root = bundled_root()
    if root is None:
        return []
    return [Bundled(p.relative_to(root).with_suffix("").as_posix(), p, _summary(p))
            for p in sorted(root.rglob("*.toml"))]


def resolve(arg: str | Path) -> Path:
    """The file `arg` names: itself when it exists, else a shipped scenario of that name
    ("thesis", "validation/dam_break", "thesis.toml", or "scenarios/thesis.toml" outside
    a checkout); else `arg` unchanged (reading it then says "no such file")."""
    path = Path(arg)
    if path.exists():
        return path
    text = path.as_posix()
    text = text[len("scenarios/"):] if text.startswith("scenarios/") else text
    text = text[: -len(".toml")] if text.endswith(".toml") else text
    for b in bundled():
        if b.name == text:
            return b.path
    return path

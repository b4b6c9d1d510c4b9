"""The dataset card (README.md) written into every export."""

from __future__ import annotations

import tomllib
from pathlib import Path

from sphcli import __version__

_LOADERS = {
    "lagrangebench": """\
```python
import h5py, json
meta = json.load(open("metadata.json"))
with h5py.File("train.h5", "r") as f:                 # as lagrangebench.data.H5Dataset reads it
    keys = list(f.keys())                             # "00000", "00001", ...
    T = f["00000/position"].shape[0]                  # sequence length of the split
    pos, ptype = f["00000/position"][:], f["00000/particle_type"][:]   # [T, N, 2] float32, [N] int64
```
LagrangeBench: `H5Dataset("train", dataset_path="<this folder>")` (`force.py`, when present, is
loaded as the external force).""",
    "gns": """\
```python
import numpy as np, json
meta = json.load(open("metadata.json"))
data = np.load("train.npz", allow_pickle=True)["gns_data"]   # as gns.data_loader.load_npz_data
positions, particle_type = data[0]                           # [T, N, 2] float32, [N] int64
```
GNS: `python -m gns.train --data_path=<this folder>/`.""",
}


def _vec(v) -> str:
    return "[" + ", ".join(f"{x:.10g}" for x in v) + "]"


def _read(path: Path) -> str | None:
    try:
        return path.read_text(encoding="utf-8")
    except OSError:
        return None


def _sources(found) -> list[tuple[str, str]]:
    """(title, TOML text) of what generated the sweep: its source file (a scenario, or a
    sweep file and then its base scenario too) when still readable, else the resolved
    scenario of the first usable member."""
    out = []
    src = Path(found.source) if found.source else None
    text = _read(src) if src is not None else None
    if text is not None:
        out.append((f"`{src}` (the sweep's source, as it is now)", text))
        try:
            base = tomllib.loads(text).get("base")
        except tomllib.TOMLDecodeError:
            base = None
        if isinstance(base, str):
            bpath = Path(base) if Path(base).is_absolute() else src.parent / base
            btext = _read(bpath)
            if btext is not None:
                out.append((f"`{bpath}` (its base scenario, as it is now)", btext))
    if not out:
        m = found.usable[0]
        out.append((f"the resolved scenario of member `{m.run_id}`", m.scenario_toml))
    return out


def dataset_card(marker: str, fmt: str, name: str, found, splits, keys, meta,
                 dx_range: tuple[float, float]) -> str:
    ref = found.usable[0]
    facts = ref.facts
    lines = [marker, f"# {name}", ""]
    lines += [f"A {'LagrangeBench' if fmt == 'lagrangebench' else 'GNS (learning to simulate)'} "
              f"dataset of 2D particle-fluid trajectories written by `sphcli export` "
              f"(sphcli {__version__}) from the sweep folder `{found.folder}`"
              + (f" ({found.description})" if found.description else "") + ".", ""]
    lines += ["## Content", "",
              "| split | trajectories | frames each | particles | seeds |",
              "|---|---|---|---|---|"]
    for split, members in splits.items():
        seeds = sorted({m.seed for m in members})
        counts = sorted({m.n_particles for m in members})
        n = str(counts[0]) if len(counts) == 1 else f"{counts[0]}-{counts[-1]}"
        lines.append(f"| {split} | {len(members)} | {members[0].n_frames} | {n} | "
                     f"{_seed_list(seeds)} |")
    lines += ["", "Splits are by member seed (sorted seeds cut in the requested ratio; members "
              "sharing a seed stay together).", ""]
    lines += ["## Members", "", "| split | key | run id | seed | sphcli version |", "|---|---|---|---|---|"]
    for split, rows in keys.items():
        for key, m in rows:
            lines.append(f"| {split} | {key} | {m.run_id} | {m.seed} | {m.written_by or '?'} |")
    lines += ["", "## Excluded members", ""]
    if found.excluded:
        lines += ["| run id | seed | status | reason |", "|---|---|---|---|"]
        for e in found.excluded:
            lines.append(f"| {e.run_id} | {e.seed} | {e.status} | {e.reason.replace('|', '/')} |")
    else:
        lines.append("None: every member of the sweep completed.")
    lines += ["", "## Conventions", ""]
    types = ("particle_type 0 = fluid, 1 = solid wall (LagrangeBench)" if fmt == "lagrangebench"
             else "particle_type 5 = fluid (DeepMind's water), 3 = kinematic wall particles")
    off = meta["position_offset"]
    box = meta["fluid_box"]
    fd = meta["frame_displacement"]
    lines += [
        f"- Model: {facts.solver}. Units: {meta['units']}.",
        f"- Frames are {ref.write_every} solver steps of dt = {ref.dt:g} apart "
        f"(frame spacing {ref.dt * ref.write_every:g})"
        + (f"; metadata `dt` = {meta['dt']:g} is the frame spacing (GNS convention)."
           if fmt == "gns" else "; metadata `dt` is the step, `write_every` the steps per frame."),
        f"- dx = {meta['dx']:.6g}: the lattice spacing the fluid starts with"
        + (f" (mean; members range {dx_range[0]:.6g}-{dx_range[1]:.6g})"
           if dx_range[1] - dx_range[0] > 1e-12 else "")
        + f"; default_connectivity_radius = {meta['default_connectivity_radius']:g} (1.45 dx).",
        f"- {types}; wall particles ({meta['num_wall_particles']}, {meta['wall_particles']}) "
        f"follow the fluid and repeat in every frame. Positions float32, {meta['dim']}D, "
        f"time first.",
        f"- Positions are the simulation's plus {_vec(off)}, so the bounds start at 0 "
        f"(LagrangeBench's cell list covers [0, upper bound)): the fluid's box is "
        f"{_vec(box[0])} x {_vec(box[1])}.",
        f"- Bounds {_vec(meta['bounds'][0])} x {_vec(meta['bounds'][1])}: the box plus the wall "
        f"margin ({facts.wall_margin:g}) and the wall particles plus dx/2; every position was "
        f"checked to be finite and inside. The wall-distance feature of LagrangeBench / GNS "
        f"(distance to the bounds) therefore measures the distance to that outer edge, not to "
        f"the fluid's box: the walls are seen as particles.",
        f"- Frame spacing: the fluid moves a median {fd['median']:g} connectivity radii per "
        f"frame (90th percentile {fd['p90']:g}; the export refuses more than a median of "
        f"{fd['limit']:g} without --allow-sparse-frames).",
        f"- Body force: gravity {_vec(facts.gravity)}"
        + (" (`force.py`)." if fmt == "lagrangebench" and any(facts.gravity) else "."),
    ]
    lines += ["", "## Statistics", "",
              "Fluid particles only, per-frame displacement units (v = x[t+1] - x[t], "
              "a = v[t+1] - v[t], not divided by dt); means of per-trajectory means over every "
              "split; std about that mean, averaged over trajectories (a std below 1e-7 is 1).", "",
              "| | x | y |", "|---|---|---|"]
    for key in ("vel_mean", "vel_std", "acc_mean", "acc_std"):
        lines.append(f"| {key} | {meta[key][0]:.6g} | {meta[key][1]:.6g} |")
    lines += ["", "## Loading", "", _LOADERS[fmt], ""]
    lines += ["## Generating scenario", "", "Each member's resolved scenario (the concrete "
              "scene of its seed) is in its trajectory file's /parameters and in the sweep's "
              "scenarios/ folder.", ""]
    for title, text in _sources(found):
        lines += [f"From {title}:", "", "```toml", text.rstrip(), "```", ""]
    return "\n".join(lines)


def _seed_list(seeds: list[int]) -> str:
    """Seeds as ranges: 1-20, 23, 25-26."""
    parts, start, prev = [], None, None
    for s in seeds:
        if start is None:
            start = prev = s
        elif s == prev + 1:
            prev = s
        else:
            parts.append(f"{start}-{prev}" if prev != start else f"{start}")
            start = prev = s
    if start is not None:
        parts.append(f"{start}-{prev}" if prev != start else f"{start}")
    return ", ".join(parts)

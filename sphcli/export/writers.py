"""The two dataset layouts (FORMATS.md): LagrangeBench HDF5 splits and GNS npz splits.

LagrangeBench (lagrangebench 0.2.0 `H5Dataset`): `{split}.h5` with one group per trajectory,
"00000", "00001", ..., each holding `position` float32 [T, N, 2] (gzip) and `particle_type`
int64 [N] (0 fluid, 1 solid wall).
GNS (geoelements/gns `load_npz_data`): `{split}.npz` with `gns_data`, an object array of
(positions float32 [T, N, 2], particle_type int64 [N]) tuples; DeepMind's type ids: 5 water,
3 kinematic (boundary) particles.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

LB_FLUID, LB_WALL, LB_MOVING_WALL = 0, 1, 2  # LagrangeBench NodeType: FLUID, SOLID_WALL, MOVING_WALL
GNS_WATER, GNS_KINEMATIC = 5, 3  # DeepMind "learning to simulate": water, boundary
MAX_TRAJECTORIES = 100_000       # LagrangeBench keys "00000".."99999"


def particle_types(n_fluid: int, n_walls: int, fluid: int, wall: int,
                   wall_kinds: np.ndarray | None = None, moving: int | None = None) -> np.ndarray:
    """fluid ids, then wall ids; with wall_kinds (1 at rest, 2 moving: ExportFacts.
    dataset_walls) the moving ones get `moving`."""
    walls = np.full(n_walls, wall, np.int64)
    if wall_kinds is not None and moving is not None:
        walls[np.asarray(wall_kinds) == 2] = moving
    return np.concatenate([np.full(n_fluid, fluid, np.int64), walls])


class LagrangeBenchSplit:
    """Appends trajectories to one LagrangeBench split file."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.file = h5py.File(self.path, "w")
        self.count = 0

    def add(self, positions: np.ndarray, n_fluid: int, n_walls: int,
            wall_kinds: np.ndarray | None = None) -> str:
        if self.count >= MAX_TRAJECTORIES:
            from sphcli.errors import InputError

            raise InputError(f"{self.path.name}: more than {MAX_TRAJECTORIES} trajectories in "
                             f"one split (its keys are five digits, read in name order)")
        key = f"{self.count:05d}"
        g = self.file.create_group(key)
        g.create_dataset("position", data=np.asarray(positions, np.float32), dtype=np.float32,
                         compression="gzip")
        g.create_dataset("particle_type", data=particle_types(n_fluid, n_walls, LB_FLUID, LB_WALL,
                                                              wall_kinds, LB_MOVING_WALL))
        self.count += 1
        return key

    def close(self) -> None:
        if self.file.id.valid:
            self.file.close()


class GNSSplit:
    """Collects trajectories of one GNS split; `close()` writes the npz."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.items: list[tuple[np.ndarray, np.ndarray]] = []

    @property
    def count(self) -> int:
        return len(self.items)

    def add(self, positions: np.ndarray, n_fluid: int, n_walls: int,
            wall_kinds: np.ndarray | None = None) -> str:
        types = particle_types(n_fluid, n_walls, GNS_WATER, GNS_KINEMATIC)
        self.items.append((np.asarray(positions, np.float32), types))
        return str(len(self.items) - 1)

    def close(self) -> None:
        data = np.empty(len(self.items), dtype=object)
        for i, item in enumerate(self.items):
            data[i] = item
        np.savez_compressed(self.path, gns_data=data)
        self.items = []


FORCE_PY = '''\
"""Body force of this dataset (LagrangeBench loads force.py and calls force_fn).

Written by sphcli {version}: the gravity of the generating scenario, {where}, plus its
body-force regions (REGIONS, if any).
"""

try:  # LagrangeBench traces force_fn with jax; without jax (inspection) numpy does
    import jax.numpy as xp
except ImportError:  # pragma: no cover - depends on the reader's environment
    import numpy as xp

GRAVITY = ({gx!r}, {gy!r})


# ((x0, y0, x1, y1), (ax, ay)): added inside x0 <= x < x1, y0 <= y < y1 (exported coordinates)
REGIONS = {regions!r}


def force_fn(r):
    """Body force per unit mass on one particle at position r (shape [2]): gravity plus
    the acceleration of every region that holds r."""
    f = xp.asarray(GRAVITY, dtype=xp.float32)
    for (x0, y0, x1, y1), acc in REGIONS:
        inside = (r[0] >= x0) & (r[0] < x1) & (r[1] >= y0) & (r[1] < y1)
        f = f + xp.where(inside, xp.asarray(acc, dtype=xp.float32), 0.0)
    return f
'''


def force_py(gravity: tuple[float, float], where: str, regions=()) -> str:
    from sphcli import __version__

    regions = [(tuple(float(v) for v in r), tuple(float(v) for v in a)) for r, a in regions]
    return FORCE_PY.format(version=__version__, where=where, gx=float(gravity[0]),
                           gy=float(gravity[1]), regions=regions)

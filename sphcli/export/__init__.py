"""Datasets for learned simulators: a sweep folder -> LagrangeBench or GNS splits.

    result = export_sweep("out/pool", "lagrangebench", "out/datasets", split="2:1:1")
    result.path          # out/datasets/2D_DDR_<N>_<T>every<write_every>

File layouts and loader facts: FORMATS.md (shared) and `writers.py`; statistics:
`stats.py`; splits: `splits.py`; units: `api.py`.
"""

from sphcli.export.api import FORMATS, ExportResult, export_sweep
from sphcli.export.splits import parse_split, seed_counts, split_by_seed
from sphcli.export.stats import Statistics

__all__ = ["FORMATS", "ExportResult", "Statistics", "export_sweep", "parse_split", "seed_counts",
           "split_by_seed"]

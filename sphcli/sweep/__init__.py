"""Parameter sweeps: one scenario expanded into N resolved members, run locally (process
pool) or on a Dask cluster, resumable, summarised.

    spec = load_spec("scenarios/thesis.toml", varies=[("ddr.rest_density", [5.0, 10.0])])
    members = expand(spec)                      # validated; nothing written
    outcome = run_sweep(members, "out/study", jobs=2)
"""

from sphcli.sweep.execute import SweepOutcome, Task, default_threads, run_member, run_sweep
from sphcli.sweep.expand import (
                                  Member,
                                  Series,
                                  Setting,
                                  SweepSpec,
                                  expand,
                                  load_spec,
                                  parse_sweep_document,
                                  spec_from_scenario,
)
from sphcli.sweep.manifest import Manifest, read_manifest, run_path
from sphcli.sweep.summary import member_metrics, occupied_area, read_summary, write_summary

__all__ = ["Manifest", "Member", "Series", "Setting", "SweepOutcome", "SweepSpec", "Task",
           "default_threads", "expand", "load_spec", "member_metrics", "occupied_area",
           "parse_sweep_document", "read_manifest", "read_summary", "run_member", "run_path",
           "run_sweep", "spec_from_scenario", "write_summary"]

"""CLI details: key suggestions, empty --vary values, the shipped scenarios by name, bench
--json as a flag, help texts that name only what a command takes."""

import json
import os

from tests.helpers import THESIS


def test_a_misspelled_key_gets_a_suggestion(cli, tmp_path):
    r = cli("validate", THESIS, "--set", "ddr.stifness=0.1")
    assert r.exit_code == 2
    assert r.output == (f"error: {THESIS}: ddr.stifness: unknown key (did you mean "
                        "stiffness?) (set by --set)\n")
    r = cli("validate", THESIS, "--set", "fluid.0.jiter=0.1")
    assert "fluid.0.jiter: unknown key (did you mean jitter?)" in r.output
    r = cli("validate", THESIS, "--set", "ddr.zzz=1")
    assert r.output == f"error: {THESIS}: ddr.zzz: unknown key (set by --set)\n"


def test_an_empty_vary_value_is_an_error(cli, tmp_path):
    r = cli("sweep", THESIS, "--vary", "ddr.stiffness=5,,10", "-o", tmp_path / "s", "--dry-run")
    assert r.exit_code == 2
    assert r.output == ("error: --vary ddr.stiffness=5,,10: expected a value between every "
                        "two commas (an empty value: write \"\" for an empty string)\n")


def test_shipped_scenarios_by_name_from_any_directory(cli, tmp_path, monkeypatch):
    r = cli("scenarios")
    assert r.exit_code == 0
    names = [line.split()[0] for line in r.output.splitlines()]
    assert {"thesis", "validation/dam_break", "datasets/ddr_pool"} <= set(names)
    monkeypatch.chdir(tmp_path)  # no scenarios/ folder here
    assert not os.path.exists("scenarios")
    r = cli("run", "thesis", "-o", "t.h5", "-q", "--threads", 1, "--steps", 10, "--set",
            "fluid.0.count=20")
    assert r.exit_code == 0, r.output
    r = cli("validate", "validation/dam_break")
    assert r.exit_code == 0 and 'model = "wcsph"' in r.output
    r = cli("validate", "no_such_scenario")
    assert r.exit_code == 2 and r.output == "error: no_such_scenario: no such file\n"


def test_bench_json_is_a_flag_and_o_writes_the_file(cli, tmp_path, monkeypatch):
    from sphcli.cost import bench

    monkeypatch.setattr(bench, "run_bench", lambda ns, ts, quick, echo: {"rows": [[ns, ts]]})
    r = cli("bench", "--sizes", 500, "--threads", 1, "--json", "-o", tmp_path / "b.json")
    assert r.exit_code == 0
    assert json.loads(r.output) == {"rows": [[[500], [1]]]}
    assert json.loads((tmp_path / "b.json").read_text()) == {"rows": [[[500], [1]]]}


def test_jobs_help_names_dask_only_where_it_is_taken(cli):
    assert "--dask" in cli("sweep", "--help").output
    for command in ("tradeoff", "stability"):
        assert "--dask" not in cli(command, "--help").output

"""campaign: file validation, seeded sampling, the cache, resume, the table, the interval, and
the same runs on a Dask cluster the test starts (real LocalCluster on 127.0.0.1, real runs)."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow as pa
import pytest
import yaml

from quad_mpc.tools.campaign import main
from quad_mpc.tools.campaign.execute import execute_one
from quad_mpc.tools.campaign.report import failure_interval
from quad_mpc.tools.campaign.results import METRICS, read_table
from quad_mpc.tools.campaign.sample import expand
from quad_mpc.tools.campaign.spec import load_campaign

ROOT = Path(__file__).resolve().parents[3]

#: Short runs: 6 in-process closed loops of 1 s simulated.
SMALL = {
    "name": "small", "base": "step", "seed": 7, "samples": 3,
    "overrides": {"duration": 1.0, "controller.preset": "fast", "controller.mpc.M": 10},
    "grid": {"controller.mpc.N": [10, 20]},
    "random": {"plant.mismatch.mass": {"uniform": [0.8, 1.2]},
               "plant.input_disturbances": {"choice": [[], [{"kind": "constant",
                                                             "value": 0.1}]]}},
}


def _write(tmp_path: Path, data: dict, name: str = "c.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def _rows(table: pa.Table) -> list[dict]:
    """The table without wall time (the only column that depends on the machine's load)."""
    return table.drop_columns(["wall_time"]).to_pylist()


# ---------------------------------------------------------------------- sampling
def test_sampling_is_seeded_and_reproducible(tmp_path):
    path = _write(tmp_path, SMALL)
    a = expand(*load_campaign(path))
    b = expand(*load_campaign(path))
    assert [(r.run_id, r.seed, r.params, r.key) for r in a] == \
        [(r.run_id, r.seed, r.params, r.key) for r in b]
    assert len(a) == 6 and [r.run_id for r in a[:3]] == ["g0-s0", "g0-s1", "g0-s2"]
    # Common random numbers: every grid point meets the same draws and seeds.
    assert [r.params["plant.mismatch.mass"] for r in a[:3]] == \
        [r.params["plant.mismatch.mass"] for r in a[3:]]
    assert [r.seed for r in a[:3]] == [r.seed for r in a[3:]]
    assert len({r.params["plant.mismatch.mass"] for r in a[:3]}) == 3
    # The order of the file does not change a draw; the seed does.
    reordered = {**SMALL, "random": dict(reversed(list(SMALL["random"].items())))}
    c = expand(*load_campaign(_write(tmp_path, reordered, "r.yaml")))
    assert [r.params for r in c] == [r.params for r in a]
    d = expand(*load_campaign(_write(tmp_path, {**SMALL, "seed": 8}, "s.yaml")))
    assert [r.params["plant.mismatch.mass"] for r in d] != \
        [r.params["plant.mismatch.mass"] for r in a]
    # The run's scenario carries the values.
    r = a[4]
    assert r.mapping["controller"]["mpc"]["N"] == 20
    assert r.mapping["plant"]["mismatch"]["mass"] == r.params["plant.mismatch.mass"]
    assert r.mapping["seed"] == r.seed


def test_vector_draws_and_linspace(tmp_path):
    data = {"name": "v", "base": "step", "samples": 2, "overrides": {"duration": 1.0},
            "grid": {"plant.initial_state.2": {"linspace": [0.0, -1.0, 3]}},
            "random": {"sensor.noise_std": {"uniform": [0.0, 0.01], "size": 6},
                       "plant.input_disturbances": {"choice": [[{"kind": "constant",
                                                                  "value": [0, 0, 0, 0]}]]},
                       "controller.mpc.N": {"integers": [5, 6]}}}
    runs = expand(*load_campaign(_write(tmp_path, data)))
    assert [r.mapping["plant"]["initial_state"][2] for r in runs] == [0, 0, -0.5, -0.5, -1, -1]
    assert len(runs[0].mapping["plant"]["initial_state"]) == 12
    noise = runs[0].params["sensor.noise_std"]
    assert len(noise) == 6 and len(set(noise)) == 6
    assert all(r.params["controller.mpc.N"] in (5, 6) for r in runs)


# ---------------------------------------------------------------------- bad files
BAD = [
    ({"samplez": 3}, "samplez: unknown key (did you mean 'samples'?)"),
    ({"random": {"plant.mismatch.mas": {"uniform": [0.9, 1.1]}}},
     "unknown parameter path 'plant.mismatch.mas'; did you mean 'plant.mismatch.mass'?"),
    ({"grid": {"controler.mpc.N": [10]}},
     "unknown parameter path 'controler.mpc.N'; did you mean 'controller.mpc.N'?"),
    ({"random": {"plant.mismatch.mass": {"uniform": [1.2, 0.8]}}}, "empty range [1.2, 0.8]"),
    ({"grid": {"controller.mpc.N": []}}, "empty list of values"),
    ({"random": {"plant.mismatch.mass": {"uniform": [-0.5, 0.5]}}},
     "plant.mismatch.mass: must be greater than 0"),
    ({"random": {"plant.mismatch.mass": {"normal": [1, 0.1], "sise": 3}}}, "unknown key"),
    ({"grid": {"plant.initial_state.12": [0.0]}}, "index it with 0..11"),
]


@pytest.mark.parametrize("change,message", BAD, ids=[m[:30] for _, m in BAD])
def test_bad_campaign_file_is_one_clear_line_and_exit_2(tmp_path, capsys, change, message):
    data = {**SMALL, **change}
    if "random" in change:
        data["random"] = change["random"]
    code = main(["run", str(_write(tmp_path, data)), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith("campaign: "), err
    assert message in err[0]
    assert not (tmp_path / "out").exists()  # nothing ran


def test_missing_file_and_unknown_run(tmp_path, capsys):
    assert main(["list", str(tmp_path / "nope.yaml")]) == 2
    assert "no such file" in capsys.readouterr().err
    path = _write(tmp_path, SMALL)
    assert main(["run", str(path), "--only", "g0-s9", "--out", str(tmp_path / "o")]) == 2
    assert "no run 'g0-s9'" in capsys.readouterr().err


def test_a_run_that_raises_is_a_recorded_failure():
    result = execute_one({"name": "x", "duration": -1.0})
    assert result["verdict"] == "lost"
    assert "duration: must be greater than 0" in result["error"]
    assert result["rmse_x"] is None


# ---------------------------------------------------------------------- the interval
def test_failure_rate_interval_is_wilson():
    z = 1.959963984540054
    for k, n in ((0, 10), (5, 10), (3, 40), (40, 40)):
        p = k / n
        centre = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        rate, lo, hi = failure_interval(k, n)
        assert rate == p
        assert lo == pytest.approx(max(0.0, centre - half), abs=1e-12)
        assert hi == pytest.approx(min(1.0, centre + half), abs=1e-12)
    assert failure_interval(0, 10)[2] == pytest.approx(z * z / (10 + z * z))


# ---------------------------------------------------------------------- running
@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """The small campaign on the default local cluster (2 workers), run once."""
    tmp = tmp_path_factory.mktemp("campaign")
    path = _write(tmp, SMALL)
    out = tmp / "out"
    assert main(["run", str(path), "--out", str(out), "--jobs", "2"]) == 0
    return path, out


def test_results_table_schema(small_run):
    path, out = small_run
    table = read_table(out / "results.parquet")
    fixed = ["run_id", "grid_index", "sample", "seed", "key"]
    params = ["param.controller.mpc.N", "param.plant.input_disturbances",  # grid, then
              "param.plant.mismatch.mass"]                                # random, sorted
    assert table.column_names == fixed + params + list(METRICS)
    assert table.num_rows == 6
    assert table.schema.field("param.controller.mpc.N").type == pa.int64()
    assert table.schema.field("param.plant.mismatch.mass").type == pa.float64()
    assert table.schema.field("param.plant.input_disturbances").type == pa.string()
    for name, t in METRICS.items():
        assert table.schema.field(name).type == t, name
    rows = table.to_pylist()
    assert [r["run_id"] for r in rows] == [r.run_id for r in expand(*load_campaign(path))]
    assert all(r["verdict"] in ("ok", "degraded", "lost") and r["error"] == "" for r in rows)
    assert all(r["nrmse_x"] > 0 and r["wall_time"] > 0 for r in rows)
    assert all(r["sim_time"] == pytest.approx(1.0) for r in rows)
    report = (out / "report.md").read_text()
    assert "Wilson" in report and "Spearman" in report
    assert f"campaign run {path} --out {out} --only " in report
    assert (out / "figures" / "cdf_nrmse.png").stat().st_size > 0
    worst = sorted((out / "scenarios").glob("*.yaml"))
    assert worst  # each worst run written out for `reproduce --scenario`
    from quad_mpc.scenario import Scenario

    worst_scenario = Scenario.load(worst[0])
    # the description names the campaign, the run and its preset, not the base file's
    assert worst_scenario.description.startswith(f"campaign small, run {worst[0].stem}: "
                                                 "controller preset fast; controller.mpc.N=")


def test_rerun_hits_the_cache_and_runs_nothing(small_run, capsys):
    path, out = small_run
    cache = sorted((out / "cache").glob("*.json"))
    assert len(cache) == 6
    stamps = [p.stat().st_mtime_ns for p in cache]
    before = read_table(out / "results.parquet")
    assert main(["run", str(path), "--out", str(out), "--table", "results.csv"]) == 0
    assert "6 runs, 6 cached, 0 to run" in capsys.readouterr().err
    assert [p.stat().st_mtime_ns for p in cache] == stamps      # no result rewritten
    after = read_table(out / "results.csv")
    assert after.column_names == before.column_names
    assert after.num_rows == before.num_rows
    assert after.column("nrmse_x").to_pylist() == pytest.approx(
        before.column("nrmse_x").to_pylist(), rel=1e-12)


def test_scheduler_gives_the_same_table(small_run, tmp_path):
    from distributed import LocalCluster

    path, out = small_run
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        psutil = pytest.importorskip("psutil")
        assert main(["run", str(path), "--out", str(tmp_path / "remote"),
                     "--scheduler", cluster.scheduler_address]) == 0
        pids = [os.getpid()] + [c.pid for c in psutil.Process().children(recursive=True)]
        listening = [c.laddr.ip for pid in pids for c in psutil.Process(pid).net_connections()
                     if c.status == psutil.CONN_LISTEN]
        assert listening and set(listening) <= {"127.0.0.1"}, listening
    assert _rows(read_table(tmp_path / "remote" / "results.parquet")) == \
        _rows(read_table(out / "results.parquet"))


def test_resume_after_interrupt(tmp_path, small_run):
    """Ctrl-C half way keeps the finished runs; the rerun runs only the rest and its table
    equals an uninterrupted run's."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT)] + sys.path)}
    # A test starved of CPU (a loaded machine) may look at the cache only after the whole
    # campaign ran; then there is nothing to resume, and it tries again with runs 5x longer.
    for attempt, duration in enumerate((8.0, 40.0)):
        data = {**SMALL, "samples": 8, "overrides": {**SMALL["overrides"], "duration": duration}}
        path = _write(tmp_path, data, f"c{attempt}.yaml")
        out = tmp_path / f"out{attempt}"
        cache = out / "cache"
        proc = subprocess.Popen([sys.executable, "-m", "quad_mpc.tools.campaign", "run",
                                 str(path), "--out", str(out), "--jobs", "1"], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                start_new_session=True)
        deadline = time.monotonic() + 300
        while not (cache.is_dir() and len(list(cache.glob("*.json"))) >= 2):
            assert proc.poll() is None, proc.stdout.read()
            assert time.monotonic() < deadline
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)   # Ctrl-C: the terminal signals the whole group
        log = proc.communicate(timeout=120)[0]
        if not (proc.returncode == 0 and len(list(cache.glob("*.json"))) == 16):
            break     # the signal came while runs were left
    assert proc.returncode == 1, log
    assert "interrupted" in log and "Traceback" not in log, log   # no worker's traceback
    kept = {p.name: p.stat().st_mtime_ns for p in cache.glob("*.json")}
    assert 2 <= len(kept) < 16, log
    completed = subprocess.run([sys.executable, "-m", "quad_mpc.tools.campaign", "run",
                                str(path), "--out", str(out), "--jobs", "2"], env=env,
                               capture_output=True, text=True, timeout=600)
    assert completed.returncode == 0, completed.stderr
    assert f"16 runs, {len(kept)} cached, {16 - len(kept)} to run" in completed.stderr
    assert {p.name: p.stat().st_mtime_ns for p in cache.glob("*.json") if p.name in kept} \
        == kept                                                  # nothing ran twice
    assert len(list(cache.glob("*.json"))) == 16
    fresh = tmp_path / "fresh"
    assert main(["run", str(path), "--out", str(fresh), "--jobs", "2"]) == 0
    assert _rows(read_table(out / "results.parquet")) == \
        _rows(read_table(fresh / "results.parquet"))

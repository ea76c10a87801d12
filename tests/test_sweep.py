"""``ssmr-mj sweep``: the same study locally and on a real Dask LocalCluster gives the same rows;
a sweep killed after its first batch resumes to the rows of an uninterrupted one; a row equals
``ssmr-mj run`` of its exported scenario; the varied keys reach the physics; every bad input is
one line and exit 2.

The study is 16 runs x 10 s on the paper's ideal plant (physics does not matter here, bookkeeping
does): scaling on/off x two constant mu x 4 samples of a random start pose.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest
from inproc import cli

from ssmr_mj.cli import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, main
from ssmr_mj.errors import SsmrError
from ssmr_mj.friction import Constant
from ssmr_mj.sweep import expand, load_spec
from ssmr_mj.sweep.execute import DaskExecutor
from ssmr_mj.sweep.plan import run_seed
from ssmr_mj.sweep.run import run_sweep
from ssmr_mj.sweep.spec import SweepError
from ssmr_mj.sweep.store import NOT_RESULTS
from ssmr_mj.sweep.summary import QUANTILES

STUDY = """\
base = "figure-eight"
samples = 4
seed = 7

[set]
duration = 10.0
"plant.kind" = "ideal"
"recording.enabled" = false

[grid]
"limits.scaling" = [true, false]
"friction.all" = [{ kind = "constant", mu = 0.5 }, { kind = "constant", mu = 0.9 }]

[random]
"initial.q[0]" = { uniform = [-3.14159265, 3.14159265] }
"initial.q[1]" = { uniform = [-1.5, 1.5] }
"controller.transverse.eps" = { choice = [0.05, 0.08, 0.12] }
"""
N_RUNS = 16


def _write(folder: Path, text: str, name: str = "study.toml") -> Path:
    p = folder / name
    p.write_text(text, encoding="utf-8")
    return p


def _rows(out: Path) -> list[dict[str, Any]]:
    return pq.read_table(out / "results.parquet").to_pylist()


def _results(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """run_id -> the row without timings and bookkeeping (what identical runs share)."""
    out = {}
    for r in rows:
        assert r["run_id"] not in out, f"{r['run_id']} appears twice"
        out[r["run_id"]] = {k: v for k, v in r.items() if k not in NOT_RESULTS}
    return out


def _cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "ssmr_mj.cli", *args],
        capture_output=True,
        text=True,
        env={**os.environ, "CI": "1"},
        timeout=timeout,
    )


@pytest.fixture(scope="module")
def local(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Any]:
    """The study run uninterrupted on this machine (default batches, figures, recording)."""
    d = tmp_path_factory.mktemp("sweep")
    spec = _write(d, STUDY)
    outcome = run_sweep(spec, out=d / "local", echo=lambda s: None)
    return spec, d / "local", outcome


# ------------------------------------------------------------------ the study itself


def test_local_sweep_rows_hold_the_spec_and_the_physics(local):
    spec_path, out, outcome = local
    assert outcome.exit_code == EXIT_OK and outcome.finished == N_RUNS == outcome.ran
    rows = _rows(out)
    assert [r["index"] for r in rows] == list(range(N_RUNS))
    runs = expand(load_spec(spec_path))
    assert [r["run_id"] for r in rows] == [r.run_id for r in runs]
    paths: dict[str, np.ndarray] = {}
    for p in sorted((out / "parts").glob("*.npz")):
        with np.load(p) as f:
            paths.update({k: f[k] for k in f.files})
    mus = (0.5, 0.9)
    for i, (row, run) in enumerate(zip(rows, runs, strict=True)):
        g, j = divmod(i, 4)
        scaling, mu = (True, False)[g // 2], mus[g % 2]
        assert row["sample"] == j
        assert row["limits.scaling"] is scaling and row["scaling"] is scaling  # metrics.json
        assert row["friction.all"] == f'{{ kind = "constant", mu = {mu} }}'
        assert row["mu_low"] == mu
        # the friction override reached the run: on the paper's plant the scaling's limit is the
        # corrected (13) at the lowest mu, safety * mu * g for a uniform mu (safety 0.8)
        if scaling:
            assert row["vx_omega_limit"] == pytest.approx(0.8 * mu * 9.81, rel=1e-12)
        else:
            assert row["vx_omega_limit"] is None
        # the drawn start pose is where the robot started (the path's first sample, world frame)
        assert paths[row["run_id"]][0, 0] == 0.0
        assert paths[row["run_id"]][0, 1] == row["initial.q[1]"]
        assert -math.pi <= row["initial.q[0]"] <= math.pi and -1.5 <= row["initial.q[1]"] <= 1.5
        assert row["controller.transverse.eps"] in (0.05, 0.08, 0.12)
        assert row["seed"] == run_seed(7, i) == run.scenario.seed
        # the ICR margin is the distance of the ICR's extremes to the wheelbase [-b, a]
        margin = min(row["p_ix_min"] - row["icr_low"], row["icr_high"] - row["p_ix_max"])
        assert row["icr_margin"] == margin
    # the grid points share each sample's draws (paired comparisons), samples differ
    for key in ("initial.q[0]", "initial.q[1]", "controller.transverse.eps"):
        by_sample = [{r[key] for r in rows if r["sample"] == j} for j in range(4)]
        assert all(len(s) == 1 for s in by_sample)
    assert len({r["initial.q[0]"] for r in rows}) == 4
    assert len({r["seed"] for r in rows}) == N_RUNS


def test_summary_quantiles_and_rates_are_those_of_the_rows(local):
    _, out, _ = local
    rows = _rows(out)
    s = json.loads((out / "summary.json").read_text())
    assert (s["runs"], s["finished"], s["diverged"]) == (N_RUNS, N_RUNS, 0)
    for metric in ("err_pos_rms_steady", "icr_margin", "vy_max_abs_steady"):
        v = np.array([r[metric] for r in rows], dtype=float)
        want = np.quantile(v, list(QUANTILES.values()))
        assert [s["quantiles"][metric][k] for k in QUANTILES] == want.tolist()
    violated = [r for r in rows if r["icr_violation_fraction"] > 0]
    assert s["icr_violation_rate"] == len(violated) / N_RUNS
    worst = max(rows, key=lambda r: r["err_pos_rms_steady"])
    assert s["worst_by_error"][0]["run_id"] == worst["run_id"] == s["recorded_run"]
    margins = sorted(r["icr_margin"] for r in rows)
    assert [w["icr_margin"] for w in s["worst_by_icr_margin"]] == margins[:5]
    assert (out / "recording.rrd").stat().st_size > 0
    figs = {p.name for p in (out / "figures").glob("*.png")}
    assert {"heatmap_err_pos_rms_steady.png", "scatter_mu_low__icr_margin.png"} <= figs
    assert all((out / "figures" / f).read_bytes()[:4] == b"\x89PNG" for f in figs)
    csv = (out / "results.csv").read_text().splitlines()
    assert len(csv) == N_RUNS + 1 and csv[0].startswith('"run_id"')


def test_the_recording_holds_every_path_and_the_worst_run(local):
    from rerun.chunk import RrdReader

    _, out, _ = local
    rows = _rows(out)
    paths: dict[str, np.ndarray] = {}
    for p in sorted((out / "parts").glob("*.npz")):
        with np.load(p) as f:
            paths.update({k: f[k] for k in f.files})
    strips, entities, worst = {}, set(), ""
    for ch in RrdReader(str(out / "recording.rrd")).store().stream():
        ent = ch.entity_path.lstrip("/")
        entities.add(ent)
        rb = ch.to_record_batch()
        if ent.startswith("world/sweep/paths/"):
            cell = rb.column("LineStrips3D:strips")[0].values[0].values
            strips[ent.rsplit("/", 1)[1]] = np.array(cell.to_pylist())
        if ent == "sweep/worst" and "TextDocument:text" in rb.schema.names:
            worst = rb.column("TextDocument:text")[0][0].as_py()
    assert set(strips) == {r["run_id"] for r in rows}
    for rid, strip in strips.items():  # each strip is the run's path, world frame, on the floor
        np.testing.assert_allclose(strip[:, :2], paths[rid][:, 1:], rtol=0, atol=1e-6)
    summary = json.loads((out / "summary.json").read_text())
    assert worst.startswith(summary["recorded_run"] + ": largest err_pos_rms_steady")
    # the worst run is logged as a run recording is, with the friction and limit panels too
    assert {"world/sweep/robots", "plots/errors", "plots/icr", "world/trail"} <= entities
    assert {e for e in entities if e.startswith(("plots/friction", "plots/limit"))}, entities


def test_record_all_writes_every_run_s_recording(tmp_path):
    spec = _write(tmp_path, HEAD + '[grid]\n"limits.scaling" = [true, false]\n')
    outcome = run_sweep(spec, out=tmp_path / "o", record="all", figures=False, echo=lambda s: 0)
    assert outcome.exit_code == EXIT_OK, outcome.problems
    ids = {r["run_id"] for r in _rows(tmp_path / "o")}
    assert {p.stem for p in (tmp_path / "o" / "recordings").glob("*.rrd")} == ids
    assert (tmp_path / "o" / "recording.rrd").stat().st_size > 0


def test_a_row_equals_ssmr_mj_run_of_its_exported_scenario(local, tmp_path):
    _, out, _ = local
    row = _rows(out)[-1]
    scenario = out / "scenarios" / f"{row['run_id']}.toml"
    rc = main(["run", str(scenario), "--out", str(tmp_path / "r"), "--no-record", "--no-figures"])
    assert rc == (EXIT_FAILED if row["diverged"] else EXIT_OK)
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    compared = [k for k in metrics if k in row and k not in NOT_RESULTS]
    assert len(compared) >= 30
    for k in compared:
        assert metrics[k] == row[k], k


def test_local_and_a_dask_localcluster_with_a_lost_worker_give_identical_rows(local, tmp_path):
    distributed = pytest.importorskip("distributed")
    spec_path, out_local, _ = local
    cluster = distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=":0",
        silence_logs=50,
    )
    killed: list[str] = []

    def kill_a_busy_worker(batch, store):
        # after the first batch: kill -9 a worker process that is running a task; the scheduler
        # must run that task again on the other (or the restarted) worker, and no run may come
        # back twice (the scheduler's state is read in this process: a LocalCluster's)
        if killed:
            return
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            busy = {a for a, ws in cluster.scheduler.workers.items() if ws.processing}
            for nanny in cluster.workers.values():
                if nanny.worker_address in busy and nanny.process is not None:
                    os.kill(nanny.process.process.pid, signal.SIGKILL)
                    killed.append(nanny.worker_address)
                    return
            time.sleep(0.02)

    try:
        # a worker's address is not a scheduler's: refused with one line, not a hang
        worker = next(iter(cluster.scheduler_info["workers"]))
        with pytest.raises(SweepError, match="answers as a Dask Worker, not a scheduler"):
            DaskExecutor(worker, connect_timeout=5.0)
        outcome = run_sweep(
            spec_path,
            out=tmp_path / "dask",
            dask=cluster.scheduler_address,
            batch_size=2,
            record="none",
            figures=False,
            on_batch=kill_a_busy_worker,
            echo=lambda s: None,
        )
    finally:
        cluster.close(timeout=20)
    assert killed, "no worker was busy after the first batch"
    assert outcome.exit_code == EXIT_OK and outcome.ran == N_RUNS
    assert _results(_rows(tmp_path / "dask")) == _results(_rows(out_local))


def test_a_sweep_killed_after_its_first_batch_resumes_to_the_uninterrupted_rows(local, tmp_path):
    spec_path, out_local, _ = local
    out = tmp_path / "killed"
    args = ["sweep", str(spec_path), "--out", str(out), "--batch-size", "4", "--record", "none"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "ssmr_mj.cli", *args, "--no-figures"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, "CI": "1"},
    )
    try:
        deadline = time.monotonic() + 120
        while not list(out.glob("parts/part-*.parquet")) and time.monotonic() < deadline:
            assert proc.poll() is None, "the sweep ended before its first batch was stored"
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)  # no chance to clean up
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    stored = len(_parts_rows(out))
    assert 4 <= stored < N_RUNS, stored
    outcome = run_sweep(
        spec_path, out=out, batch_size=4, record="none", figures=False, echo=lambda s: None
    )
    assert outcome.ran == N_RUNS - stored and outcome.finished == N_RUNS
    assert _results(_rows(out)) == _results(_rows(out_local))
    assert len(_parts_rows(out)) == N_RUNS  # the parts hold every run once
    # and once more: nothing left to run, nothing added
    again = run_sweep(spec_path, out=out, record="none", figures=False, echo=lambda s: None)
    assert again.ran == 0 and len(_parts_rows(out)) == N_RUNS


def _parts_rows(out: Path) -> list[str]:
    ids = []
    for p in sorted((out / "parts").glob("part-*.parquet")):
        ids += pq.read_table(p, columns=["run_id"]).column("run_id").to_pylist()
    assert len(ids) == len(set(ids)), "a run stored twice"
    return ids


def test_a_diverged_run_is_a_row_with_its_reason_and_exit_1(tmp_path, capsys):
    # a reference far beyond the motors: unscaled, the robot is driven past the runner's
    # speed threshold; scaled, it is slowed down and tracks
    spec = _write(
        tmp_path,
        """\
base = "figure-eight"
[set]
duration = 2.0
"plant.kind" = "unicycle"
"recording.enabled" = false
reference = { kind = "circle", radius = 2.0, speed = 30.0 }
"initial.q" = [1.5707963267948966, 2.0, 0.0]
[grid]
"limits.scaling" = [true, false]
""",
    )
    rc = main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--record", "none"])
    assert rc == EXIT_FAILED
    rows = _rows(tmp_path / "o")
    assert [r["diverged"] for r in rows] == [False, True]
    assert rows[1]["reason"].startswith("unstable: body speed")
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["diverged"] == 1 and s["diverged_runs"][0]["run_id"] == rows[1]["run_id"]


# ------------------------------------------------------------------ bad input: exit 2, one line


def _bad(tmp_path: Path, capsys: Any, text: str, *extra: str) -> str:
    spec = _write(tmp_path, text, "sweep.toml")
    rc = main(["sweep", str(spec), "--out", str(tmp_path / "o"), *extra])
    err = capsys.readouterr().err
    assert rc == EXIT_BAD_INPUT, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert not (tmp_path / "o" / "parts").exists()  # refused before anything ran
    return lines[0].removeprefix("ssmr-mj: error: ")


HEAD = 'base = "figure-eight"\n[set]\nduration = 1.0\n"plant.kind" = "ideal"\n'


@pytest.mark.parametrize(
    ("body", "message"),
    [
        (
            '[grid]\n"friction.all" = [{ kind = "constant", mu = 0.4 }, '
            '{ kind = "constant", mu = -0.1 }]\n',
            'grid."friction.all"[1]: mu: must be > 0, got -0.1',
        ),
        (
            '[grid]\n"limits.scalingg" = [true]\n',
            "grid.\"limits.scalingg\": not a scenario key (did you mean 'limits.scaling'?)",
        ),
        (
            '[random]\n"controller.transverse.rhoo" = { uniform = [0.05, 0.1] }\n',
            'random."controller.transverse.rhoo": not a scenario key '
            "(did you mean 'controller.transverse.rho'?)",
        ),
        (
            '[grid]\n"controller.transverse.eps.x" = [1.0]\n',
            'grid."controller.transverse.eps.x": controller.transverse.eps is a value, '
            "it has no key 'x'",
        ),
        (
            '[grid]\n"controller.transverse.eps" = [0.1, -0.1]\n',
            'grid."controller.transverse.eps"[1]: must be > 0, got -0.1',
        ),
        ('[grid]\n"limits.scaling" = [true, 1]\n', 'grid."limits.scaling"[1]: expected a boolean'),
        ('[grid]\n"initial.q[3]" = [1.0]\n', "index [3] out of range: initial.q has 3 elements"),
        ('[grid]\n"limits.scaling" = []\n', 'grid."limits.scaling": empty axis'),
        ('[grid]\n"limits.scaling" = true\n', 'grid."limits.scaling": expected an array'),
        ('[random]\n"limits.safety" = { uniform = [1.1, 1.5] }\n', 'random."limits.safety" (run'),
        ('[random]\n"limits.safety" = { uniform = [1.0, 0.5] }\n', "uniform: expected [lo, hi]"),
        ('[random]\n"limits.safety" = { gauss = [1.0, 0.5] }\n', "unknown distribution 'gauss'"),
        (
            '[random]\n"controller.transverse.eps" = { choice = [0.1, -0.1] }\n',
            'random."controller.transverse.eps": choice[1]: must be > 0, got -0.1',
        ),
        ('[grid]\n"duration" = [1.0]\n', 'grid."duration": the same key as set."duration"'),
        ('[set]\n"metrics.steady_from" = 5.0\n', 'set."metrics.steady_from": must be < duration'),
    ],
)
def test_a_bad_key_or_value_is_named_by_file_and_key(tmp_path, capsys, body, message):
    text = HEAD + body if not body.startswith("[set]") else HEAD + body.removeprefix("[set]\n")
    msg = _bad(tmp_path, capsys, text)
    assert msg.startswith(str(tmp_path / "sweep.toml") + ": ") or msg.startswith("sweep.toml: ")
    assert message in msg, msg


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('base = "figure-eight"\nsamples = 0\n', "samples: must be >= 1, got 0"),
        ('base = "figure-eight"\nsamples = -2\n', "samples: must be >= 1, got -2"),
        ('base = "figure-eight"\nsampels = 2\n', "sampels: unknown key (did you mean 'samples'?)"),
        ("samples = 2\n", "base: missing required key"),
        ('base = "figure-nine"\n', "base: figure-nine: no such scenario file or built-in name"),
        ('base = "figure-eight"\nseed = -1\n', "seed: must be >= 0, got -1"),
        ('base = "figure-eight"\n[grid\n', "malformed TOML"),
    ],
)
def test_a_bad_sweep_file_is_refused(tmp_path, capsys, text, message):
    assert message in _bad(tmp_path, capsys, text)


def test_more_runs_than_max_runs_need_force(tmp_path, capsys):
    text = (
        'base = "figure-eight"\nsamples = 8\nmax_runs = 10\n'
        '[grid]\n"limits.scaling" = [true, false]\n'
    )
    msg = _bad(tmp_path, capsys, text)
    assert "2 x 8 = 16 runs is more than max_runs = 10; raise max_runs or pass --force" in msg
    spec = load_spec(tmp_path / "sweep.toml")
    with pytest.raises(SweepError):
        expand(spec)
    assert len(expand(spec, force=True)) == 16


def test_an_unreachable_scheduler_exits_2_within_10_s_with_one_line(tmp_path):
    import socket

    with socket.socket() as s:  # a free loopback port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    spec = _write(tmp_path, HEAD)
    t0 = time.monotonic()  # in this process: the refusal is timed, not Python's start-up
    res = cli("sweep", str(spec), "--out", str(tmp_path / "o"), "--dask", f"tcp://127.0.0.1:{port}")
    elapsed = time.monotonic() - t0
    assert res.returncode == EXIT_BAD_INPUT, res.stderr
    assert elapsed < 10.0, elapsed
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot reach the scheduler" in lines[0], res.stderr
    assert not (tmp_path / "o" / "parts").exists()


@pytest.mark.parametrize("peer", ["silent", "not-dask"])
def test_a_port_that_accepts_but_is_no_scheduler_is_refused_within_the_timeout(peer):
    """Something listens, but it is not a Dask scheduler: a port that accepts and never answers
    (distributed.Client waits minutes there), or a peer that answers in another protocol. The
    refusal is one line, within the connect timeout, whatever the peer does."""
    pytest.importorskip("distributed")
    import socket
    import threading

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(4)
    held: list[socket.socket] = []

    def serve() -> None:
        with contextlib.suppress(OSError):
            while True:
                c, _ = srv.accept()
                held.append(c)
                if peer == "not-dask":
                    c.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
                    c.close()

    threading.Thread(target=serve, daemon=True).start()
    address = f"tcp://127.0.0.1:{srv.getsockname()[1]}"
    t0 = time.monotonic()
    try:
        with pytest.raises(SweepError) as err:
            DaskExecutor(address, connect_timeout=1.5)
    finally:
        srv.close()
        for c in held:
            c.close()
    elapsed = time.monotonic() - t0
    msg = str(err.value)
    assert msg.startswith(f"--dask {address}: ") and "\n" not in msg
    assert "scheduler" in msg
    assert elapsed < 1.5 + 5.0, elapsed


def test_dask_without_distributed_is_one_clear_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    msg = _bad(tmp_path, capsys, HEAD, "--dask", "local:2")
    assert msg == (
        "--dask needs Dask distributed, which is not installed: pip install 'ssmr-mj[dask]'"
    )


def test_an_out_folder_of_another_sweep_is_refused_unless_force(tmp_path, capsys):
    one = HEAD + '[grid]\n"limits.scaling" = [true, false]\n'
    spec = _write(tmp_path, one, "sweep.toml")
    out = tmp_path / "o"
    assert main(["sweep", str(spec), "--out", str(out), "--record", "none", "--no-figures"]) == 0
    before = _results(_rows(out))
    capsys.readouterr()
    # a changed spec: scaling=true kept, scaling=false replaced by a new value of another key
    spec.write_text(HEAD + '[grid]\n"limits.scaling" = [true]\n"limits.safety" = [0.8, 0.5]\n')
    rc = main(["sweep", str(spec), "--out", str(out), "--record", "none", "--no-figures"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == EXIT_BAD_INPUT and len(err) == 1 and "holds a different sweep" in err[0]
    assert _results(_rows(out)) == before  # untouched
    outcome = run_sweep(
        spec, out=out, force=True, record="none", figures=False, echo=lambda s: None
    )
    after = _results(_rows(out))
    # safety = 0.8 is the base's value: that run is the old scaling=true run, kept, not re-run
    kept = [k for k in after if k in before]
    assert len(kept) == 1
    row = dict(after[kept[0]])
    assert row.pop("limits.safety") == 0.8  # the new spec's column, the old run's results
    assert row == before[kept[0]]
    assert outcome.ran == 1 and len(after) == 2
    assert len(_parts_rows(out)) == 2  # the old scaling=false row is gone from the parts too


def test_an_out_folder_that_is_not_a_sweep_folder_is_refused(tmp_path, capsys):
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "notes.txt").write_text("mine")
    assert "is not a sweep folder" in _bad(tmp_path, capsys, HEAD)


def test_run_ids_are_stable_and_change_with_the_scenario(tmp_path):
    spec = _write(tmp_path, STUDY)
    a = [r.run_id for r in expand(load_spec(spec))]
    assert a == [r.run_id for r in expand(load_spec(spec))] and len(set(a)) == N_RUNS
    spec.write_text(STUDY.replace("duration = 10.0", "duration = 11.0"))
    b = [r.run_id for r in expand(load_spec(spec))]
    assert all(x[:4] == y[:4] and x != y for x, y in zip(a, b, strict=True))


def test_a_table_for_a_scenario_table_sets_only_the_keys_it_names(tmp_path):
    # TOML dotted keys (plant.kind = ...) and a table for a section merge into the base; a
    # table for a free table (a friction schedule) replaces it
    spec = _write(
        tmp_path,
        'base = "figure-eight"\n[set]\nplant.kind = "ideal"\n'
        'controller.transverse = { eps = 0.1 }\n"friction.all" = { kind = "constant", mu = 0.6 }\n',
    )
    (run,) = expand(load_spec(spec))
    sc = run.scenario
    assert sc.plant.kind == "ideal" and sc.plant.scene == "mms/scene.xml"
    assert sc.controller.transverse.eps == 0.1 and sc.controller.transverse.rho == 0.2
    assert sc.friction.all == Constant(0.6)


def test_errors_are_ssmr_errors_with_one_line(tmp_path):
    spec = _write(tmp_path, HEAD + '[grid]\n"initial.q" = [[0.0, 1.0]]\n')
    with pytest.raises(SsmrError) as info:
        expand(load_spec(spec))
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.endswith('grid."initial.q"[0]: expected an array of 3 elements, got 2: [0.0, 1.0]')


def test_the_shipped_studies_expand_to_the_issue_s_run_counts():
    from ssmr_mj.sweep.cli import builtin_sweeps, resolve_sweep

    assert builtin_sweeps() == ["gains", "icr-constant-mu", "icr-random-mu", "robustness"]
    robust = load_spec(resolve_sweep("robustness"))
    runs = expand(robust)
    assert len(runs) == 256 and robust.grid_shape == (2, 8) and robust.samples == 16
    assert {r.scenario.duration for r in runs} == {30.0}
    lows = {getattr(r.scenario.friction.all, "lo", getattr(r.scenario.friction.all, "mu", None))
            for r in runs}  # fmt: skip
    assert min(lows) == 0.2 and max(lows) == 1.0
    gains = load_spec(resolve_sweep("gains"))
    assert gains.n_runs == 36 and len(expand(gains)) == 36
    icr = [expand(load_spec(resolve_sweep(n))) for n in ("icr-constant-mu", "icr-random-mu")]
    assert [len(r) for r in icr] == [16, 16]  # the 32 runs of tests/test_icr_monte_carlo.py
    assert {r.scenario.duration for rs in icr for r in rs} == {30.0}


def test_a_batch_lost_on_the_cluster_stops_the_sweep_with_exit_1_and_resumes(tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    from ssmr_mj.sweep import engine

    spec = _write(tmp_path, HEAD + '[grid]\n"limits.scaling" = [true, false]\n')
    real = engine.run_batch

    def flaky(scenarios, **kw):  # the second run's batch fails on the worker (not bad input)
        if any(s.name.endswith("-0001") for s in scenarios):
            raise RuntimeError("worker fell over")
        return real(scenarios, **kw)

    monkeypatch.setattr(engine, "run_batch", flaky)
    # in-process workers (threads), so that they run the patched engine
    cluster = distributed.LocalCluster(
        n_workers=1, processes=False, dashboard_address=":0", silence_logs=50
    )
    try:
        lost = run_sweep(
            spec,
            out=tmp_path / "o",
            dask=cluster.scheduler_address,
            batch_size=1,
            record="none",
            figures=False,
            echo=lambda s: None,
        )
    finally:
        cluster.close(timeout=20)
    assert lost.interrupted and lost.exit_code == EXIT_FAILED
    assert (
        len(lost.problems) == 1
        and "was lost on the cluster: RuntimeError: worker fell" in (lost.problems[0])
    )
    assert set(_parts_rows(tmp_path / "o")) <= {expand(load_spec(spec))[0].run_id}
    monkeypatch.setattr(engine, "run_batch", real)
    again = run_sweep(spec, out=tmp_path / "o", record="none", figures=False, echo=lambda s: 0)
    assert again.exit_code == EXIT_OK and len(_parts_rows(tmp_path / "o")) == 2

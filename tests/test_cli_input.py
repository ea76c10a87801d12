"""The command line against input a new user gives it (issue 16): run folders that hold one run,
bad input refused in one line before anything runs, and runs that are accepted but not what
their gains meant said so.

Exit codes (README "Using it"): 2 bad input the user can fix, one line on stderr, nothing
simulated; 1 the run failed or an output could not be written, with the reason. Runs are short
(0.3-0.5 s) and on the paper's velocity plants unless contact physics is the point.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ssmr_mj.cli import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, main
from ssmr_mj.errors import InputError
from ssmr_mj.outputs import (
    CONTRACT_FILES,
    HEALTH,
    MIN_LOG_PERIODS,
    clear_run_folder,
    default_out_dir,
    health_warnings,
)
from ssmr_mj.plant_base import Geometry
from ssmr_mj.recording import check_recording_memory, recording_bytes, write_recording
from ssmr_mj.runlog import RunLog, available_memory
from ssmr_mj.scenario import load_scenario, to_toml
from ssmr_mj.scenario.show import show_toml
from ssmr_mj.sweep.cli import builtin_sweeps, resolve_sweep
from ssmr_mj.sweep.execute import DaskExecutor, check_address
from ssmr_mj.sweep.plan import MAX_PLAN_RUNS, expand
from ssmr_mj.sweep.spec import SweepError, load_spec

QUICK = ["--duration", "0.3"]


def _metrics(run_dir: Path) -> dict[str, Any]:
    return json.loads((run_dir / "metrics.json").read_text())


def _one_error(err: str) -> str:
    """The single stderr line of a refusal (no traceback, nothing else)."""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("ssmr-mj: error: ") and "Traceback" not in err, err
    return lines[0]


def _no_simulation(monkeypatch: pytest.MonkeyPatch) -> None:
    import ssmr_mj.runner

    def refuse(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("bad input must be refused before anything is simulated")

    monkeypatch.setattr(ssmr_mj.runner, "run", refuse)


# --------------------------------------------------------------------------------------------
# Run folders that never mix or vanish
# --------------------------------------------------------------------------------------------


def test_a_reused_out_folder_holds_the_second_run_alone(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A second run into the same --out (another plant, no recording) leaves none of the first
    run's files: the figures are the second plant's set, the recording is gone, metrics and
    trajectory agree on the plant; a user's own files stay."""
    out = tmp_path / "run"
    assert main(["run", "figure-eight", "--plant", "ideal", *QUICK, "--out", str(out)]) == EXIT_OK
    first = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert (out / "recording.rrd").is_file() and "fig3_errors.png" in first
    (out / "notes.md").write_text("my notes")
    (out / "figures" / "sketch.txt").write_text("mine")

    argv = ["run", "figure-eight", "--plant", "unicycle", *QUICK, "--no-record"]
    assert main([*argv, "--out", str(out)]) == EXIT_OK
    second = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert second == ["fig7_errors.png", "fig8_velocities.png", "path_xy.png"], second
    assert not (out / "recording.rrd").exists()
    m = _metrics(out)
    meta = RunLog.load(out / "trajectory.npz").meta
    assert m["plant"] == meta["plant"] == "unicycle"
    assert m["samples"] == RunLog.load(out / "trajectory.npz").n == 31
    assert (out / "notes.md").read_text() == "my notes"
    assert (out / "figures" / "sketch.txt").read_text() == "mine"

    assert main([*argv, "--no-figures", "--out", str(out)]) == EXIT_OK
    assert list((out / "figures").glob("*.png")) == []
    assert (out / "figures" / "sketch.txt").exists()  # not the contract's: left alone
    capsys.readouterr()


def test_clear_run_folder_removes_the_contract_and_nothing_else(tmp_path: Path) -> None:
    out = tmp_path / "run"
    (out / "figures").mkdir(parents=True)
    contract = ["metrics.json", "trajectory.npz", "recording.rrd", "figures/a.png", "figures/b.png"]
    for name in [*contract, "notes.md", "figures/a.svg", "data.csv"]:
        (out / name).write_text(name)
    removed = clear_run_folder(out)
    assert sorted(str(p.relative_to(out)) for p in removed) == sorted(contract)
    left = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    assert left == ["data.csv", "figures/a.svg", "notes.md"]
    (out / "figures" / "a.svg").unlink()
    clear_run_folder(out)
    assert not (out / "figures").exists()  # emptied by the clearing: removed with it
    # every name of the contract is one docs/outputs.md lists for the run folder
    doc = (Path(__file__).resolve().parent.parent / "docs" / "outputs.md").read_text()
    assert all(f"`{name}`" in doc for name in CONTRACT_FILES)


def test_a_copy_of_a_built_in_gets_a_folder_named_after_its_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """``ssmr-mj show figure-eight > mine.toml; ssmr-mj run mine.toml`` writes runs/mine-...,
    not the built-in's runs/figure-eight-...; built-ins keep their names."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "my_copy.toml").write_text(show_toml(load_scenario("figure-eight")))
    argv = ["run", "my_copy.toml", "--plant", "ideal", *QUICK, "--no-record", "--no-figures"]
    assert main(argv) == EXIT_OK
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["my-copy-ideal"]
    assert _metrics(tmp_path / "runs" / "my-copy-ideal")["scenario"] == "figure-eight"
    capsys.readouterr()
    assert default_out_dir(load_scenario("figure-eight")) == Path("runs/figure-eight-mujoco")
    unicycle = load_scenario("figure-eight-unicycle")
    assert default_out_dir(unicycle) == Path("runs/figure-eight-unicycle-unicycle")


def test_an_empty_out_is_refused_for_run_plot_and_sweep(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    _no_simulation(monkeypatch)
    monkeypatch.chdir(tmp_path)
    for argv in (
        ["run", "figure-eight", "--out", ""],
        ["plot", str(tmp_path), "--out", " "],
        ["sweep", "robustness", "--out", ""],
    ):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == EXIT_BAD_INPUT
        line = _one_error(capsys.readouterr().err)
        assert "--out" in line and "current folder" in line, line
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------------------------
# plot: input that is not a run, and an output that cannot be written
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def short_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("plot") / "run"
    argv = ["run", "figure-eight", "--plant", "unicycle", *QUICK, "--no-record", "--no-figures"]
    assert main([*argv, "--out", str(out)]) == EXIT_OK
    return out


def _not_runs(tmp: Path, run: Path) -> dict[str, Path]:
    text = tmp / "notes.npz"
    text.write_text("not an archive\n")
    pickled = tmp / "objects.npz"
    np.savez(pickled, t=np.array([{"a": 1}], dtype=object))
    npy = tmp / "array.npy"
    np.save(npy, np.arange(5.0))
    data = (run / "trajectory.npz").read_bytes()
    truncated = tmp / "truncated" / "trajectory.npz"
    truncated.parent.mkdir()
    truncated.write_bytes(data[: len(data) // 2])
    short = tmp / "short.npz"
    np.savez(short, t=np.arange(3.0), q=np.zeros((2, 3)))
    return {"text": text, "pickled": pickled, "npy": npy, "truncated": truncated.parent,
            "mismatched": short}  # fmt: skip


@pytest.mark.parametrize("case", ["text", "pickled", "npy", "truncated", "mismatched"])
def test_plot_of_a_file_that_is_not_a_run_is_one_line(
    case: str, short_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _not_runs(tmp_path, short_run)[case]
    capsys.readouterr()
    assert main(["plot", str(path), "--out", str(tmp_path / "figs")]) == EXIT_BAD_INPUT
    line = _one_error(capsys.readouterr().err)
    assert "run log: " in line and path.name in line, line
    assert not (tmp_path / "figs").exists()
    assert main(["plot", str(short_run), str(path)]) == EXIT_BAD_INPUT  # in an overlay too
    _one_error(capsys.readouterr().err)


def test_plot_that_cannot_write_exits_1_with_the_reason(
    short_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    afile = tmp_path / "afile"
    afile.write_text("x")
    for argv in (
        ["plot", str(short_run), "--out", str(afile / "figs")],
        ["plot", str(short_run), str(short_run), "--out", str(afile / "sub" / "cmp.png")],
    ):
        capsys.readouterr()
        assert main(argv) == EXIT_FAILED
        line = _one_error(capsys.readouterr().err)
        assert line.startswith(f"ssmr-mj: error: plot: cannot write {afile}"), line
        assert "Not a directory" in line or "File exists" in line, line
    assert afile.read_text() == "x"


# --------------------------------------------------------------------------------------------
# Refused before the run: a duration of too few samples, a recording that cannot fit
# --------------------------------------------------------------------------------------------


def test_a_duration_of_too_few_log_periods_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    _no_simulation(monkeypatch)
    out = tmp_path / "never"
    for duration in ("0.0005", "0.09"):
        rc = main(["run", "figure-eight", "--duration", duration, "--out", str(out)])
        line = _one_error(capsys.readouterr().err)
        assert rc == EXIT_BAD_INPUT
        assert f"duration: {duration} s" in line and f"{MIN_LOG_PERIODS} log periods" in line
        assert "log_dt = 0.01 s" in line and "at least 0.1 s" in line, line
    assert not out.exists()
    # the limit follows the log period: 10 periods of 1 ms are enough
    sc = tmp_path / "fine_log.toml"
    sc.write_text('duration = 0.05\n[plant]\nkind = "unicycle"\n[rates]\nlog_dt = 0.001\n'
                  "control_dt = 0.001\n")  # fmt: skip
    monkeypatch.undo()
    assert main(["run", str(sc), "--no-record", "--no-figures", "--out", str(out)]) == EXIT_OK
    assert _metrics(out)["samples"] == 51


def test_a_recording_that_cannot_fit_in_memory_is_refused_with_the_estimate(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    _no_simulation(monkeypatch)
    sc = tmp_path / "fast3d.toml"
    text = show_toml(load_scenario("figure-eight")).replace("rate_3d = 30.0", "rate_3d = 1e9")
    assert "rate_3d = 1e9" in text
    sc.write_text(text)
    out = tmp_path / "never"
    assert main(["run", str(sc), "--out", str(out)]) == EXIT_BAD_INPUT
    line = _one_error(capsys.readouterr().err)
    need = recording_bytes(60.0, 0.01, 1e9, 1)
    assert need > available_memory()  # 6e10 frame times asked for: at least 1.9e12 bytes
    assert "recording.rate_3d = 1e+09 Hz" in line and "bytes" in line and "--no-record" in line
    assert f"{need:.3g}"[:3] in line, line
    assert not out.exists()
    # --no-record: nothing is recorded, so nothing is refused (the run would start)
    with pytest.raises(AssertionError, match="refused before anything is simulated"):
        main(["run", str(sc), "--no-record", "--out", str(out)])


def test_the_recording_estimate_grows_with_the_frames_and_caps_at_the_samples(
    tmp_path: Path,
) -> None:
    # the paper's 60 s at 30 Hz: a few MB; above the log's rate only the frame times grow
    base = recording_bytes(60.0, 0.01, 30.0, 9)
    assert 1e6 < base < 5e7
    at_log = recording_bytes(60.0, 0.01, 200.0, 9)  # every one of the 6001 samples a frame
    above = recording_bytes(60.0, 0.01, 1000.0, 9)
    assert above - at_log == pytest.approx(32.0 * 60.0 * (1000.0 - 200.0), rel=1e-12)
    assert at_log > recording_bytes(60.0, 0.01, 30.0, 9)
    assert check_recording_memory(60.0, 0.01, 30.0, 9, "x") == base
    with pytest.raises(InputError, match=r"x: recording.rate_3d = 1e\+12 Hz: .* bytes"):
        check_recording_memory(60.0, 0.01, 1e12, 9, "x")
    # write_recording itself refuses before it allocates a frame
    t = np.arange(0.0, 1.0, 0.01)
    log = RunLog({"t": t, "q": np.zeros((len(t), 3)), "q_r": np.zeros((len(t), 3))})
    with pytest.raises(InputError, match=r"recording\.rate_3d"):
        write_recording(log, tmp_path / "x.rrd", rate_3d=1e15)
    assert not (tmp_path / "x.rrd").exists()


# --------------------------------------------------------------------------------------------
# Accepted, with a word: saturation, a torque layer a velocity plant drops
# --------------------------------------------------------------------------------------------


def test_saturated_torques_warn_and_are_kept_in_metrics(
    tmp_path: Path, geometry: Geometry, capsys: pytest.CaptureFixture[str]
) -> None:
    """k_omega = 1e12: the torque layer asks for far more than the motors give, so nearly every
    step saturates at +-2 tau_max per side. The run is kept (exit 0) and says so, once, on
    stderr and in metrics.json["warnings"], with the fraction metrics.json holds."""
    text = show_toml(load_scenario("figure-eight"))
    assert text.count("k_omega = 40.0") == 1
    sc = tmp_path / "stiff.toml"
    sc.write_text(text.replace("k_omega = 40.0", "k_omega = 1e12"))
    out = tmp_path / "stiff"
    argv = ["run", str(sc), "--duration", "0.5", "--no-record", "--no-figures", "--out", str(out)]
    assert main(argv) == EXIT_OK
    err = [ln for ln in capsys.readouterr().err.splitlines() if "saturation_fraction" in ln]
    m = _metrics(out)
    assert m["saturation_fraction"] > 0.9
    assert len(err) == 1 and err[0].startswith("ssmr-mj: warning: saturation_fraction: ")
    assert f"{m['saturation_fraction']:.1%}" in err[0] and "20%" in err[0]
    assert err[0].removeprefix("ssmr-mj: warning: ") in m["warnings"]
    torque = RunLog.load(out / "trajectory.npz")["torque"]
    side = 2.0 * geometry.tau_max
    assert np.nanmax(np.abs(torque)) == pytest.approx(side, rel=1e-9)  # clipped, never more
    # the scenario's own gains: a few saturated steps at the start, below the threshold
    out2 = tmp_path / "paper"
    argv2 = ["run", "figure-eight", "--duration", "0.5", "--no-record", "--no-figures"]
    assert main([*argv2, "--out", str(out2)]) == EXIT_OK
    m2 = _metrics(out2)
    assert m2["saturation_fraction"] <= HEALTH["saturation_fraction"][0]
    assert not any("saturation" in w for w in m2["warnings"])
    assert "saturation" not in capsys.readouterr().err


def test_health_warnings_thresholds() -> None:
    lim = HEALTH["saturation_fraction"][0]
    base = {"duration_s": 10.0, "control_dt_s": 0.01, "rate_limit_misses": 0}
    assert health_warnings({**base, "saturation_fraction": lim}) == []
    assert health_warnings({**base, "saturation_fraction": None, "rate_limit_misses": None}) == []
    (w,) = health_warnings({**base, "saturation_fraction": 0.2001})
    assert w.startswith("saturation_fraction: ") and "20.0%" in w
    ticks = 10.0 / 0.01
    assert health_warnings({**base, "rate_limit_misses": int(0.2 * ticks)}) == []
    (w,) = health_warnings({**base, "rate_limit_misses": int(0.2 * ticks) + 1})
    assert w.startswith("rate_limit_misses: ") and "20.1%" in w


def test_plant_ideal_says_it_drops_the_scenarios_torque_layer(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """scenarios/README.md: the command line warns when --plant moves a MuJoCo scenario, with its
    torque layer, to a velocity plant; the paper's own velocity scenarios say nothing."""
    for plant in ("ideal", "unicycle"):
        out = tmp_path / plant
        argv = ["run", "figure-eight", "--plant", plant, *QUICK, "--no-record", "--no-figures"]
        assert main([*argv, "--out", str(out)]) == EXIT_OK
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("ssmr-mj: warning: "), err
        assert f"--plant {plant} drops the scenario's torque layer (backstepping)" in err[0]
        m = _metrics(out)
        assert m["torque_layer"] is None and m["saturation_fraction"] is None
        assert m["warnings"] == [err[0].removeprefix("ssmr-mj: warning: ")]
    out = tmp_path / "own"
    argv = ["run", "figure-eight-unicycle", *QUICK, "--no-record", "--no-figures"]
    assert main([*argv, "--out", str(out)]) == EXIT_OK
    assert capsys.readouterr().err == "" and _metrics(out)["warnings"] == []


# --------------------------------------------------------------------------------------------
# sweep: --dask that is not an address, a sweep too large to plan, planning unchanged
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "address", ["banana", "tcp://", "tcp://host", "host:0", "host:99999", "htp://h:1", "local:0"]
)
def test_a_dask_value_that_is_not_an_address_is_refused_at_once(
    address: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    t0 = time.perf_counter()
    rc = main(["sweep", "robustness", "--dask", address, "--out", str(tmp_path / "sw")])
    took = time.perf_counter() - t0
    assert rc == EXIT_BAD_INPUT
    line = _one_error(capsys.readouterr().err)
    assert f"--dask {address}: " in line
    assert took < 5.0, f"{took:.1f} s before the refusal: it must not plan or wait"
    assert not (tmp_path / "sw").exists()
    with pytest.raises(SweepError):
        DaskExecutor(address, connect_timeout=0.1)


def test_dask_addresses_of_every_accepted_form_pass_the_check() -> None:
    accepted = ["local:2", "tcp://127.0.0.1:8786", "10.0.0.5:8786", "tcp://[::1]:8786/"]
    accepted += ["tcp://sched.example:1", "tls://h:8786", "inproc://10.0.0.1/123/1"]
    for address in accepted:
        check_address(address)


def test_the_dask_refusal_end_to_end_has_no_traceback_at_exit(tmp_path: Path) -> None:
    """What the trial saw: the line, then a 13 s wait and "Exception ignored ... TimeoutError"
    from a Client that never started. The process must end with the one line."""
    import subprocess
    import sys

    t0 = time.perf_counter()
    res = subprocess.run(
        [sys.executable, "-m", "ssmr_mj.cli", "sweep", "robustness", "--dask", "banana",
         "--out", str(tmp_path / "sw")],
        capture_output=True, text=True, timeout=300, cwd=Path(__file__).resolve().parent.parent,
    )  # fmt: skip
    took = time.perf_counter() - t0
    assert res.returncode == EXIT_BAD_INPUT
    assert _one_error(res.stderr).startswith("ssmr-mj: error: --dask banana: not a scheduler")
    assert "Exception ignored" not in res.stderr and "TimeoutError" not in res.stderr
    assert took < 60.0  # the import of the package, not a 13 s wait on top (on a loaded machine)


def _big_sweep(tmp: Path, samples: int) -> Path:
    p = tmp / "big.toml"
    p.write_text(
        f'name = "big"\nbase = "figure-eight"\nsamples = {samples}\nseed = 0\n'
        '[grid]\n"limits.scaling" = [true, false]\n'
        '[random]\n"initial.q[1]" = { uniform = [-1.5, 1.5] }\n'
    )
    return p


def test_a_sweep_too_large_to_plan_is_refused_at_once_even_with_force(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _big_sweep(tmp_path, 1_000_000)
    t0 = time.perf_counter()
    rc = main(["sweep", str(path), "--force", "--out", str(tmp_path / "sw")])
    took = time.perf_counter() - t0
    assert rc == EXIT_BAD_INPUT
    line = _one_error(capsys.readouterr().err)
    assert "2 x 1000000 = 2000000 runs" in line and f"the {MAX_PLAN_RUNS} runs" in line, line
    assert took < 5.0 and not (tmp_path / "sw").exists()
    # without --force the spec's own max_runs speaks first, as before
    assert main(["sweep", str(_big_sweep(tmp_path, 3000))]) == EXIT_BAD_INPUT
    assert "6000 runs is more than max_runs = 4096" in _one_error(capsys.readouterr().err)


def test_planning_reports_progress_and_ends_at_the_total(tmp_path: Path) -> None:
    spec = load_spec(_big_sweep(tmp_path, 300))
    seen: list[tuple[int, int]] = []
    runs = expand(spec, progress=lambda done, n: seen.append((done, n)))
    assert len(runs) == 600
    assert seen == [(256, 600), (512, 600), (600, 600)]


#: sha256 (first 16 hex digits) of the built-in sweeps' run ids, one per line in run order, and
#: of their scenarios' TOML, as planned before planning was sped up (issue 16): the ids are a
#: contract (sweeps/README.md) and a resumed sweep finds its runs by them. Re-pinned when the
#: scenario schema grew (the `custom` sections, `coulomb_at_reference`, `heading_hysteresis`) and
#: when a default changed (`coulomb_at_reference = true`): a run's id hashes its resolved TOML,
#: so new keys and new defaults give new ids (CHANGELOG).
BUILTIN_PLANS = {
    "gains": (36, "5ee651314e1f3804", "3fbcba0162815095"),
    "icr-constant-mu": (16, "a89c871e0b0e9203", "dd3e4b128e742186"),
    "icr-random-mu": (16, "191825ce923c860b", "817e6e0fd4b82216"),
    "robustness": (256, "a17366a6fa335c7d", "ecf52f67313ed778"),
}


@pytest.mark.parametrize("name", sorted(BUILTIN_PLANS))
def test_the_built_in_sweeps_plan_the_same_runs_and_ids(name: str) -> None:
    assert name in builtin_sweeps()
    runs = expand(load_spec(resolve_sweep(name)))
    ids = hashlib.sha256("\n".join(r.run_id for r in runs).encode()).hexdigest()[:16]
    tomls = hashlib.sha256("".join(r.toml for r in runs).encode()).hexdigest()[:16]
    assert (len(runs), ids, tomls) == BUILTIN_PLANS[name]
    assert all(r.toml == to_toml(r.scenario) for r in runs[:4])

"""Cost of the closed loop against its physics, for one robot and for batches (issue 8 targets).

Run: ``python benchmarks/bench_closed_loop.py [--scenario NAME] [--duration S] [--batch-duration S]
[--sizes 64 256] [--seeds 64] [--profile] [--top N]``.

All figures are measured in this one process, the ratios from runs made back to back; the
scenario is the paper's (``figure-eight``, 60 s) with recording off:

1. N = 1: ``ssmr_mj.runner.run`` (reference, law, scaling, friction, torque layer, logging,
   metrics, building the plant) against a Python replay of the run's own logged side torques
   through ``mujoco.mj_step`` on one MjData (the same number of physics steps, each sample's
   torques held for its log period). Target <= 3.0, goal <= 2.0.
2. N = 64 and 256 on all cores: ``run_batch`` of N seeds per robot-step against a raw
   ``mujoco.batch.Batch.step`` of N robots under the paper run's replayed torques, per
   robot-step, at the same N. Target <= 1.5, goal <= 1.2. (``--batch-duration``, default 10 s,
   keeps this part short; the ratio does not depend on it.)
3. 64 seeds of the paper scenario: 64 sequential single runs against one batch of 64, wall time.
   Target >= 4, goal >= 6.

With ``--profile`` the N = 1 run is profiled and its time grouped by layer (plant, torque layer,
kinematic law, friction, loop, log): where the remaining time goes.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import pstats
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
from mujoco.batch import Batch

try:  # run as a script from a source checkout without installing the package
    import ssmr_mj  # noqa: F401
except ModuleNotFoundError:  # pragma: no cover
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from ssmr_mj.errors import SimulationError, SsmrError
from ssmr_mj.model import RobotIds, load_model
from ssmr_mj.runner import RunResult, run, run_batch
from ssmr_mj.scenario import Scenario, load_scenario, resolve_scene, with_overrides


def _wheel_torques(result: RunResult) -> np.ndarray:
    """(n_samples, 4) per-wheel torques [N m] of a run's log: each side's torque split in two."""
    tau = result.log["torque"]
    return 0.5 * np.column_stack((tau[:, 0], tau[:, 0], tau[:, 1], tau[:, 1]))


def replay(sc: Scenario, result: RunResult) -> float:
    """Wall time [s] of a Python mj_step loop over the run's steps under its logged torques."""
    m = load_model(resolve_scene(sc))
    ids = RobotIds.resolve(m)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, ids.home_key)
    mujoco.mj_forward(m, d)
    tau = _wheel_torques(result)
    k_log = round(sc.rates.log_dt / m.opt.timestep)
    steps = int(result.metrics["steps"])
    ctrl, adr, step = d.ctrl, ids.ctrl, mujoco.mj_step
    t0 = time.perf_counter()
    for k in range(steps):
        if k % k_log == 0:
            ctrl[adr] = tau[k // k_log]
        step(m, d)
    return time.perf_counter() - t0


def raw_batch(sc: Scenario, result: RunResult, n: int) -> float:
    """Wall time [s] of raw Batch.step for n robots over the run's steps under its torques."""
    m = load_model(resolve_scene(sc))
    ids = RobotIds.resolve(m)
    b = Batch(m, n, nthread=0, persistent=True)
    b.reset(keyframe=ids.home_key)
    ctrl = b.bind("ctrl")
    tau = _wheel_torques(result)
    k_log = round(sc.rates.log_dt / m.opt.timestep)
    steps = int(result.metrics["steps"])
    t0 = time.perf_counter()
    for k in range(steps):
        if k % k_log == 0:
            ctrl[:, ids.ctrl] = tau[k // k_log]
        b.step()
    return time.perf_counter() - t0


def seeds(sc: Scenario, n: int) -> list[Scenario]:
    """n copies of the scenario with seeds 0 .. n-1 (each draws its own mu_i(t))."""
    return [dataclasses.replace(sc, seed=i) for i in range(n)]


def timed(fn, *args):
    t0 = time.perf_counter()
    out = fn(*args)
    return time.perf_counter() - t0, out


def _check(results: list[RunResult]) -> None:
    bad = [r for r in results if r.diverged]
    if bad:
        raise SimulationError(f"bench: a run diverged: {bad[0].reason}")


def single(sc: Scenario) -> None:
    wall, result = timed(run, sc)
    _check([result])
    steps = int(result.metrics["steps"])
    rep = replay(sc, result)
    print(f"1. one robot, {sc.name}, {steps} physics steps ({result.metrics['duration_s']:g} s)")
    print(f"   closed loop (runner.run)       {wall:7.2f} s  {wall / steps * 1e6:6.1f} us/step")
    print(f"   replay of its torques, mj_step {rep:7.2f} s  {rep / steps * 1e6:6.1f} us/step")
    print(f"   ratio closed loop / replay: {wall / rep:.2f}  (target <= 3.0, goal <= 2.0)")


def batches(sc: Scenario, sizes: list[int]) -> None:
    print(f"2. batches of {sc.name} seeds, {sc.duration:g} s each, all cores")
    for n in sizes:
        wall, results = timed(run_batch, seeds(sc, n))
        _check(results)
        steps = int(results[0].metrics["steps"])
        raw = raw_batch(sc, results[0], n)
        per, per_raw = wall / (n * steps) * 1e6, raw / (n * steps) * 1e6
        print(
            f"   N = {n:4d}: run_batch {per:5.2f} us/robot-step, raw Batch.step {per_raw:5.2f} "
            f"us/robot-step, ratio {per / per_raw:.2f}  (target <= 1.5, goal <= 1.2); "
            f"log {results[0].metrics['samples'] * n:,} samples"
        )


def sequential_vs_batch(sc: Scenario, n: int) -> None:
    scs = seeds(sc, n)
    t_seq, singles = timed(lambda: [run(s) for s in scs])
    _check(singles)
    t_batch, together = timed(run_batch, scs)
    _check(together)
    print(f"3. {n} seeds of {sc.name} ({sc.duration:g} s each)")
    print(f"   {n} sequential single runs {t_seq:7.1f} s, one batch {t_batch:7.1f} s")
    print(f"   ratio sequential / batch: {t_seq / t_batch:.2f}  (target >= 4, goal >= 6)")


_LAYERS = (
    ("plant (mujoco.batch step, state read-out)", ("ssmr_mj/plant/", "mujoco")),
    ("torque layer", ("controllers/backstepping.py", "controllers/wheel_pi.py")),
    ("kinematic law, reference, scaling", ("controllers/transverse.py", "controllers/kanayama.py",
                                           "controllers/references.py", "controllers/scaling.py")),
    ("friction", ("ssmr_mj/friction/",)),
    ("log and metrics", ("ssmr_mj/runlog.py", "ssmr_mj/metrics.py")),
    ("loop", ("ssmr_mj/loop.py", "ssmr_mj/runner.py")),
)  # fmt: skip


def profile(sc: Scenario) -> None:
    prof = cProfile.Profile()
    prof.enable()
    run(sc)
    prof.disable()
    stats = pstats.Stats(prof)
    total = 0.0
    by_layer = dict.fromkeys([name for name, _ in _LAYERS] + ["other"], 0.0)
    for (file, _, func), (_, _, tottime, _, _) in stats.stats.items():  # type: ignore[attr-defined]
        total += tottime
        where = f"{file}:{func}"
        for name, keys in _LAYERS:
            if any(key in where for key in keys):
                by_layer[name] += tottime
                break
        else:
            by_layer["other"] += tottime
    print(f"profile of one run of {sc.name} ({total:.2f} s of own time under cProfile):")
    for name, t in sorted(by_layer.items(), key=lambda kv: -kv[1]):
        print(f"   {name:<44} {t:6.2f} s  {100 * t / total:5.1f} %")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="figure-eight", help="built-in name or file")
    ap.add_argument("--duration", type=float, help="simulated time [s] (default: the scenario's)")
    ap.add_argument("--batch-duration", type=float, default=10.0,
                    help="simulated time [s] of part 2 (default 10)")  # fmt: skip
    ap.add_argument("--sizes", type=int, nargs="+", default=[64, 256], help="part 2 batch sizes")
    ap.add_argument("--seeds", type=int, default=64, help="part 3 runs")
    ap.add_argument("--profile", action="store_true", help="profile part 1 by layer")
    args = ap.parse_args(argv)
    try:
        base = with_overrides(load_scenario(args.scenario), record=False, duration=args.duration)
        single(base)
        batches(with_overrides(base, duration=args.batch_duration), args.sizes)
        sequential_vs_batch(base, args.seeds)
        if args.profile:
            profile(base)
    except SsmrError as exc:
        print(f"bench_closed_loop: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    rc = main()
    if rc:  # exit only on failure, so `ssmr-mj bench` (runpy) goes on to the next script
        sys.exit(rc)

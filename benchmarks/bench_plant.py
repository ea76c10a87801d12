"""Cost of one physics step: a bare ``mujoco.mj_step`` loop vs ``MujocoPlant`` measuring every step.

Run: ``python benchmarks/bench_plant.py [--steps N] [--repeats R] [--scene FILE]``.

Both loops use the same compiled model (the plant's own ``model``, a separate ``MjData`` for the
bare loop), start from the ``home`` keyframe and hold the same constant wheel torques (a gentle left
turn, so the four wheel contacts are active). Reported: microseconds per physics step, best of R
repeats of N steps, for

- ``mj_step``: ``mujoco.mj_step(model, data)`` in a Python loop, nothing else;
- ``plant.step(N)``: the plant's own stepping (yaw unwrapping, warning check) without measuring;
- ``plant loop``: ``set_torques`` + ``step()`` + ``measure()`` every step, as the runner's torque
  layer needs it;

and each one's ratio to the bare loop.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

try:  # run as a script from a source checkout without installing the package
    import ssmr_mj  # noqa: F401
except ModuleNotFoundError:  # pragma: no cover
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from ssmr_mj.errors import SsmrError
from ssmr_mj.plant import MujocoPlant

TAU_L, TAU_R = 1.0, 2.0  # side torques [N m]: a gentle left turn


def bench_bare(plant: MujocoPlant, steps: int) -> float:
    """Seconds for ``steps`` bare mj_step calls on the plant's model from the home keyframe."""
    m = plant.model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, plant.ids.home_key)
    d.ctrl[plant.ids.ctrl] = (TAU_L / 2, TAU_L / 2, TAU_R / 2, TAU_R / 2)
    mujoco.mj_forward(m, d)
    step = mujoco.mj_step
    t0 = time.perf_counter()
    for _ in range(steps):
        step(m, d)
    dt = time.perf_counter() - t0
    if not np.all(np.isfinite(d.qpos)):
        raise SsmrError("bench: bare loop diverged")
    return dt


def bench_plant_step(plant: MujocoPlant, steps: int) -> float:
    """Seconds for ``plant.step(steps)`` (one call, no measuring)."""
    plant.reset(np.zeros(3))
    plant.set_torques(TAU_L, TAU_R)
    t0 = time.perf_counter()
    plant.step(steps)
    return time.perf_counter() - t0


def bench_plant_loop(plant: MujocoPlant, steps: int) -> float:
    """Seconds for ``steps`` iterations of set_torques + step() + measure()."""
    plant.reset(np.zeros(3))
    t0 = time.perf_counter()
    for _ in range(steps):
        plant.set_torques(TAU_L, TAU_R)
        plant.step()
        plant.measure()
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=5000, help="physics steps per repeat")
    ap.add_argument("--repeats", type=int, default=3, help="repeats (the best is reported)")
    ap.add_argument("--scene", type=Path, default=None, help="scene MJCF (default: scene.xml)")
    args = ap.parse_args(argv)
    if args.steps < 1 or args.repeats < 1:
        print("bench_plant: --steps and --repeats must be >= 1", file=sys.stderr)
        return 2
    try:
        plant = MujocoPlant(args.scene)
    except SsmrError as e:
        print(f"bench_plant: {e}", file=sys.stderr)
        return 2
    n = args.steps
    benches = (
        ("mj_step (bare)", bench_bare),
        ("plant.step(N)", bench_plant_step),
        ("plant loop: set_torques+step+measure", bench_plant_loop),
    )
    best = {name: min(fn(plant, n) for _ in range(args.repeats)) for name, fn in benches}
    base = best["mj_step (bare)"] / n
    print(f"model: {plant.model.nv} dofs, dt = {plant.dt} s; {n} steps, best of {args.repeats}")
    print(f"{'loop':<40} {'us/step':>9} {'ratio':>7} {'x real time':>12}")
    for name, total in best.items():
        us = total / n * 1e6
        print(f"{name:<40} {us:9.2f} {total / n / base:7.2f} {plant.dt / (total / n):12.1f}")
    return 0


if __name__ == "__main__":
    rc = main()
    if rc:  # exit only on failure, so `ssmr-mj bench` (runpy) goes on to the next script
        sys.exit(rc)

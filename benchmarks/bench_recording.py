"""Benchmark: time and size of the Rerun recording (and the figures) of a 60 s run.

A synthetic run log of the paper's length (60 s at the runner's 0.01 s: 6001 samples of every
signal, plus five body poses) is recorded with the default scene's model at rate_3d = 30 Hz. As the
run's wall time we take the physics alone: the default scene stepped for the same 60 s under
constant motor commands (a lower bound of a real run's wall time, so the ratio printed is an upper
bound of what recording adds). Targets (issue 5): recording <= 10 % of the run's wall time, the
file <= 20 MB.

Usage: python benchmarks/bench_recording.py [--duration 60] [--rate-3d 30] [--no-physics]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

# a benchmark measures the checkout it is in, even where another ssmr-mj is installed
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from ssmr_mj.paths import default_scene
from ssmr_mj.plots import paper_figures
from ssmr_mj.recording import write_recording

# the synthetic log lives with the tests (tests/synthetic.py), not in the package
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from synthetic import PATCHES, circle_log

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _targets import target


def physics_wall_time(model: mujoco.MjModel, duration: float) -> float:
    """Wall time [s] of stepping the model for ``duration`` [s] of simulation, gently turning."""
    data = mujoco.MjData(model)
    n = round(duration / model.opt.timestep)
    if model.nu >= 4:
        data.ctrl[:] = np.array([0.3, 0.3, 0.6, 0.6])[: model.nu]
    t0 = time.perf_counter()
    mujoco.mj_step(model, data, nstep=n)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0, help="run length [s]")
    ap.add_argument("--dt", type=float, default=0.01, help="log sample period [s]")
    ap.add_argument("--rate-3d", type=float, default=30.0, help="3D sampling rate [Hz]")
    ap.add_argument("--no-physics", action="store_true", help="skip the physics reference")
    args = ap.parse_args()

    model = mujoco.MjModel.from_xml_path(str(default_scene()))
    log = circle_log(duration=args.duration, dt=args.dt)
    print(f"log: {log.n} samples over {args.duration:g} s, {len(log.meta['bodies'])} bodies")

    with tempfile.TemporaryDirectory() as tmp:
        times = []
        for i in range(3):  # the first call includes the SDK's one-off start-up
            t0 = time.perf_counter()
            path = write_recording(
                log, Path(tmp) / f"r{i}", model, rate_3d=args.rate_3d, patches=PATCHES
            )
            times.append(time.perf_counter() - t0)
        t_rec = times[0]
        size_mb = path.stat().st_size / 1e6
        t0 = time.perf_counter()
        figs = paper_figures(log, Path(tmp) / "figures")
        t_fig = time.perf_counter() - t0

    print(
        f"recording: {t_rec:.3f} s wall first call, {min(times[1:]):.3f} s warm, "
        f"{size_mb:.2f} MB {target('synthetic recording size', size_mb, '<=', 20.0, ' MB')}"
    )
    print(f"figures:   {t_fig:.3f} s wall for {len(figs)} PNGs")
    if not args.no_physics:
        t_phys = physics_wall_time(model, args.duration)
        steps = round(args.duration / model.opt.timestep)
        print(f"physics:   {t_phys:.3f} s wall for {steps} steps of the default scene")
        print(
            f"recording / physics-only run time = {100 * t_rec / t_phys:.1f} % "
            f"{target('synthetic recording / physics', 100 * t_rec / t_phys, '<=', 10.0, ' %')}"
            " (a real run also runs the controller, so its ratio is lower)"
        )
        print(f"figures / physics-only run time   = {100 * t_fig / t_phys:.1f} %")


if __name__ == "__main__":
    main()

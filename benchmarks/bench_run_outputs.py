"""Benchmark: what writing a run's outputs adds to the real 60 s paper run (issue 5 targets).

One process, one run: the paper scenario (``figure-eight``) on the MuJoCo plant through the runner,
then its Rerun recording (``recording.rrd`` at the scenario's rate_3d) and its figures, written
from that run's own log. Prints the wall times, their ratios to the run, and the recording's size.
Targets: the recording adds <= 10 % to the run's wall time; the 60 s recording is <= 20 MB.

Usage: python benchmarks/bench_run_outputs.py [--scenario figure-eight] [--duration 60] [--quick]

``--quick`` (what ``ssmr-mj bench`` runs by default): 30 s of the scenario instead of its 60 s and
no figures (they have no target), noisier; the recording's fixed costs (the model's meshes) weigh
more against a shorter run, which raises its share; the size target scales with the duration
(20 MB per 60 s).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

# a benchmark measures the checkout it is in, even where another ssmr-mj is installed
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from ssmr_mj.model import load_model
from ssmr_mj.plots import paper_figures
from ssmr_mj.recording import write_recording
from ssmr_mj.runner import run
from ssmr_mj.scenario import load_scenario, with_overrides

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _targets import target


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="figure-eight", help="built-in name or path")
    ap.add_argument("--duration", type=float, default=None, help="override the duration [s]")
    ap.add_argument("--quick", action="store_true", help="30 s, no figures (noisier)")
    args = ap.parse_args()
    if args.quick:
        args.duration = args.duration or 30.0
        print("quick: a 30 s run and no figures, so these figures are noisier than the full run's")
    sc = with_overrides(load_scenario(args.scenario), duration=args.duration, record=False)

    t0 = time.perf_counter()
    result = run(sc)
    t_run = time.perf_counter() - t0
    model = load_model(result.log.meta["scene"])
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        rrd = write_recording(
            result.log, Path(tmp) / "recording.rrd", model, sc.recording.rate_3d, sc.terrain
        )
        t_rec = time.perf_counter() - t0
        size_mb = rrd.stat().st_size / 1e6
        t0 = time.perf_counter()
        figs = [] if args.quick else paper_figures(result.log, Path(tmp) / "figures")
        t_fig = time.perf_counter() - t0

    print(f"scenario {sc.name}, {sc.duration:g} s simulated, {result.log.n} samples")
    print(f"  run (runner, no outputs)   {t_run:8.2f} s")
    share = target("recording / run", 100 * t_rec / t_run, "<=", 10.0, " %")
    print(f"  recording.rrd              {t_rec:8.2f} s   {100 * t_rec / t_run:5.1f} % of the run"
          f"  {share}")  # fmt: skip
    if not args.quick:
        share_fig = f"{100 * t_fig / t_run:5.1f} %"
        print(f"  figures ({len(figs)})                {t_fig:8.2f} s   {share_fig}")
    size = target(f"recording size, {sc.duration:g} s", size_mb, "<=", 20.0 * sc.duration / 60.0,
                  " MB")  # fmt: skip
    print(f"  recording size             {size_mb:8.2f} MB  {size}"
          + ("" if sc.duration == 60.0 else " (20 MB per 60 s)"))  # fmt: skip


if __name__ == "__main__":
    main()

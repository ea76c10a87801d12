"""``ssmr-mj``: run scenarios headless, view recordings, plot runs, list scenarios, benchmark.

    ssmr-mj run SCENARIO [--plant mujoco|ideal|unicycle] [--no-scaling] [--duration S]
                         [--seed N] [--out DIR] [--no-record] [--no-figures]
    ssmr-mj view RUN_DIR|FILE
    ssmr-mj plot RUN_DIR [RUN_DIR ...] [--out FILE]
    ssmr-mj list
    ssmr-mj bench
    ssmr-mj sweep FILE [--out DIR] [--dask ADDRESS | --dask local:N] [--batch-size N]
                       [--record worst|all|none] [--no-figures] [--force]

Exit codes: 0 success; 1 the run failed or diverged (what was computed is still written);
2 bad input (one line on stderr, no traceback).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

from controllers.errors import ControllerError

from .errors import SsmrError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    """argparse with the project's exit code 2 and a one-line message."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"ssmr-mj: error: {message}\n")
        raise SystemExit(EXIT_BAD_INPUT)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="ssmr-mj", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    r = sub.add_parser("run", help="run a scenario headless and write its run folder")
    r.add_argument("scenario", help="built-in name (see `ssmr-mj list`) or a .toml/.py path")
    r.add_argument("--plant", choices=["mujoco", "ideal", "unicycle"], help="override the plant")
    r.add_argument("--no-scaling", action="store_true", help="pass the law's commands unscaled")
    r.add_argument("--duration", type=float, metavar="S", help="simulated time [s]")
    r.add_argument("--seed", type=int, metavar="N", help="seed of the random friction schedules")
    r.add_argument("--out", type=Path, metavar="DIR", help="run folder (default runs/NAME-PLANT)")
    r.add_argument("--no-record", action="store_true", help="do not write recording.rrd")
    r.add_argument("--no-figures", action="store_true", help="do not write figures/*.png")

    v = sub.add_parser("view", help="open the Rerun viewer on a recording")
    v.add_argument("path", type=Path, help="a run folder or an .rrd file")

    pl = sub.add_parser("plot", help="figures of one run, or an overlay of several runs")
    pl.add_argument("runs", type=Path, nargs="+", help="run folders (with trajectory.npz)")
    pl.add_argument("--out", type=Path, help="overlay figure path (default: first run's figures/)")

    sub.add_parser("list", help="list the built-in scenarios")
    sub.add_parser("bench", help="run the benchmarks under benchmarks/ (source checkout only)")
    from .sweep.cli import add_parser as _add_sweep

    _add_sweep(sub)
    return p


def _json_safe(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_json_safe(v) for v in x]
    return x


def write_run(result: Any, out: Path, *, record: bool, figures: bool) -> list[str]:
    """Write a run folder: metrics.json, trajectory.npz, recording.rrd, figures/*.png.

    Returns the problems met while writing the optional outputs (empty when all went well);
    metrics.json and trajectory.npz are written first so that nothing computed is lost.
    """
    out.mkdir(parents=True, exist_ok=True)
    result.log.save(out / "trajectory.npz")
    problems: list[str] = []
    if record:
        try:
            from .model import load_model
            from .recording import write_recording

            model = load_model(result.log.meta.get("scene"))
            write_recording(
                result.log, out / "recording.rrd", model, rate_3d=result.scenario.recording.rate_3d
            )
        except Exception as exc:  # a failed recording must not lose the run
            problems.append(f"recording: {type(exc).__name__}: {exc}")
    if figures:
        try:
            from .plots import paper_figures

            paper_figures(result.log, out / "figures")
        except Exception as exc:
            problems.append(f"figures: {type(exc).__name__}: {exc}")
    metrics = dict(result.metrics)
    metrics["output_problems"] = problems
    (out / "metrics.json").write_text(json.dumps(_json_safe(metrics), indent=2) + "\n")
    return problems


def _cmd_run(args: argparse.Namespace) -> int:
    from .runner import run
    from .scenario import load_scenario, with_overrides

    sc = load_scenario(args.scenario)
    sc = with_overrides(
        sc,
        plant=args.plant,
        scaling=False if args.no_scaling else None,
        duration=args.duration,
        seed=args.seed,
        record=False if args.no_record else None,
    )
    out = args.out or Path("runs") / f"{sc.name}-{sc.plant.kind}"
    interactive = sys.stderr.isatty() and not os.environ.get("CI")
    print(f"ssmr-mj: running {sc.name} on the {sc.plant.kind} plant for {sc.duration:g} s -> {out}")
    result = run(sc, progress=interactive)
    problems = write_run(result, out, record=sc.recording.enabled, figures=not args.no_figures)
    m = result.metrics
    print(
        f"  err_pos_rms_steady = {m.get('err_pos_rms_steady')!s:.6} m, "
        f"err_theta_max_steady = {m.get('err_theta_max_steady')!s:.6} rad, "
        f"icr_violation_fraction = {m.get('icr_violation_fraction')}, "
        f"vy_max_abs_steady = {m.get('vy_max_abs_steady')!s:.6} m/s, "
        f"real_time_factor = {m.get('real_time_factor')!s:.5}"
    )
    for p in problems:
        sys.stderr.write(f"ssmr-mj: warning: {p}\n")
    if result.diverged:
        sys.stderr.write(f"ssmr-mj: run diverged: {result.reason}\n")
        return EXIT_FAILED
    return EXIT_FAILED if problems else EXIT_OK


def _cmd_view(args: argparse.Namespace) -> int:
    from .recording import view

    rc = view(args.path)
    if rc != 0:
        sys.stderr.write(f"ssmr-mj: the Rerun viewer exited with code {rc}\n")
        return EXIT_FAILED
    return EXIT_OK


def _cmd_plot(args: argparse.Namespace) -> int:
    from .plots import compare_plants, paper_figures
    from .runlog import RunLog

    logs = [RunLog.load(Path(r) / "trajectory.npz" if Path(r).is_dir() else r) for r in args.runs]
    if len(logs) == 1:
        out_dir = args.out or Path(args.runs[0]) / "figures"
        for p in paper_figures(logs[0], out_dir):
            print(p)
    else:
        out = args.out or Path(args.runs[0]) / "figures" / "compare_plants.png"
        print(compare_plants(logs, out))
    return EXIT_OK


def _cmd_list(args: argparse.Namespace) -> int:
    from .scenario import builtin_names, load_scenario

    for name in builtin_names():
        try:
            desc = load_scenario(name).description
        except SsmrError as exc:
            desc = f"(does not load: {exc})"
        print(f"{name:28s} {desc}")
    return EXIT_OK


def _cmd_bench(args: argparse.Namespace) -> int:
    import runpy

    bench = Path(__file__).resolve().parent.parent / "benchmarks"
    if not bench.is_dir():
        raise SsmrError("bench: benchmarks/ is only in a source checkout of ssmr-mj")
    argv = sys.argv
    for script in sorted(bench.glob("bench_*.py")):
        print(f"== {script.name}")
        sys.argv = [str(script)]  # each script parses its own (empty) command line, not ours
        try:
            runpy.run_path(str(script), run_name="__main__")
        finally:
            sys.argv = argv
    return EXIT_OK


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .sweep.cli import command

    return command(args)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``ssmr-mj`` console script; returns the exit code."""
    args = _parser().parse_args(argv)
    handler = {
        "run": _cmd_run,
        "view": _cmd_view,
        "plot": _cmd_plot,
        "list": _cmd_list,
        "bench": _cmd_bench,
        "sweep": _cmd_sweep,
    }[args.command]
    try:
        return handler(args)
    except (SsmrError, ControllerError) as exc:
        sys.stderr.write(f"ssmr-mj: error: {exc}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        sys.stderr.write("ssmr-mj: interrupted\n")
        return EXIT_FAILED


if __name__ == "__main__":
    raise SystemExit(main())

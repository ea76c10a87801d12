"""The ``ssmr-mj`` command line: run scenarios headless, show, view, plot, list, benchmark.

    ssmr-mj run SCENARIO [--plant mujoco|ideal|unicycle] [--no-scaling] [--duration S]
                         [--seed N] [--out DIR] [--no-record] [--no-figures]
    ssmr-mj show SCENARIO
    ssmr-mj view RUN_DIR|FILE [--web [--web-port N] [--grpc-port N]]
    ssmr-mj plot RUN_DIR [RUN_DIR ...] [--out FILE]
    ssmr-mj list
    ssmr-mj bench
    ssmr-mj --version
    ssmr-mj sweep FILE [--out DIR] [--dask ADDRESS | --dask local:N] [--batch-size N]
                       [--record worst|all|none] [--no-figures] [--force]
    ssmr-mj calibrate [ROBOT] [--config FILE] [--mu LIST] [--out DIR] [--dask ADDRESS] ...

Exit codes: 0 success; 1 the run failed or diverged (what was computed is still written);
2 bad input (one line on stderr, no traceback). The run folder's files are documented in
docs/outputs.md.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

from ssmr_mj.controllers.errors import ControllerError

from .errors import SsmrError
from .outputs import (
    HEADLINE,
    check_out_dir,
    check_run_input,
    default_out_dir,
    headline,
    health_warnings,
    run_warnings,
    write_run,
)
from .sweep.cli import out_path

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_FAILED",
    "EXIT_OK",
    "HEADLINE",
    "bench_dir",
    "check_out_dir",
    "headline",
    "main",
    "run_warnings",
    "write_run",
]

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2

_DESCRIPTION = (
    "ssmr-mj: a MuJoCo testbed for the four-wheel skid-steering robot MMS. Run scenarios "
    "headless, show them as TOML, view their Rerun recordings, plot runs, list the built-ins, "
    "run the benchmarks."
)

_EXIT_CODES = """\
exit codes:
  0  success
  1  the run failed or diverged: what was computed is still written, and metrics.json has
     "diverged": true and a "reason"; or an output could not be written (see stderr)
  2  bad input: a one-line message on stderr, nothing simulated

The run folder (metrics.json, trajectory.npz, recording.rrd, figures/) is documented in
docs/outputs.md."""


class _Parser(argparse.ArgumentParser):
    """argparse with the project's exit code 2 and a one-line message."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"ssmr-mj: error: {message}\n")
        raise SystemExit(EXIT_BAD_INPUT)


def _version() -> str:
    """The installed distribution's version (the package's own when run from a bare checkout)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("ssmr-mj")
    except PackageNotFoundError:
        from . import __version__

        return __version__


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="ssmr-mj",
        description=_DESCRIPTION,
        epilog="Exit codes: 0 success, 1 the run failed or diverged, 2 bad input "
        "(ssmr-mj run --help says more).",
    )
    p.add_argument("--version", action="version", version=f"ssmr-mj {_version()}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    r = sub.add_parser(
        "run",
        help="run a scenario headless and write its run folder",
        description="Run a scenario headless and write its run folder.",
        epilog=_EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    r.add_argument("scenario", help="built-in name (see: ssmr-mj list) or a .toml or .py path")
    r.add_argument("--plant", choices=["mujoco", "ideal", "unicycle"], help="override the plant")
    r.add_argument("--no-scaling", action="store_true", help="pass the law's commands unscaled")
    r.add_argument("--duration", type=float, metavar="S", help="simulated time [s]")
    r.add_argument("--seed", type=int, metavar="N", help="seed of the random friction schedules")
    r.add_argument(
        "--out",
        type=out_path,
        metavar="DIR",
        help="run folder (default runs/NAME-PLANT, NAME the built-in's or the file's); the run "
        "replaces the files of an earlier run there",
    )
    r.add_argument("--no-record", action="store_true", help="do not write recording.rrd")
    r.add_argument("--no-figures", action="store_true", help="do not write figures/*.png")

    s = sub.add_parser(
        "show",
        help="print a scenario as TOML, every default filled in",
        description=(
            "Print the fully resolved scenario as TOML: every key with the value a run uses; "
            "keys left unset (computed at run time) as comments. ssmr-mj run of the printed "
            "file runs the same scenario."
        ),
    )
    s.add_argument("scenario", help="built-in name (see: ssmr-mj list) or a .toml or .py path")

    v = sub.add_parser(
        "view",
        help="open the Rerun viewer on a recording (--web: in a browser)",
        description=(
            "Open the Rerun viewer on a recording. Without a screen, --web serves it through "
            "Rerun's web viewer on 127.0.0.1 and prints the URL (Ctrl-C stops it). The file is "
            "read through first: a truncated or corrupt recording is refused, never served."
        ),
        epilog=(
            "Exit codes: 0 the viewer was closed (or Ctrl-C stopped the web viewer); 1 the "
            "viewer or the web server failed; 2 bad input, nothing started: no such recording, "
            "a file that is not a readable recording, a bad port, or no screen for the native "
            "viewer (the message names the --web command that works)."
        ),
    )
    v.add_argument("path", type=Path, help="a run folder or an .rrd file")
    v.add_argument("--web", action="store_true", help="serve the web viewer on 127.0.0.1")
    v.add_argument("--web-port", type=int, default=9090, metavar="N", help="HTTP port (9090)")
    v.add_argument("--grpc-port", type=int, default=9876, metavar="N", help="data port (9876)")

    pl = sub.add_parser("plot", help="figures of one run, or an overlay of several runs")
    pl.add_argument("runs", type=Path, nargs="+", help="run folders (with trajectory.npz)")
    pl.add_argument(
        "--out",
        type=out_path,
        help="figures folder of one run, or the overlay's file (default: the first run's figures/)",
    )

    sub.add_parser(
        "list", help="list the built-in scenarios and every component kind, with its origin"
    )
    bn = sub.add_parser(
        "bench",
        help="the benchmarks of a source checkout (benchmarks/): the headline ratios (--full: all)",
        description=(
            "Measure the headline ratios of benchmarks/ in under a minute (closed loop against "
            "its physics, N = 64 batch, 64 seeds sequential against one batch, the sweep's "
            "overhead, the recording's cost and size), each marked ok or MISSED beside its "
            "target, and list the missed ones at the end. --full runs every script at its own "
            "defaults (about 9 minutes). A missed target is reported, not an error: exit 0; a "
            "script that fails makes it 1 (the others still run)."
        ),
    )
    bn.add_argument("--full", action="store_true", help="every benchmark, full length")
    from .sweep.cli import add_parser as _add_sweep

    _add_sweep(sub)
    from .calibrate.cli import add_parser as _add_calibrate

    _add_calibrate(sub)
    return p


class ProgressBar:
    """A one-line progress bar on a terminal (stderr), fed simulated time [s]; silent unless
    ``enabled`` and stderr is a TTY. ``start`` draws it at once; while the kernels compile (the
    first run) it counts the compile's seconds until the run reports progress."""

    def __init__(self, total: float, enabled: bool) -> None:
        self.total = total
        self.enabled = enabled and sys.stderr.isatty()
        self.last = -1
        self._lock = threading.Lock()
        self._moving = threading.Event()

    @staticmethod
    def _line(pct: int, t: float, note: str = "") -> str:
        return f"\r  [{'#' * (pct // 4):<25}] {pct:3d}%  t = {t:6.1f} s{note}"

    def start(self, compiling: bool = False) -> None:
        """Draw the bar at 0 %; with ``compiling``, show the seconds spent so far until the
        first progress (a thread redraws the line every second)."""
        if not self.enabled:
            return
        sys.stderr.write(self._line(0, 0.0))
        sys.stderr.flush()
        if compiling:
            t0 = time.monotonic()

            def tick() -> None:
                while not self._moving.wait(1.0):
                    with self._lock:
                        if self._moving.is_set():
                            return
                        note = f"  (compiling the kernels: {time.monotonic() - t0:.0f} s)"
                        sys.stderr.write(self._line(0, 0.0, note))
                        sys.stderr.flush()

            threading.Thread(target=tick, daemon=True).start()

    def update(self, t: float) -> None:
        """Show progress at simulated time t [s] (redrawn only when the percentage changes)."""
        if not self.enabled:
            return
        pct = int(100 * t / self.total)
        if pct == self.last or (pct == 0 and not self._moving.is_set()):
            return  # before the run moves, the compile's note stays
        self.last = pct
        with self._lock:
            wipe = "" if self._moving.is_set() else self._line(0, 0.0, " " * 34)
            self._moving.set()
            sys.stderr.write(wipe + self._line(pct, t))
            sys.stderr.flush()

    def close(self) -> None:
        """End the bar's line."""
        with self._lock:
            self._moving.set()
            if self.enabled:
                sys.stderr.write("\n")


def _cmd_run(args: argparse.Namespace) -> int:
    from .runner import run
    from .scenario import load_scenario, with_overrides

    loaded = load_scenario(args.scenario)
    sc = with_overrides(
        loaded,
        plant=args.plant,
        scaling=False if args.no_scaling else None,
        duration=args.duration,
        seed=args.seed,
        record=False if args.no_record else None,
    )
    out = args.out or default_out_dir(sc)
    check_out_dir(out)
    check_run_input(sc)
    warnings = run_warnings(sc, loaded=loaded)
    for w in warnings:
        sys.stderr.write(f"ssmr-mj: warning: {w}\n")
    interactive = sys.stderr.isatty() and not os.environ.get("CI")
    print(
        f"ssmr-mj: running {sc.name} on the {sc.plant.kind} plant for {sc.duration:g} s -> {out}",
        flush=True,
    )
    cold = _say_if_compiling()
    bar = ProgressBar(sc.duration, enabled=interactive and sc.duration > 5.0)
    bar.start(compiling=cold)
    try:
        result = run(sc, progress=bar.update)
    finally:
        bar.close()
    for w in health_warnings(result.metrics):  # what the run says of its own gains
        sys.stderr.write(f"ssmr-mj: warning: {w}\n")
        warnings.append(w)
    outputs = {"record": sc.recording.enabled, "figures": not args.no_figures}
    try:
        problems = write_run(result, out, warnings=warnings, **outputs)
    except OSError as exc:
        why = exc.strerror or str(exc)
        try:
            rescue = Path(tempfile.mkdtemp(prefix=f"ssmr-mj-{sc.name}-"))
            write_run(result, rescue, warnings=warnings, **outputs)
        except OSError as again:
            sys.stderr.write(
                f"ssmr-mj: error: cannot write {out} ({why}), nor a temporary folder "
                f"({again.strerror or again}); the run's results are lost\n"
            )
            return EXIT_FAILED
        sys.stderr.write(
            f"ssmr-mj: error: cannot write {out} ({why}); what was computed is saved in {rescue}\n"
        )
        return EXIT_FAILED
    print(f"  {headline(result.metrics)}")
    for p in problems:
        sys.stderr.write(f"ssmr-mj: warning: {p}\n")
    if result.diverged:
        sys.stderr.write(f"ssmr-mj: run diverged: {result.reason}\n")
        return EXIT_FAILED
    return EXIT_FAILED if problems else EXIT_OK


def _say_if_compiling() -> bool:
    """Say before it happens that the kernels are about to compile (their cache is cold: after
    an install or an edit of the source); returns whether it is."""
    from ssmr_mj.controllers._jit import cold_cache_notice

    note = cold_cache_notice()
    if note:
        print(f"ssmr-mj: {note}", flush=True)
    return note is not None


def _cmd_show(args: argparse.Namespace) -> int:
    from .scenario import load_scenario
    from .scenario.show import show_toml

    sys.stdout.write(show_toml(load_scenario(args.scenario)))
    return EXIT_OK


# --------------------------------------------------------------------------------------------
# view, plot, list, bench
# --------------------------------------------------------------------------------------------


def _cmd_view(args: argparse.Namespace) -> int:
    from .recording import has_display, resolve_recording, view

    rrd = resolve_recording(args.path)
    if args.web:
        for name in ("web_port", "grpc_port"):
            port = getattr(args, name)
            if not 0 < port < 65536:
                raise SsmrError(f"view: --{name.replace('_', '-')} must be in 1..65535, got {port}")
        return _serve(rrd, args.web_port, args.grpc_port)
    if not has_display():  # exit 2: nothing started, and the command line that works is named
        raise SsmrError(
            "view: no screen here (neither DISPLAY nor WAYLAND_DISPLAY is set); "
            f"serve the recording to a browser instead: ssmr-mj view --web {args.path}"
        )
    rc = view(rrd)
    if rc != 0:
        sys.stderr.write(f"ssmr-mj: the Rerun viewer exited with code {rc}\n")
        return EXIT_FAILED
    return EXIT_OK


def _serve(rrd: Path, web_port: int, grpc_port: int) -> int:
    """Serve ``rrd`` through the web viewer until Ctrl-C (or SIGTERM), then stop the server."""
    from .recording import serve_web, stop_web
    from .sweep.cli import sigterm_as_interrupt

    try:
        proc, url = serve_web(rrd, web_port=web_port, grpc_port=grpc_port)
    except OSError as exc:
        sys.stderr.write(f"ssmr-mj: error: {exc}\n")
        return EXIT_FAILED
    try:
        with sigterm_as_interrupt():
            print(f"ssmr-mj: serving {rrd} at {url}", flush=True)
            print("  open it in a browser on this machine (or forward both ports); Ctrl-C stops it")
            sys.stdout.flush()
            rc = proc.wait()
            sys.stderr.write(f"ssmr-mj: the Rerun web viewer stopped with code {rc}\n")
            return EXIT_FAILED
    except KeyboardInterrupt:
        return EXIT_OK
    finally:
        stop_web(proc)


def _cmd_plot(args: argparse.Namespace) -> int:
    from .plots import compare_plants, paper_figures
    from .runlog import RunLog

    logs = [RunLog.load(Path(r) / "trajectory.npz" if Path(r).is_dir() else r) for r in args.runs]
    if len(logs) > 1:
        _say_if_provenance_differs(args.runs)
    if len(logs) == 1:
        out = args.out or Path(args.runs[0]) / "figures"
    else:
        out = args.out or Path(args.runs[0]) / "figures" / "compare_plants.png"
    try:
        written = paper_figures(logs[0], out) if len(logs) == 1 else [compare_plants(logs, out)]
    except OSError as exc:  # the input was read: the output is what failed
        why = exc.strerror or str(exc)
        where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
        sys.stderr.write(f"ssmr-mj: error: plot: cannot write {out}: {why}{where}\n")
        return EXIT_FAILED
    for p in written:
        print(p)
    return EXIT_OK


def _run_provenance(run: Path) -> dict | None:
    """The ``provenance`` table of the run's metrics.json (beside trajectory.npz); None when
    there is none (a run written before provenance, or no readable metrics.json)."""
    import json

    folder = run if run.is_dir() else run.parent
    try:
        prov = json.loads((folder / "metrics.json").read_text()).get("provenance")
    except (OSError, ValueError, AttributeError):
        return None
    return prov if isinstance(prov, dict) else None


def _say_if_provenance_differs(runs: list[Path]) -> None:
    """One line on stderr when the runs were made by different software or machines (not an
    error: ``ssmr_mj.provenance.differing_keys``)."""
    from .provenance import differing_keys

    keys, missing = differing_keys([_run_provenance(Path(r)) for r in runs])
    parts = []
    if keys:
        parts.append(f"differs in {', '.join(keys)}")
    if missing and missing < len(runs):
        parts.append(f"is missing in {missing} of {len(runs)} runs")
    if parts:
        sys.stderr.write(
            f"ssmr-mj: note: the runs' provenance (metrics.json) {' and '.join(parts)}: "
            "they may not be comparable bit for bit\n"
        )


def _cmd_list(args: argparse.Namespace) -> int:
    from .friction import SCHEDULES
    from .kinds import all_registries
    from .paths import robot_scene, robots
    from .scenario import builtin_names, display_path, load_scenario

    print("scenarios:")
    for name in builtin_names():
        try:
            desc = load_scenario(name).description
        except SsmrError as exc:
            desc = f"(does not load: {exc})"
        print(f"  {name:28s} {desc}")
    print("\nrobots (plant.scene = NAME; your own: docs/robots.md):")
    for robot in robots():
        print(f"  {robot:16s} {display_path(robot_scene(robot))}")
    for registry in (*all_registries(), SCHEDULES):
        print(f"\n{registry.what}s ({registry.key}):")
        for kind in registry:
            print(f"  {kind.name:16s} {kind.origin:10s} {kind.summary}")
    return EXIT_OK


def bench_dir(cwd: Path | None = None, package_root: Path | None = None) -> Path:
    """The ``benchmarks/`` folder of a source checkout: beside the package (an editable install)
    or in the working directory or one of its parents (``pip install .`` run from a checkout).

    Raises:
        SsmrError: no such folder with ``bench_*.py`` scripts.
    """
    root = package_root or Path(__file__).resolve().parent.parent
    here = (cwd or Path.cwd()).resolve()
    for folder in (root, here, *here.parents):
        cand = folder / "benchmarks"
        if cand.is_dir() and any(cand.glob("bench_*.py")):
            return cand
    raise SsmrError(
        "bench: no benchmarks/ folder beside the package or in the working directory; run "
        "`ssmr-mj bench` inside a source checkout of ssmr-mj"
    )


#: What ``ssmr-mj bench`` runs without ``--full``: the scripts of the headline ratios, each with
#: its quick arguments (about a minute in all; the README's Development section has the measured
#: time; the quick figures are noisier than ``--full``'s).
BENCH_QUICK: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("bench_closed_loop.py", ("--quick",)),
    ("bench_sweep.py", ("--quick",)),
    ("bench_run_outputs.py", ("--quick",)),
)


def _cmd_bench(args: argparse.Namespace) -> int:
    import runpy
    import time

    bench = bench_dir()
    if args.full:
        plan = [(p, ()) for p in sorted(bench.glob("bench_*.py"))]
    else:
        plan = [(bench / name, extra) for name, extra in BENCH_QUICK if (bench / name).is_file()]
        rest = sorted({p.name for p in bench.glob("bench_*.py")} - {n for n, _ in BENCH_QUICK})
        print(f"ssmr-mj bench: the headline ratios, quick; --full for all ({', '.join(rest)} too)")
    argv, path = sys.argv, list(sys.path)
    old = sys.modules.pop("_targets", None)  # this run's verdicts only (the scripts import it)
    t0 = time.perf_counter()
    failed = []
    for script, extra in plan:
        print(f"== {script.name} {' '.join(extra)}".rstrip(), flush=True)
        # each script parses its own command line, not ours, and finds its helpers beside it
        sys.argv = [str(script), *extra]
        sys.path.insert(0, str(bench))
        try:
            runpy.run_path(str(script), run_name="__main__")
        except SystemExit as exc:  # a script's own exit ends that script, not the bench
            if exc.code not in (0, None):
                failed.append(f"{script.name} (exit {exc.code})")
        finally:
            sys.argv, sys.path[:] = argv, path
    verdicts = getattr(sys.modules.get("_targets"), "VERDICTS", [])
    if old is not None:
        sys.modules["_targets"] = old
    missed = [v for v in verdicts if not v[3]]
    print(f"== {len(verdicts)} targets: {len(verdicts) - len(missed)} ok, {len(missed)} MISSED "
          f"({time.perf_counter() - t0:.0f} s)")  # fmt: skip
    for name, value, want, _ in missed:
        print(f"   MISSED: {name} = {value:.3g}, target {want}")
    if failed:
        sys.stderr.write(f"ssmr-mj: bench: failed: {', '.join(failed)}\n")
        return EXIT_FAILED
    return EXIT_OK


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .sweep.cli import command

    return command(args)


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from .calibrate.cli import command

    return command(args)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``ssmr-mj`` console script; returns the exit code."""
    args = _parser().parse_args(argv)
    handler = {
        "run": _cmd_run,
        "show": _cmd_show,
        "view": _cmd_view,
        "plot": _cmd_plot,
        "list": _cmd_list,
        "bench": _cmd_bench,
        "sweep": _cmd_sweep,
        "calibrate": _cmd_calibrate,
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

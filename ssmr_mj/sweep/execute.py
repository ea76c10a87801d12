"""Batches of runs, and the executors that run them: here, or one Dask task per batch.

A batch is runs that share what ``engine.batch_key`` names, at most as many as fit in memory.
``run_batch_task`` is what runs a batch (in this process or on a Dask worker) and returns one
``RunRecord`` per run: the metrics, the few columns the sweep derives from the log, the robot's
path (decimated) for the recording, and the full log only when asked (``--record all``).

Executors yield ``(batch, records)`` as batches finish, in the order they finish:

- ``LocalExecutor``: the batch engine in this process, on all cores (``nthread=0``);
- ``DaskExecutor``: ``--dask tcp://HOST:PORT`` connects to a running scheduler (unreachable: a
  ``SweepError`` within ``CONNECT_TIMEOUT_S``); ``--dask local:N`` starts a
  ``distributed.LocalCluster`` of N worker processes on 127.0.0.1. Every batch is one task; a task
  whose worker dies is rescheduled by the scheduler on another worker (Dask's own retry of lost
  tasks, ``distributed.scheduler.allowed-failures``), so no finished result is lost and none is
  delivered twice.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import logging
import math
import os
import re
import socket
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import runlog
from ..custom import CustomReference
from ..errors import SsmrError
from ..runlog import RunLog
from ..scenario import Scenario, resolve_scene
from . import engine
from .plan import Run
from .spec import SweepError

__all__ = [
    "CONNECT_TIMEOUT_S",
    "MAX_AUTO_BATCH",
    "PATH_RATE_HZ",
    "Batch",
    "BatchLost",
    "DaskExecutor",
    "LocalExecutor",
    "RunRecord",
    "check_address",
    "check_shippable",
    "make_batches",
    "open_executor",
    "run_batch_task",
]

#: Seconds to reach a Dask scheduler before ``--dask ADDRESS`` is refused (exit 2 within 10 s).
CONNECT_TIMEOUT_S = 6.0
#: Most robots in an automatically sized batch (``--batch-size`` may ask for more).
MAX_AUTO_BATCH = 64
#: Rate of the robots' paths kept for the sweep's recording [Hz].
PATH_RATE_HZ = 20.0


@dataclass(frozen=True)
class Batch:
    """Runs run together: they share ``engine.batch_key``.

    Attributes:
        number: the batch's position in this invocation's plan (0, 1, ...).
        runs: the runs, in index order.
    """

    number: int
    runs: tuple[Run, ...]

    @property
    def scenarios(self) -> list[Scenario]:
        return [r.scenario for r in self.runs]

    @property
    def run_ids(self) -> list[str]:
        return [r.run_id for r in self.runs]


@dataclass
class RunRecord:
    """What a run sends back.

    Attributes:
        run_id: the run.
        metrics: its ``metrics.json`` dict.
        derived: columns the sweep derives from the log (``DERIVED``).
        path: (k, 3) samples (t [s], X [m], Y [m]) of the world-frame path at ``PATH_RATE_HZ``.
        log: the full log (``--record all`` only), else None.
    """

    run_id: str
    metrics: dict[str, Any]
    derived: dict[str, float | None]
    path: np.ndarray
    log: RunLog | None = field(default=None, repr=False)


#: Columns derived from each run's log, name -> meaning (documented in sweeps/README.md).
DERIVED: dict[str, str] = {
    "mu_low": "lowest friction coefficient the run's schedules and patches can give a wheel [-] "
    "(the MJCF's mu where none is given): the mu of the corrected (13)",
    "icr_margin": "min(p_ix_min - icr_low, icr_high - p_ix_max) [m]: < 0 once the ICR left the "
    "wheelbase (turning samples, |omega| >= metrics.ICR_OMEGA_MIN)",
    "err_pos_max_steady": "max |(X - X_r, Y - Y_r)| over the steady window [m]",
}


@functools.lru_cache(maxsize=8)
def _model_mu(scene: str) -> float:
    """The MJCF's wheel friction coefficient [-] (the runner's mu when no schedule is given)."""
    from ..model import load_model, model_mu

    return model_mu(load_model(scene))


def mu_low(sc: Scenario) -> float:
    """The lowest mu any wheel of ``sc`` can have: its friction model's lower bound [-]."""
    mu_model = _model_mu(str(resolve_scene(sc)))
    terrain = sc.terrain_model(mu_model)
    return float(terrain.bounds[0]) if terrain is not None else mu_model


def derive(sc: Scenario, metrics: dict[str, Any], log: RunLog) -> dict[str, float | None]:
    """The ``DERIVED`` columns of one run."""
    lo, hi = metrics.get("p_ix_min"), metrics.get("p_ix_max")
    margin = None
    if lo is not None and hi is not None:
        margin = float(min(lo - metrics["icr_low"], metrics["icr_high"] - hi))
    t = log["t"]
    steady = t >= float(metrics.get("steady_from_s") or 0.0)
    err = log["err"][steady]
    pos = np.hypot(err[:, 1], err[:, 2]) if len(err) else np.zeros(0)
    pos = pos[np.isfinite(pos)]
    return {
        "mu_low": mu_low(sc),
        "icr_margin": margin,
        "err_pos_max_steady": float(np.max(pos)) if pos.size else None,
    }


def _path(log: RunLog) -> np.ndarray:
    t = log["t"]
    if not len(t):
        return np.zeros((0, 3))
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    step = max(1, round(1.0 / (PATH_RATE_HZ * dt)))
    idx = np.arange(0, len(t), step)
    if idx[-1] != len(t) - 1:
        idx = np.append(idx, len(t) - 1)
    return np.column_stack([t[idx], log["q"][idx, 1], log["q"][idx, 2]])


def run_batch_task(
    scenarios: Sequence[Scenario], run_ids: Sequence[str], keep_logs: bool, nthread: int = 0
) -> list[RunRecord]:
    """Run one batch on the batch engine and return one record per run (in order).

    Module-level, so that Dask ships it to the workers by reference.
    """
    try:
        results = engine.run_batch(list(scenarios), nthread=nthread)
    except SsmrError as exc:  # refused at build time: name the runs (exit 2)
        ids = f"{run_ids[0]}" if len(run_ids) == 1 else f"{run_ids[0]} .. {run_ids[-1]}"
        raise SweepError(f"the engine refused the batch of runs {ids}: {exc}") from None
    out = []
    for rid, sc, res in zip(run_ids, scenarios, results, strict=True):
        out.append(
            RunRecord(
                rid,
                dict(res.metrics),
                derive(sc, res.metrics, res.log),
                _path(res.log),
                res.log if keep_logs else None,
            )
        )
    return out


def check_shippable(sc: Scenario, run_id: str) -> None:
    """Refuse a run whose custom component cannot reach a Dask worker: its code is shipped with
    the scenario (``ssmr_mj.custom.ComponentCode``, read when it was loaded), so a component
    without Python source (an extension module) cannot be.

    Raises:
        SweepError: naming the run and the component.
    """
    sections = []
    if sc.controller.is_custom:
        sections.append(("controller.custom", sc.controller.custom))
    if sc.torque_layer.is_custom and sc.plant.kind == "mujoco":
        sections.append(("torque_layer.custom", sc.torque_layer.custom))
    if isinstance(sc.reference, CustomReference):
        sections.append(("reference", sc.reference))
    for key, section in sections:
        if section.code is None:
            raise SweepError(
                f"run {run_id}: {key}.factory = {section.factory!r} cannot be shipped to the "
                "Dask workers (no Python source to send); use a .py file or run the sweep "
                "without --dask"
            )


def make_batches(
    runs: Sequence[Run], *, batch_size: int | None, workers: int, memory: int
) -> tuple[list[Batch], list[str]]:
    """Group runs by ``engine.batch_key`` (plan order kept) and cut each group into batches.

    Args:
        runs: the runs still to do.
        batch_size: robots per batch asked for (None: automatic, ``MAX_AUTO_BATCH`` at most, and
            small enough that every worker gets at least two batches).
        workers: executors that run batches at once.
        memory: bytes one batch may use on the smallest worker.

    Returns:
        The batches, and notes (one line each) on sizes lowered to fit in memory.
    """
    groups: dict[tuple[Any, ...], list[Run]] = {}
    for r in runs:
        groups.setdefault(engine.batch_key(r.scenario), []).append(r)
    batches: list[Batch] = []
    notes: list[str] = []
    for group in groups.values():
        fit = engine.max_batch_for_memory([r.scenario for r in group], memory)
        if batch_size is None:
            size = min(MAX_AUTO_BATCH, fit, max(1, math.ceil(len(group) / (2 * max(workers, 1)))))
            if workers == 1:
                size = min(MAX_AUTO_BATCH, fit)
        else:
            size = batch_size
            if size > fit:
                notes.append(
                    f"--batch-size {batch_size} lowered to {fit}: a batch of {batch_size} "
                    f"{group[0].scenario.duration:g} s runs would not fit in memory"
                )
                size = fit
        for k in range(0, len(group), size):
            batches.append(Batch(len(batches), tuple(group[k : k + size])))
    return batches, notes


class BatchLost(Exception):
    """A batch's result could not be had (its task failed on the cluster, it killed its workers,
    the scheduler went away); what finished before it is stored, and a resume runs the rest."""


class LocalExecutor:
    """Batches run one after the other in this process, each on all cores."""

    workers = 1
    description = "local"

    def memory(self) -> int:
        return runlog.available_memory()

    def run(self, batches: Sequence[Batch], keep_logs: bool) -> Iterator[tuple[Batch, list]]:
        for b in batches:
            yield b, run_batch_task(b.scenarios, b.run_ids, keep_logs, 0)

    def close(self) -> None:
        pass


def _import_distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise SweepError(
            "--dask needs Dask distributed, which is not installed: pip install 'ssmr-mj[dask]'"
        ) from None
    return distributed


#: A scheduler's address: ``[SCHEME://]HOST:PORT`` (no scheme is tcp, as Dask takes it).
_ADDRESS = re.compile(r"(?:([a-z]+)://)?(?:\[([^\]/\s]+)\]|([^\[\]/:\s]+)):(\d+)/?")
#: Dask's transports whose addresses are ``HOST:PORT``; ``inproc://`` (a scheduler in this
#: process, ``LocalCluster(processes=False)``) names its own.
_SCHEMES = ("tcp", "tls", "ucx", "ws", "wss")


def _host_port(address: str) -> tuple[str, str, int] | None:
    """``(scheme, host, port)`` of a scheduler address (None for ``inproc://...``), or a
    one-line ``SweepError`` saying what an address is. Checked here, before Dask: a
    ``distributed.Client`` that fails to start on a malformed address leaves an object whose
    clean-up waits 12 s and prints a traceback at exit."""
    a = address.strip()
    if a.startswith("inproc://") and len(a) > len("inproc://"):
        return None
    m = _ADDRESS.fullmatch(a)
    if m is None or (m.group(1) or "tcp") not in _SCHEMES or not 0 < int(m.group(4)) < 65536:
        raise SweepError(
            f"--dask {address}: not a scheduler address; give tcp://HOST:PORT of a running "
            "scheduler (PORT in 1..65535), or local:N to start N worker processes here"
        )
    return m.group(1) or "tcp", m.group(2) or m.group(3), int(m.group(4))


def check_address(address: str) -> None:
    """Refuse a ``--dask`` value that is neither ``local:N`` (N >= 1) nor a scheduler address
    (``_host_port``), with one line, before Dask is imported or anything is planned.

    Raises:
        SweepError: naming the value and the forms it may take.
    """
    if address.startswith("local:"):
        n_text = address.split(":", 1)[1]
        if not n_text.isdigit() or int(n_text) < 1:
            raise SweepError(f"--dask {address}: local:N needs N >= 1 worker processes")
        return
    _host_port(address)


def _probe(address: str, timeout: float) -> None:
    """Refuse a tcp ``HOST:PORT`` nobody listens on (refused, unknown host) with one line."""
    parsed = _host_port(address)
    if parsed is None or parsed[0] != "tcp":
        return  # another transport: distributed.Client says what it thinks of it
    _, host, port = parsed
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as exc:
        reason = exc.strerror or str(exc) or type(exc).__name__
        raise SweepError(f"--dask {address}: cannot reach the scheduler ({reason})") from None


def _identify(address: str, timeout: float) -> None:
    """Refuse an address that accepts connections but is not a Dask scheduler, within
    ``timeout`` [s]: a port that never answers (another server, a firewall that holds the
    connection), a peer that does not speak Dask's protocol, or a Dask worker or nanny.

    ``distributed.Client(address, timeout=...)`` does not bound its handshake: against a port
    that accepts and stays silent it waits for minutes. Here Dask's own comm asks the peer for its
    ``identity`` under one deadline, in a thread of its own (so a caller's running event loop, a
    notebook's say, is left alone).
    """
    if _host_port(address) is None:
        return  # inproc://: a scheduler of this process, nothing to wait for
    from distributed.comm import connect

    async def ask() -> Any:
        comm = await connect(address, timeout=timeout)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    def bounded() -> Any:
        return asyncio.run(asyncio.wait_for(ask(), timeout))

    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="ssmr-dask-identify")
    try:
        reply = pool.submit(bounded).result(timeout + 5.0)
    except TimeoutError:  # asyncio's and concurrent.futures' are this one (Python >= 3.11)
        raise SweepError(
            f"--dask {address}: something listens there but did not answer as a Dask scheduler "
            f"within {timeout:g} s (is it a scheduler's address?)"
        ) from None
    except Exception as exc:  # a peer that speaks something else, or hangs up
        # (what Dask makes of another protocol's bytes is noise: a MemoryError for a frame
        # length read from an HTTP reply; the type is enough)
        raise SweepError(
            f"--dask {address}: the peer does not speak Dask's protocol "
            f"({type(exc).__name__}); is it a scheduler's address?"
        ) from None
    finally:
        pool.shutdown(wait=False)
    kind = reply.get("type") if isinstance(reply, dict) else None
    if kind != "Scheduler":
        raise SweepError(
            f"--dask {address}: it answers as a Dask {kind or 'peer of unknown type'}, not a "
            "scheduler; give the scheduler's address (the one dask-scheduler prints)"
        )


class DaskExecutor:
    """One Dask task per batch, on a running scheduler or on a LocalCluster started here.

    Args:
        address: ``tcp://HOST:PORT`` (or ``HOST:PORT``, or another of Dask's transports) of a
            running scheduler, or ``local:N`` to start N worker processes (one thread each) on
            127.0.0.1; anything else is refused with one line before Dask is asked.
        connect_timeout: seconds to reach the scheduler [s].
    """

    def __init__(self, address: str, connect_timeout: float = CONNECT_TIMEOUT_S) -> None:
        check_address(address)
        distributed = _import_distributed()
        self.cluster: Any = None
        self.description = f"dask {address}"
        for name in ("distributed", "tornado", "asyncio"):
            logging.getLogger(name).setLevel(logging.CRITICAL)  # one line of ours, not theirs
        if address.startswith("local:"):
            n_text = address.split(":", 1)[1]
            self.cluster = distributed.LocalCluster(
                n_workers=int(n_text),
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=":0",  # a free port: never clash with another cluster
                silence_logs=logging.CRITICAL,
            )
            self.client = distributed.Client(self.cluster, set_as_default=False)
        else:
            _probe(address, connect_timeout)  # a refused port fails at once, not after the timeout
            _identify(address, connect_timeout)  # a silent port or not a scheduler: bounded
            try:
                self.client = distributed.Client(
                    address, timeout=connect_timeout, set_as_default=False
                )
            except Exception as exc:  # timeout, refused, or something that is not a scheduler
                msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
                raise SweepError(
                    f"--dask {address}: cannot reach the scheduler within {connect_timeout:g} s "
                    f"({type(exc).__name__}: {msg})"
                ) from None
        info = self.client.scheduler_info(n_workers=-1)
        workers = list(info.get("workers", {}).values())
        self.workers = max(1, len(workers))
        self.nthreads = min((int(w.get("nthreads", 1)) for w in workers), default=1)
        limits = [int(w.get("memory_limit") or 0) for w in workers]
        self._memory = min((m for m in limits if m > 0), default=runlog.available_memory())

    def memory(self) -> int:
        return self._memory

    def run(self, batches: Sequence[Batch], keep_logs: bool) -> Iterator[tuple[Batch, list]]:
        distributed = _import_distributed()
        for b in batches:  # before anything is submitted
            for r in b.runs:
                check_shippable(r.scenario, r.run_id)
        futures = {}
        for b in batches:
            f = self.client.submit(
                run_batch_task,
                b.scenarios,
                b.run_ids,
                keep_logs,
                self.nthreads,
                pure=False,
                key=f"ssmr-sweep-batch-{b.number}-{os.getpid()}-{id(b):x}",
            )
            futures[f] = b
        try:
            for f in distributed.as_completed(list(futures), loop=self.client.loop):
                b = futures.pop(f)
                try:
                    records = f.result()
                except SsmrError:
                    raise  # the engine refused the batch: bad input, exit 2
                except Exception as exc:  # lost: KilledWorker, a failed task, a lost scheduler
                    ids = f"{b.run_ids[0]} .. {b.run_ids[-1]}"
                    msg = str(exc).splitlines()[0] if str(exc) else ""
                    raise BatchLost(
                        f"the batch of runs {ids} was lost on the cluster: "
                        f"{type(exc).__name__}: {msg}"
                    ) from None
                yield b, records
                f.release()
        finally:
            for f in futures:
                f.cancel()

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.client.close(timeout=5)
        if self.cluster is not None:
            with contextlib.suppress(Exception):
                self.cluster.close(timeout=10)


def open_executor(dask: str | None) -> LocalExecutor | DaskExecutor:
    """The executor of ``--dask`` (None: local)."""
    return LocalExecutor() if dask is None else DaskExecutor(dask)

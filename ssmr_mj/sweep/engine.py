"""The sweep's one door to the batch engine: ``run_batch``, what a batch must share, its memory.

``ssmr_mj.runner.run_batch(scenarios, *, progress=None, nthread=0) -> list[RunResult]`` runs N
scenarios as one batch; the robots of a batch must share the scene, the plant kind, the law kind,
the torque-layer kind, the rates and the duration (``batch_key``), and a batch whose log does not
fit in memory is refused before it starts (``ssmr_mj.runlog.check_memory``). The sweep sizes its
batches with ``max_batch_for_memory`` so that none is refused.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from .. import runlog, runner
from ..scenario import Scenario, resolve_scene

__all__ = ["batch_key", "log_samples", "max_batch_for_memory", "run_batch"]

run_batch = runner.run_batch


def batch_key(sc: Scenario) -> tuple[Any, ...]:
    """What the robots of one batch must share: scene, plant, law, torque layer, rates, duration."""
    return (
        str(resolve_scene(sc).resolve()),
        sc.plant.kind,
        sc.controller.kind,
        sc.torque_layer.kind,
        sc.rates.control_dt,
        sc.rates.log_dt,
        sc.duration,
    )


def log_samples(sc: Scenario) -> int:
    """Samples of one robot's log: the duration over the log period, plus one."""
    return math.floor(sc.duration / sc.rates.log_dt + 1e-9) + 1


def _bytes_per_robot(n_samples: int, n_bodies: int) -> int:
    return int(runlog.BatchLog.nbytes(1, n_samples, n_bodies))


def n_bodies(sc: Scenario) -> int:
    """Bodies whose 3D poses the log holds: the model's bodies on MuJoCo, none on the paper's."""
    if sc.plant.kind != "mujoco":
        return 0
    from ..model import load_model

    return int(load_model(resolve_scene(sc)).nbody) - 1  # all but the world body: an upper bound


def max_batch_for_memory(
    scenarios: Sequence[Scenario], memory: int | None = None, fraction: float = 0.5
) -> int:
    """The most robots of these scenarios one batch may hold so that its log takes at most
    ``fraction`` of ``memory`` [bytes] (default: the memory available now); at least 1.

    Half, not the engine's refusal threshold (``runlog.MEMORY_FRACTION``): the results of a batch
    are copied out of its log while the log is still held.
    """
    if not scenarios:
        return 1
    sc = max(scenarios, key=log_samples)
    per = _bytes_per_robot(log_samples(sc), n_bodies(sc))
    mem = runlog.available_memory() if memory is None else int(memory)
    return max(1, int(fraction * mem) // max(per, 1))

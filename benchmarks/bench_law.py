"""Cost of one kinematic-law tick: compute + scale_factor + advance [us per call].

Run: ``python benchmarks/bench_law.py [--n N]``. The loop is the runner's: the law runs on the
paper's figure-eight from q(0) = (0, 1, -1) on an exact unicycle arc, with scaling on; the pose
update itself is not timed. Target: <= 20 us per tick. A calibration figure (a fixed pure-Python
float loop) is printed too, so that a figure from a loaded machine can be judged.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from controllers.kanayama import KanayamaController
from controllers.references import FigureEight
from controllers.scaling import VelocityLimits, scale_factor
from controllers.transverse import TransverseController


def calibration_ns(n: int = 200_000) -> float:
    """ns per iteration of a fixed 10-flop pure-Python loop (a machine-speed yardstick)."""
    x, y, acc = 1.000001, 0.999999, 0.0
    t0 = time.perf_counter()
    for _ in range(n):
        acc = acc * y + x * y - acc * x + y * 0.5 - x * 0.25
    return (time.perf_counter() - t0) / n * 1e9


def bench(law, n: int, dt: float = 0.01) -> dict[str, float]:
    """Mean us per call of each part over n ticks of the closed loop (from the law's reset)."""
    law.reset()
    ref = FigureEight()
    lim = VelocityLimits(v_max=0.9, omega_max=4.0, wheel_speed_max=15.0, a_max=2.0, c=0.125,
                         r=0.0625)  # fmt: skip
    q = np.array([0.0, 1.0, -1.0])
    tau = 0.0
    samples = [ref.sample(k * dt) for k in range(n)]  # reference cost not counted here
    t_c = t_s = t_a = 0.0
    pc = time.perf_counter
    for k in range(n):
        r = samples[k]
        t0 = pc()
        cmd = law.compute(q, r)
        t1 = pc()
        s = scale_factor(cmd.omega, cmd.v_x, lim)
        t2 = pc()
        law.advance(s * dt)
        t3 = pc()
        t_c += t1 - t0
        t_s += t2 - t1
        t_a += t3 - t2
        w, v, th = s * cmd.omega, s * cmd.v_x, float(q[0])
        if abs(w) > 1e-9:
            q = q + np.array(
                [w * dt, v / w * (math.sin(th + w * dt) - math.sin(th)),
                 -v / w * (math.cos(th + w * dt) - math.cos(th))]
            )  # fmt: skip
        else:
            q = q + np.array([0.0, v * dt * math.cos(th), v * dt * math.sin(th)])
        tau += s * dt
    f = 1e6 / n
    return {
        "compute": t_c * f,
        "scale": t_s * f,
        "advance": t_a * f,
        "total": (t_c + t_s + t_a) * f,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20000, help="ticks per law (default 20000)")
    args = ap.parse_args()
    print(f"calibration: {calibration_ns():.0f} ns per 10-flop Python loop iteration")
    for name, law in (("transverse", TransverseController()), ("kanayama", KanayamaController())):
        best = min((bench(law, args.n) for _ in range(3)), key=lambda d: d["total"])
        print(
            f"{name:10s}  compute {best['compute']:6.2f} us  scale_factor {best['scale']:5.2f} us"
            f"  advance {best['advance']:5.2f} us  total {best['total']:6.2f} us per tick"
            f"  (target <= 20 us: {'met' if best['total'] <= 20.0 else 'NOT met'})"
        )


if __name__ == "__main__":
    main()

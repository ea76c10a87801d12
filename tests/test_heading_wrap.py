"""The heading error's wrap with hysteresis (docs/derivation.md, "The heading error's wrap").

- ``heading_branch``: the answer is the wrapped q~_1 or it -+ 2 pi, within pi of the last
  command's q~_1 while |q~_1| <= pi + h, and the wrapped value itself, bit for bit, where no
  branch is kept;
- the law: turned through pi against a fixed reference, q~_1 is continuous up to pi + h and
  jumps by 2 pi there (at pi with h = 0); at a jump z_2, z_3 stay and |z| does not rise for
  h = pi/2 >= |x_d1|;
- the closed loop on MuJoCo from a pose facing away from the path: the plain wrap holds the robot
  wagging on the surface (the negative control), the default hysteresis lets it converge;
- a run whose heading error never crosses +-pi is the run of the plain wrap, bit for bit (the
  paper's figure-eight on its own plant).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ssmr_mj.controllers.errors import ControllerError
from ssmr_mj.controllers.references import Line
from ssmr_mj.controllers.transverse import TransverseController, TransverseParams
from ssmr_mj.controllers.transverse.kernels import heading_branch
from ssmr_mj.friction import Constant
from ssmr_mj.runner import run, run_batch
from ssmr_mj.scenario import (
    FrictionSection,
    InitialSection,
    Scenario,
    load_scenario,
    with_overrides,
)

PI, TWO_PI = math.pi, 2.0 * math.pi
#: a reference held at one sample: theta_r = 0 at the origin, moving along +X at 0.2 m/s
REF = Line(speed=0.2, heading=0.0, start=(0.0, 0.0)).sample(0.0)


def test_the_branch_is_the_wrapped_error_or_one_turn_from_it() -> None:
    rng = np.random.default_rng(3)
    for h in (0.2, 1.0, 0.5 * PI):
        e1 = rng.uniform(-PI, PI, 4000)
        e1[:8] = PI  # the edge of the wrap
        prev = rng.uniform(-PI - h, PI + h, 4000)
        for a, p in zip(e1.tolist(), prev.tolist(), strict=True):
            b = heading_branch(a, p, h)
            assert b in (a, a - TWO_PI, a + TWO_PI)  # the same heading, exactly
            assert abs(b) <= PI + h
            if abs(a - p) <= PI:
                assert b == a  # no branch kept: the plain wrap's bits
            elif abs(b - p) > PI:
                # the other branch would pass pi + h: the wrapped value (the jump)
                assert b == a and abs(a + math.copysign(TWO_PI, p - a)) > PI + h


def _turned_through_pi(h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The law's q~_1 and z while the robot's heading is turned from 2.6 to 3.0 + pi + h rad
    against a fixed reference at theta_r = 0 (compute, then advance: the loop's order)."""
    law = TransverseController(TransverseParams(heading_hysteresis=h))
    ref = REF
    thetas = np.arange(2.6, 3.0 + PI + h, 0.01)
    e1, z = [], []
    for th in thetas:
        cmd = law.compute(np.array([th, 0.3, -0.2]), ref)
        e1.append(cmd.q_tilde[0])
        z.append(cmd.z)
        law.advance(1e-3)
    return thetas, np.array(e1), np.array(z)


@pytest.mark.parametrize("h", [0.0, 1.0, 0.5 * PI])
def test_the_law_keeps_the_branch_up_to_pi_plus_h(h: float) -> None:
    _, e1, z = _turned_through_pi(h)
    steps = np.diff(e1)
    jumps = np.flatnonzero(np.abs(steps) > PI)
    assert len(jumps) == 1  # exactly one wrap on the way
    j = int(jumps[0])
    # continuous up to the jump, the jump where |q~_1| passes pi + h
    assert np.all(np.abs(np.delete(steps, j) - 0.01) < 1e-9)
    assert e1[j] <= PI + h < e1[j] + 0.01 + 1e-12
    assert e1[j + 1] == pytest.approx(e1[j] + 0.01 - TWO_PI, abs=1e-9)
    assert np.all(np.abs(e1) <= PI + h)
    # at the jump z_1 moves by 2 pi and z_2, z_3 do not (R(z_1) is 2 pi-periodic)
    assert z[j + 1, 0] - z[j, 0] == pytest.approx(0.01 - TWO_PI, abs=0.02)
    assert np.allclose(z[j + 1, 1:], z[j, 1:], atol=0.02)


def test_a_jump_does_not_raise_z_when_h_bounds_x_d1() -> None:
    """From q~_1 = pi + h to -(pi - h), |z|^2 changes by 4 pi (x_d1 - h): with h = pi/2 >=
    |x_d1| (32) it never rises. Both branches evaluated at one pose and one oscillator state."""
    h = 0.5 * PI
    for xi in ((-1.0, 0.0), (0.0, 1.0), (0.6, 0.8), (1.0, 0.0)):
        p = TransverseParams(heading_hysteresis=h, xi0=xi)
        ref = REF
        pose = np.array([PI + h - 1e-6, 0.3, -0.2])
        kept, fresh = TransverseController(p), TransverseController(p)
        for th in np.arange(3.0, PI + h, 0.05):  # turned up through pi: the branch above it
            kept.compute(np.array([th, 0.3, -0.2]), ref)
        above = kept.compute(pose, ref)
        wrapped = fresh.compute(pose, ref)  # no branch: the wrapped value
        assert above.q_tilde[0] == pytest.approx(wrapped.q_tilde[0] + TWO_PI, abs=1e-12)
        assert np.allclose(above.z[1:], wrapped.z[1:], atol=1e-12)
        xd1 = above.q_tilde[0] - above.z[0]
        assert abs(xd1) <= 0.5 * PI + 1e-12
        d = float(wrapped.z @ wrapped.z - above.z @ above.z)
        # at q~_1 = pi + h - delta: 4 pi (x_d1 - (q~_1 - pi)), <= 0 as h - delta >= |x_d1|
        assert d == pytest.approx(4 * PI * (xd1 - (above.q_tilde[0] - PI)), abs=1e-9)
        assert d <= 1e-9


@pytest.mark.parametrize("h", [-0.1, PI, math.nan])
def test_a_hysteresis_out_of_range_is_refused(h: float) -> None:
    with pytest.raises(ControllerError, match="heading_hysteresis"):
        TransverseParams(heading_hysteresis=h)


def _facing_away(h: float) -> Scenario:
    """The hard start of the robustness sweep: 1.4 m off, facing away, mu = 1, compensation at
    the command (the layer that tracks the yaw rate tightest), 30 s."""
    base = with_overrides(load_scenario("figure-eight"), duration=30.0, record=False)
    tp = dataclasses.replace(base.controller.transverse, heading_hysteresis=h)
    bs = dataclasses.replace(base.torque_layer.backstepping, coulomb_at_reference=True)
    return dataclasses.replace(
        base,
        controller=dataclasses.replace(base.controller, transverse=tp),
        torque_layer=dataclasses.replace(base.torque_layer, backstepping=bs),
        friction=FrictionSection(all=Constant(1.0), independent=True),
        initial=InitialSection(q=(2.95, -1.35, 0.59)),
        name=f"facing-away-h{h:g}",
    )


def test_the_hysteresis_lets_a_robot_facing_away_converge() -> None:
    plain, kept = run_batch([_facing_away(0.0), _facing_away(0.5 * PI)])
    for r in (plain, kept):
        assert not r.diverged, r.reason
    wraps = {
        name: int(np.sum(np.abs(np.diff(r.log["q_tilde"][:, 0])) > PI))
        for name, r in (("plain", plain), ("kept", kept))
    }
    # the plain wrap: the robot wags on the surface (the negative control)
    assert wraps["plain"] >= 10, wraps
    assert plain.metrics["err_pos_rms_steady"] > 0.3
    # the branch kept: it crosses pi once and turns on; tracking as from an easy start
    assert wraps["kept"] == 0, wraps
    assert np.max(np.abs(kept.log["q_tilde"][:, 0])) <= PI + 0.5 * PI
    assert kept.metrics["err_pos_rms_steady"] < 0.085
    assert kept.metrics["icr_violation_fraction"] == 0.0


def test_a_run_that_never_crosses_pi_is_the_plain_wraps_bit_for_bit() -> None:
    base = with_overrides(load_scenario("figure-eight"), plant="ideal", duration=30.0, record=False)
    tp = dataclasses.replace(base.controller.transverse, heading_hysteresis=0.0)
    plain = run(
        dataclasses.replace(base, controller=dataclasses.replace(base.controller, transverse=tp))
    )
    kept = run(base)
    assert np.max(np.abs(kept.log["q_tilde"][:, 0])) < PI - 1.0  # never near the wrap
    for name in plain.log.signals:
        assert plain.log[name].tobytes() == kept.log[name].tobytes(), name

"""N robots stepped together: each result equals its single run, whatever the batch's shape.

- batch equals single: 8 different scenarios (seeds, friction schedules, terrain, initial poses,
  gains, references, how a_max is chosen: estimate, oracle, fixed) run as one batch per plant
  kind give, for each robot, the trajectory and the metrics of its single run, bit for bit;
- no dependence on the batch's shape: the order of the robots and the MuJoCo batch's thread
  count change nothing;
- isolation: one robot made to diverge stops alone, with its reason and its data up to then;
  the other seven equal their single runs; so does a robot whose friction estimate turns NaN;
- robots that cannot share a batch, and a log that cannot fit in memory, are refused up front.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ssmr_mj import loop as loop_mod
from ssmr_mj.batch import batch_key, log_samples
from ssmr_mj.controllers.references import Circle, Line
from ssmr_mj.controllers.transverse import TransverseParams
from ssmr_mj.errors import InputError
from ssmr_mj.runner import RunResult, build_batch, run, run_batch
from ssmr_mj.scenario import InitialSection, Scenario, load_scenario, with_overrides
from ssmr_mj.sweep import engine

#: metrics that measure the machine or the batch, not the run
TIMING = {"wall_s", "real_time_factor", "compile_s", "batch_size"}

DURATION = {"mujoco": 2.0, "ideal": 4.0, "unicycle": 4.0}


def _eight(plant: str) -> list[Scenario]:
    """Eight scenarios that differ in everything a batch lets differ."""
    d = DURATION[plant]

    def base(name: str, **kw) -> Scenario:
        return with_overrides(load_scenario(name), plant=plant, duration=d, record=False, **kw)

    fe = base("figure-eight")
    tp = fe.controller.transverse
    gains = dataclasses.replace(
        fe.controller, transverse=dataclasses.replace(tp, K=(1.5, 1.2, 0.8), eps=0.1)
    )
    bs = dataclasses.replace(fe.torque_layer.backstepping, k_omega=30.0, filter_bandwidth=120.0)
    return [
        fe,
        base("figure-eight", seed=5),
        base("split-mu"),
        base("varying-mu"),
        base("friction-patch"),
        dataclasses.replace(
            fe,
            initial=InitialSection(q=(1.0, 0.4, -0.3)),
            limits=dataclasses.replace(fe.limits, a_max_from="fixed"),
            name="moved",
        ),
        dataclasses.replace(
            fe,
            controller=gains,
            torque_layer=dataclasses.replace(fe.torque_layer, backstepping=bs),
            name="gains",
        ),
        dataclasses.replace(
            fe,
            reference=Circle(radius=0.8, speed=0.25),
            limits=dataclasses.replace(fe.limits, a_max_from="oracle"),
            name="circle",
        ),
    ]


def _same(a: RunResult, b: RunResult) -> None:
    assert a.log.signals.keys() == b.log.signals.keys()
    for name, arr in a.log.signals.items():
        np.testing.assert_array_equal(arr, b.log.signals[name], err_msg=name)
    ma = {k: v for k, v in a.metrics.items() if k not in TIMING}
    mb = {k: v for k, v in b.metrics.items() if k not in TIMING}
    assert ma == mb
    assert a.reason == b.reason


@pytest.fixture(scope="module", params=["mujoco", "ideal", "unicycle"])
def eight(request: pytest.FixtureRequest) -> tuple[list[Scenario], list[RunResult]]:
    scenarios = _eight(request.param)
    return scenarios, [run(sc) for sc in scenarios]


def test_batch_equals_single_runs(eight) -> None:
    scenarios, singles = eight
    batch = run_batch(scenarios)
    assert len(batch) == len(scenarios)
    for sc, single, together in zip(scenarios, singles, batch, strict=True):
        assert together.scenario is sc
        assert not together.diverged, together.reason
        assert together.metrics["batch_size"] == len(scenarios)
        _same(single, together)
    # the eight really differ (else the test above would prove little): in the path or in the
    # friction they met (the paper's plant is blind to mu while no axle slides)
    prints = {(*r.log["q"][-1].round(9), *r.log["mu"].sum(axis=0).round(9)) for r in batch}
    assert len(prints) == len(scenarios)


def test_results_do_not_depend_on_order_or_threads(eight) -> None:
    scenarios, singles = eight
    order = [5, 2, 7, 0, 3, 6, 1, 4]
    shuffled = run_batch([scenarios[i] for i in order], nthread=1)
    for j, i in enumerate(order):
        _same(singles[i], shuffled[j])


@pytest.mark.parametrize("plant", ["mujoco", "ideal"])
def test_a_diverging_robot_stops_alone(plant: str) -> None:
    scenarios = _eight(plant)
    fast = dataclasses.replace(
        with_overrides(scenarios[0], scaling=False),
        reference=Line(speed=30.0, heading=0.0, start=(1.0, -1.0)),
        initial=InitialSection(q=(0.0, 1.0, -1.0)),
        name="runaway",
    )
    mixed = [*scenarios[:3], fast, *scenarios[4:]]
    results = run_batch(mixed)
    bad = results[3]
    assert bad.diverged and bad.reason is not None
    assert "unstable" in bad.reason
    assert bad.metrics["diverged"] is True
    assert bad.metrics["steps"] < round(fast.duration / bad.metrics["physics_dt_s"])
    # its data is kept up to the stop, the last sample being the offending one
    assert bad.log.n == bad.metrics["samples"] >= 2
    assert np.all(np.isfinite(bad.log["q"]))
    alone = run(fast)
    _same(alone, bad)
    for i in (0, 1, 2, 4, 5, 6, 7):
        _same(run(mixed[i]), results[i])


def test_a_robot_whose_friction_estimate_is_not_finite_stops_alone(monkeypatch) -> None:
    """A measurement the estimate cannot use (here: made NaN at t = 0.5 s by hand, as a broken
    gyro would) stops that robot with its reason and keeps its samples; the others run on."""
    scenarios = _eight("mujoco")
    tick = loop_mod.ClosedLoop.control_tick

    def broken_gyro(self, k):  # type: ignore[no-untyped-def]
        if k == 500 and self.p.n > 1:
            self.p.friction.estimator._rows["bad"][2] = 1.0  # a bad measurement
        tick(self, k)

    monkeypatch.setattr(loop_mod.ClosedLoop, "control_tick", broken_gyro)
    results = run_batch(scenarios)
    bad = results[2]
    assert bad.diverged and "friction estimate mu_hat is not finite" in bad.reason
    assert bad.reason.startswith("stopped at t = 0.500 s")
    assert bad.metrics["steps"] == 500 and bad.log.n == 50  # the samples up to then, kept
    assert np.all(np.isfinite(bad.log["q"])) and np.all(np.isfinite(bad.log["mu_hat"]))
    monkeypatch.setattr(loop_mod.ClosedLoop, "control_tick", tick)
    for i in (0, 1, 3, 4, 5, 6, 7):
        _same(run(scenarios[i]), results[i])


def test_robots_that_cannot_share_a_batch_are_refused() -> None:
    fe = with_overrides(load_scenario("figure-eight"), duration=1.0, record=False)
    with pytest.raises(InputError, match=r"share plant\.kind: robot 1 \(figure-eight\)"):
        build_batch([fe, with_overrides(fe, plant="ideal")])
    with pytest.raises(InputError, match=r"share duration"):
        build_batch([fe, with_overrides(fe, duration=2.0)])
    with pytest.raises(InputError, match="at least one scenario"):
        build_batch([])


def test_what_a_batch_shares_is_one_key_for_the_batch_and_the_sweep() -> None:
    """``batch_key`` is what ``build_batch`` checks and what the sweep groups by: the torque layer
    counts on the MuJoCo plant only (the velocity plants have none)."""
    fe = with_overrides(load_scenario("figure-eight"), duration=1.0, record=False)
    pi = dataclasses.replace(fe, torque_layer=dataclasses.replace(fe.torque_layer, kind="wheel-pi"))
    assert fe.torque_layer.kind != pi.torque_layer.kind
    assert batch_key(fe) != batch_key(pi) and engine.batch_key is batch_key
    with pytest.raises(InputError, match=r"share torque_layer\.kind: robot 1"):
        build_batch([fe, pi])
    ideal, ideal_pi = (with_overrides(s, plant="ideal") for s in (fe, pi))
    assert batch_key(ideal) == batch_key(ideal_pi)
    assert build_batch([ideal, ideal_pi]).n == 2
    assert batch_key(with_overrides(fe, duration=2.0)) != batch_key(fe)


def test_the_sample_count_is_the_logs() -> None:
    """``log_samples`` counts what the loop logs, also for a duration of no whole log periods
    (15.5 physics steps round to 16: samples at steps 0 and 10)."""
    sc = with_overrides(load_scenario("figure-eight"), duration=0.0155, plant="ideal", record=False)
    bp = build_batch([sc])
    assert bp.dt == 0.001 and bp.k_log == 10
    assert bp.n_samples == log_samples(sc.duration, bp.dt, bp.k_log) == 2 == run(sc).log.n
    with pytest.raises(InputError, match="too many physics steps"):
        log_samples(1e308, 1e-3, 10)


def test_a_log_that_does_not_fit_is_refused_before_the_run() -> None:
    fe = with_overrides(load_scenario("figure-eight"), duration=1e9, record=False)
    with pytest.raises(InputError, match=r"the log would need [\d.e+]+ GiB .*available"):
        run(fe)
    huge = with_overrides(fe, duration=1e300)
    with pytest.raises(InputError, match="GiB"):
        run(huge)


def test_scaling_may_differ_within_a_batch() -> None:
    fe = with_overrides(load_scenario("figure-eight"), duration=2.0, record=False, plant="ideal")
    off = with_overrides(fe, scaling=False)
    on_alone, off_alone = run(fe), run(off)
    on_b, off_b = run_batch([fe, off])
    _same(on_alone, on_b)
    _same(off_alone, off_b)
    assert on_b.metrics["s_min"] < 1.0 and off_b.metrics["s_min"] == 1.0


def test_gains_differ_per_robot_in_a_batch() -> None:
    fe = with_overrides(load_scenario("figure-eight"), duration=2.0, record=False, plant="ideal")
    stiff = dataclasses.replace(
        fe,
        controller=dataclasses.replace(
            fe.controller, transverse=TransverseParams(K=(3.0, 3.0, 3.0))
        ),
    )
    a, b = run_batch([fe, stiff])
    assert not np.array_equal(a.log["eta_cmd"], b.log["eta_cmd"])
    _same(run(stiff), b)


def test_every_logged_signal_has_its_writer():
    """Each signal of ``SIGNALS`` is a field of the loop's record (``SampleLog``) or the plants'
    (``MeasuredLog``): one left out would stay NaN in every log. Only mu has both: the plant
    logs the friction its model holds, the loop the terrain's mu_i(t) over it where one is set."""
    from ssmr_mj.plant_base import BodyLog, MeasuredLog
    from ssmr_mj.runlog import SIGNALS, SampleLog

    loop, plant = set(SampleLog._fields), set(MeasuredLog._fields)
    assert loop | plant == set(SIGNALS)
    assert loop & plant == {"mu"}
    assert not set(BodyLog._fields) & set(SIGNALS)

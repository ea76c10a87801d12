"""Friction schedules and terrain: bounds, reproducibility, smoothness, switching, patches."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from ssmr_mj.errors import InputError, ScenarioError
from ssmr_mj.friction import (
    Constant,
    Patch,
    Sinusoid,
    SmoothRandom,
    Steps,
    Terrain,
    TerrainBatch,
    WheelFriction,
    wheel_points,
)
from ssmr_mj.plant_base import WHEELS, Geometry
from ssmr_mj.scenario import FrictionSection, Scenario, from_dict

LO, HI = 0.4, 1.0  # the paper's range 0.4 < mu_i < 1


# ------------------------------------------------------------------------------ SmoothRandom


@pytest.mark.parametrize("seed", [0, 1, 12345])
def test_random_strictly_within_bounds_at_every_sample(seed: int) -> None:
    s = SmoothRandom(LO, HI, seed=seed, correlation_time=0.5)
    t = np.arange(0.0, 2000.0, 2e-3)  # 10^6 samples, 4000 correlation times
    mu = s.evaluate(t)
    blo, bhi = s.bounds
    assert LO < blo and bhi < HI
    assert np.all(mu > LO) and np.all(mu < HI)
    assert np.all(mu >= blo) and np.all(mu <= bhi)
    # and it actually explores the interval (not a constant in disguise)
    assert mu.min() < LO + 0.2 * (HI - LO) and mu.max() > HI - 0.2 * (HI - LO)
    assert abs(mu.mean() - 0.5 * (LO + HI)) < 0.1 * (HI - LO)


def test_random_bit_identical_by_seed_and_scalar_equals_vector() -> None:
    t = np.linspace(0.0, 50.0, 5001)
    a = SmoothRandom(LO, HI, seed=7, correlation_time=2.0).evaluate(t)
    b = SmoothRandom(LO, HI, seed=7, correlation_time=2.0).evaluate(t)
    assert a.tobytes() == b.tobytes()
    s = SmoothRandom(LO, HI, seed=7, correlation_time=2.0)
    for k in (0, 1, 1234, 5000):
        assert s(float(t[k])) == a[k]  # exact
    c = SmoothRandom(LO, HI, seed=8, correlation_time=2.0).evaluate(t)
    assert np.max(np.abs(a - c)) > 0.1


def test_stream_is_seedsequence_spawn_child() -> None:
    children = np.random.SeedSequence(42).spawn(4)
    for i, child in enumerate(children):
        s = SmoothRandom(LO, HI, seed=42, correlation_time=1.5, stream=i)
        w = np.random.default_rng(child).standard_normal(s.modes) / 1.5
        assert np.array_equal(s.frequencies, w)


def test_wheels_independent_from_one_seed() -> None:
    wf = WheelFriction.uniform(SmoothRandom(LO, HI, seed=3, correlation_time=1.0))
    t = np.arange(0.0, 3000.0, 0.25)
    mu = wf.evaluate(t)
    assert mu.shape == (t.size, 4)
    corr = np.corrcoef(mu.T)
    off = corr[~np.eye(4, dtype=bool)]
    assert np.all(np.abs(off) < 0.3), corr
    assert np.array_equal(wf.mu(12.5), mu[50])
    same = WheelFriction.uniform(SmoothRandom(LO, HI, 3, 1.0), independent=False).evaluate(t)
    assert np.array_equal(same[:, 0], same[:, 3]) and np.array_equal(same[:, 0], mu[:, 0])


def test_random_rate_bounded_and_scales_with_correlation_time() -> None:
    dt = 1e-3
    t = np.arange(0.0, 400.0, dt)
    half = 0.5 * (HI - LO)
    for tc in (0.5, 2.0):
        s = SmoothRandom(LO, HI, seed=11, correlation_time=tc)
        rate = np.diff(s.evaluate(t)) / dt  # finite differences
        assert np.max(np.abs(rate)) <= s.rate_bound * (1 + 1e-6)
        # RMS rate of x is 1/T; the squashing shrinks it by sech^2 <= 1
        rms = float(np.sqrt(np.mean(rate**2)))
        assert 0.2 * half / tc < rms < 1.5 * half / tc, (tc, rms)
    # same seed, scaled correlation time: exactly the time-scaled signal
    s1 = SmoothRandom(LO, HI, seed=11, correlation_time=1.0)
    s3 = SmoothRandom(LO, HI, seed=11, correlation_time=3.0)
    tt = np.linspace(0.0, 30.0, 3001)
    np.testing.assert_allclose(s3.evaluate(3.0 * tt), s1.evaluate(tt), rtol=0, atol=1e-12)


def test_random_autocorrelation_matches_correlation_time() -> None:
    tc = 1.0
    lags = (0.5, 1.0, 2.0)
    t = np.arange(0.0, 2000.0, 0.25)
    acc = np.zeros(len(lags))
    seeds = range(20)
    for seed in seeds:
        s = SmoothRandom(LO, HI, seed=seed, correlation_time=tc)
        x = s.unsquashed(t)
        for j, lag in enumerate(lags):
            acc[j] += np.mean(x * s.unsquashed(t + lag))
    acc /= len(seeds)
    expected = np.exp(-np.square(lags) / (2 * tc**2))
    np.testing.assert_allclose(acc, expected, atol=0.08)


# ------------------------------------------------------------------------------ other kinds


def test_steps_switch_exactly_at_times() -> None:
    times, values = (0.0, 2.5, 7.0), (0.7, 0.4, 1.0)
    s = Steps(times, values)
    for k, (tk, vk) in enumerate(zip(times, values, strict=True)):
        assert s(tk) == vk
        before = math.nextafter(tk, -math.inf)
        assert s(before) == values[max(k - 1, 0)]
    assert s(-100.0) == values[0] and s(1e9) == values[-1]
    t = np.linspace(-1.0, 10.0, 11001)
    mu = s.evaluate(t)
    jumps = t[1:][np.diff(mu) != 0]
    assert len(jumps) == 2
    # each jump falls in the first sample at or after its switch time
    for tj, tk in zip(jumps, times[1:], strict=True):
        assert tj >= tk and tj - tk < 1e-3 + 1e-12


def test_sinusoid_formula_and_bounds() -> None:
    s = Sinusoid(mean=0.7, amplitude=0.25, period=4.0, phase=0.3)
    t = np.linspace(0.0, 20.0, 20001)
    mu = s.evaluate(t)
    np.testing.assert_allclose(mu, 0.7 + 0.25 * np.sin(2 * np.pi * t / 4.0 + 0.3), atol=1e-15)
    assert np.all(mu >= s.bounds[0] - 1e-15) and np.all(mu <= s.bounds[1] + 1e-15)
    np.testing.assert_allclose([mu.min(), mu.max()], s.bounds, atol=1e-6)
    np.testing.assert_allclose(s.evaluate(t + 4.0), mu, atol=1e-12)  # periodic
    assert Constant(0.55).evaluate(t).tolist() == [0.55] * t.size


# ------------------------------------------------------------------------------ terrain


def test_patch_membership_at_edges_and_overlap() -> None:
    p = Patch(0.0, 1.0, -0.5, 0.5, mu=0.3)
    pts = np.array(
        [
            [0.0, 0.0],  # on x_min edge
            [1.0, 0.5],  # corner
            [0.5, -0.5],  # on y_min edge
            [math.nextafter(0.0, -1.0), 0.0],  # just outside x_min
            [0.5, math.nextafter(0.5, 1.0)],  # just outside y_max
            [0.5, 0.0],
        ]
    )
    assert p.contains(pts).tolist() == [True, True, True, False, False, True]
    base = WheelFriction((Constant(0.9), Constant(0.8), Constant(0.7), Constant(0.6)))
    q = Patch(0.4, 2.0, -0.1, 0.1, mu=0.5)  # overlaps p around (0.4..1, -0.1..0.1)
    terr = Terrain(base, (p, q))
    xy = np.array([[0.5, 0.0], [0.2, 0.4], [5.0, 5.0], [1.5, 0.0]])
    assert terr.mu(0.0, xy).tolist() == [0.5, 0.3, 0.7, 0.5]  # later patch wins on overlap
    assert Terrain(base, (q, p)).mu(0.0, xy).tolist() == [0.3, 0.3, 0.7, 0.5]
    assert terr.bounds == (0.3, 0.9)


def test_terrain_off_patch_follows_schedule() -> None:
    base = WheelFriction.uniform(SmoothRandom(LO, HI, seed=5, correlation_time=1.0))
    terr = Terrain(base, (Patch(-1.0, 0.0, -1.0, 1.0, mu=0.45),))
    xy = np.array([[-0.5, 0.0], [0.5, 0.0], [0.5, 0.1], [-0.1, 0.9]])
    for t in (0.0, 1.3, 7.7):
        mu = terr.mu(t, xy)
        ref = base.mu(t)
        assert mu[0] == 0.45 and mu[3] == 0.45
        assert mu[1] == ref[1] and mu[2] == ref[2]


def test_wheel_points_rigid_layout() -> None:
    # a != b on purpose, so the COM is not the wheels' centroid
    g = Geometry(
        a=0.1, b=0.05, c=0.125, r=0.06, m=14.0, I=0.3, g=9.81, tau_max=4, wheel_speed_max=15
    )
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = np.array([rng.uniform(-10, 10), rng.uniform(-3, 3), rng.uniform(-3, 3)])
        p = wheel_points(q, g)
        th = q[0]
        fwd, left = np.array([math.cos(th), math.sin(th)]), np.array([-math.sin(th), math.cos(th)])
        np.testing.assert_allclose(0.5 * (p[0] + p[3]) - 0.5 * (p[1] + p[2]), (g.a + g.b) * fwd)
        np.testing.assert_allclose(0.5 * (p[0] + p[1]) - 0.5 * (p[2] + p[3]), 2 * g.c * left)
        # COM sits a from the front axle, b from the rear one
        np.testing.assert_allclose(0.5 * (p[0] + p[3]), q[1:] + g.a * fwd, atol=1e-12)
        np.testing.assert_allclose(0.5 * (p[1] + p[2]), q[1:] - g.b * fwd, atol=1e-12)
        assert np.cross(np.append(fwd, 0), np.append(p[0] - q[1:], 0))[2] > 0  # FL is left


# ------------------------------------------------------------------------------ tables

# Schedules and patches are read from TOML tables by the scenario's one converter
# (``ssmr_mj.scenario.from_dict``): there is no second reader.

DOC_TOML = """
name = "doc"
[friction]
all = {kind = "random", lo = 0.4, hi = 1.0, correlation_time = 2.0, seed = 0}
fl = {kind = "constant", mu = 0.5}
[[terrain]]
x_min = 0.0
x_max = 1.0
y_min = -0.5
y_max = 0.5
mu = 0.4
"""


def test_tables_build_the_same_objects() -> None:
    sc = from_dict(Scenario, tomllib.loads(DOC_TOML), "doc.toml")
    terr = sc.terrain_model()
    assert terr.base.schedules[0] == Constant(0.5)
    for i in (1, 2, 3):
        assert terr.base.schedules[i] == SmoothRandom(0.4, 1.0, 0, 2.0, stream=i)
    assert terr.patches == (Patch(0.0, 1.0, -0.5, 0.5, 0.4),)
    steps = {"kind": "steps", "times": [0, 1], "values": [0.7, 0.4]}
    assert from_dict(FrictionSection, {"all": steps}).all == Steps((0.0, 1.0), (0.7, 0.4))
    sinus = {"kind": "sinusoid", "mean": 0.7, "amplitude": 0.1, "period": 3}
    assert from_dict(FrictionSection, {"all": sinus}).all == Sinusoid(0.7, 0.1, 3.0, 0.0)
    mus = (1, 2, 3, 4)
    four = {w: {"kind": "constant", "mu": m} for w, m in zip(WHEELS, mus, strict=True)}
    assert from_dict(FrictionSection, four).wheels(0).mu(0.0).tolist() == [1, 2, 3, 4]


RANDOM = {"kind": "random", "lo": 0.4, "hi": 1.0, "correlation_time": 2.0}


def test_a_random_schedule_takes_the_scenario_seed_and_the_wheel_stream() -> None:
    """Without a seed a random schedule is drawn with the scenario's; independent wheels get
    their index as the stream, unless a per-wheel schedule gives its own; shared wheels get 0."""
    indep = from_dict(FrictionSection, {"all": RANDOM}).wheels(7)
    assert indep.schedules == tuple(SmoothRandom(0.4, 1.0, 7, 2.0, stream=i) for i in range(4))
    shared = from_dict(FrictionSection, {"all": RANDOM, "independent": False}).wheels(7)
    assert shared.schedules == (SmoothRandom(0.4, 1.0, 7, 2.0),) * 4
    mu = shared.evaluate(np.linspace(0.0, 10.0, 50))
    assert np.array_equal(mu[:, 0], mu[:, 3])
    per_wheel = {w: RANDOM for w in WHEELS} | {"fr": {**RANDOM, "seed": 3, "stream": 9}}
    got = from_dict(FrictionSection, per_wheel).wheels(7).schedules
    assert got[:3] == tuple(SmoothRandom(0.4, 1.0, 7, 2.0, stream=i) for i in range(3))
    assert got[3] == SmoothRandom(0.4, 1.0, 3, 2.0, stream=9)


@pytest.mark.parametrize(
    ("d", "message"),
    [
        ({"kind": "constant", "mu": 0.7, "mue": 1}, "s: all.mue: unknown key (did you mean 'mu'?)"),
        ({"kind": "constant"}, "s: all.mu: missing required key"),
        (
            {"kind": "friction"},
            "s: all.kind: must be one of 'constant', 'steps', 'sinusoid', 'random', got 'friction'",
        ),
        ({"mu": 0.7}, "s: all.kind: missing required key (one of 'constant', 'steps', "),
        ({"kind": "constant", "mu": "0.7"}, "s: all.mu: expected a number, got a string '0.7'"),
        ({"kind": "constant", "mu": True}, "s: all.mu: expected a number, got a boolean True"),
        ({"kind": "constant", "mu": -0.7}, "s: all.mu: must be > 0, got -0.7"),
        ({"kind": "steps", "times": 1.0, "values": [0.5]}, "s: all.times: expected an array"),
        ({"kind": "steps", "times": [1, 0], "values": [1, 2]}, "s: all.times: must be strictly"),
        ({**RANDOM, "seed": 1.5}, "s: all.seed: expected an integer, got a float 1.5"),
        ({**RANDOM, "lo": 1, "hi": 1}, "s: all.hi: must be > lo = 1.0, got 1.0"),
    ],
)
def test_table_errors_name_the_key(d: dict, message: str) -> None:
    with pytest.raises(ScenarioError) as e:
        from_dict(FrictionSection, {"all": d}, "s")
    assert str(e.value).startswith(message), str(e.value)


CONST1 = {"kind": "constant", "mu": 1}


def test_wheel_and_patch_table_errors() -> None:
    with pytest.raises(ScenarioError, match=r"^f: missing key 'all' or wheel\(s\) rr, fr$"):
        from_dict(FrictionSection, {"fl": CONST1, "rl": CONST1}, "f")
    with pytest.raises(ScenarioError, match=r"^f: front: unknown key$"):
        from_dict(FrictionSection, {"front": {}}, "f")
    with pytest.raises(ScenarioError, match=r"^p: mu: missing required key$"):
        from_dict(Patch, {"x_min": 0, "x_max": 1, "y_min": 0, "y_max": 1}, "p")
    with pytest.raises(ScenarioError, match=r"^p: x_max: must be > x_min = 1.0, got 1.0$"):
        from_dict(Patch, {"x_min": 1, "x_max": 1, "y_min": 0, "y_max": 1, "mu": 0.5}, "p")
    with pytest.raises(InputError, match=r"^all: must be a friction schedule .*, got dict$"):
        FrictionSection(all=CONST1)  # type: ignore[arg-type]


# ------------------------------------------------------------------------------ bad input


@pytest.mark.parametrize(
    ("make", "fragment"),
    [
        (lambda: Constant(float("nan")), "Constant.mu: must be finite"),
        (lambda: Constant(0.0), "Constant.mu: must be > 0"),
        (lambda: Steps((0.0, 1.0, 1.0), (1, 1, 1)), "Steps.times: must be strictly increasing"),
        (lambda: Steps((0.0, 1.0), (1.0,)), "Steps.values: needs one value per time"),
        (lambda: Steps((0.0,), (-1.0,)), "Steps.values[0]: must be > 0"),
        (lambda: Steps((), ()), "Steps.times: needs at least one time"),
        (lambda: Sinusoid(0.7, 0.7, 1.0), "Sinusoid.amplitude: must be < mean"),
        (lambda: Sinusoid(0.7, 0.1, 0.0), "Sinusoid.period: must be > 0"),
        (lambda: Sinusoid(0.7, 0.1, float("inf")), "Sinusoid.period: must be finite"),
        (lambda: SmoothRandom(0.9, 0.4, 0, 1.0), "SmoothRandom.hi: must be > lo"),
        (lambda: SmoothRandom(0.0, 0.4, 0, 1.0), "SmoothRandom.lo: must be > 0"),
        (lambda: SmoothRandom(0.4, 1.0, -1, 1.0), "SmoothRandom.seed"),
        (lambda: SmoothRandom(0.4, 1.0, 0, 0.0), "SmoothRandom.correlation_time"),
        (lambda: Patch(0, 1, 1, 0, 0.5), "Patch.y_max: must be > y_min"),
        (lambda: Patch(0, 1, 0, 1, float("nan")), "Patch.mu: must be finite"),
        (lambda: WheelFriction((Constant(1.0),) * 3), "needs 4 schedules"),
        (lambda: WheelFriction((Constant(1), Constant(1), 0.5, Constant(1))), "schedules[2] (rr)"),
        (lambda: Constant(0.5)(float("nan")), "time t must be finite"),
        (lambda: Terrain(WheelFriction.constant(1.0)).mu(0.0, np.zeros((3, 2))), "shape (4, 2)"),
        (lambda: Terrain(WheelFriction.constant(1.0)).mu(0.0, np.full((4, 2), np.nan)), "finite"),
    ],
)
def test_bad_input_raises_input_error(make, fragment: str) -> None:
    with pytest.raises(InputError) as e:
        make()
    assert fragment in str(e.value)


def test_vectorised_modes_equal_the_per_mode_sum_bit_for_bit() -> None:
    """x(t) = sqrt(2/K) sum_k cos(w_k t + phi_k), summed mode by mode in order (the definition),
    and WheelFriction.mu (the four schedules at once) equal to the four per-wheel calls."""
    t = np.linspace(-3.0, 250.0, 2001)
    for modes in (1, 5, 32):
        s = SmoothRandom(LO, HI, seed=9, correlation_time=1.3, modes=modes)
        acc = np.zeros_like(t)
        for wk, pk in zip(s.frequencies, s.phases, strict=True):
            acc += np.cos(wk * t + pk)
        assert np.array_equal(s.unsquashed(t), math.sqrt(2.0 / modes) * acc)
        wf = WheelFriction.uniform(s)
        for tk in t[::20].tolist():
            four = wf.mu(tk)
            assert four.shape == (4,)
            assert np.array_equal(four, [sch(tk) for sch in wf.schedules])
            assert np.array_equal(four, wf.evaluate(np.array([tk]))[0])
    mixed = WheelFriction(
        (SmoothRandom(LO, HI, 1, 2.0), Constant(0.5), Constant(0.6), Constant(0.7))
    )
    assert mixed.mu(1.0)[1:].tolist() == [0.5, 0.6, 0.7]
    with pytest.raises(InputError, match="finite"):
        WheelFriction.uniform(SmoothRandom(LO, HI, 1, 2.0)).mu(math.nan)


class _Ramp:
    """A schedule of the user's own (not one of the four kinds): mu = 0.5 + 0.01 t, clipped."""

    bounds = (0.5, 0.9)

    def evaluate(self, t):
        return np.clip(0.5 + 0.01 * np.asarray(t, dtype=float), 0.5, 0.9)

    def __call__(self, t: float) -> float:
        return float(self.evaluate(t))


def _terrains() -> list[Terrain | None]:
    """Eight robots: every schedule kind, mixed per wheel, different mode counts and patches."""
    rnd = WheelFriction.uniform(SmoothRandom(LO, HI, seed=3, correlation_time=1.0))
    few = WheelFriction.uniform(SmoothRandom(0.3, 0.9, seed=8, correlation_time=0.5, modes=5))
    mixed = WheelFriction(
        (
            Steps((0.0, 2.0, 5.5), (0.7, 0.4, 0.9)),
            Sinusoid(0.7, 0.2, 3.0, 0.4),
            SmoothRandom(LO, HI, seed=4, correlation_time=2.0, stream=7, modes=11),
            _Ramp(),
        )
    )
    steps = WheelFriction.uniform(Steps((1.0, 3.0), (0.5, 0.8)))
    sins = WheelFriction((Sinusoid(0.6, 0.1, 2.0), Sinusoid(0.7, 0.3, 5.0, 1.0)) * 2)
    p1 = (Patch(-1.0, 0.5, -1.0, 1.0, 0.3),)
    p3 = (
        Patch(0.0, 2.0, -0.5, 0.5, 0.2),
        Patch(0.3, 0.6, -2.0, 2.0, 1.1),
        Patch(-9, 9, 1, 9, 0.45),
    )
    return [
        Terrain(rnd, p3),
        None,
        Terrain(mixed, p1),
        Terrain(few),
        Terrain(WheelFriction.constant(0.55), p3),
        Terrain(steps, p1),
        None,
        Terrain(sins, p3[::-1]),
    ]


def _scalar_mu(terr: Terrain | None, mu_model: float, t: float, xy: np.ndarray) -> np.ndarray:
    """The definition, robot by robot and wheel by wheel: each schedule's own mu(t), then each
    patch in order (the later one wins) over the wheels it contains."""
    if terr is None:
        return np.full(4, mu_model)
    mu = np.array([sch(t) for sch in terr.base.schedules])
    for patch in terr.patches:
        for k in range(4):
            if patch.contains(xy[k]):
                mu[k] = patch.mu
    return mu


def test_terrain_batch_equals_each_robots_scalar_terrain_bit_for_bit() -> None:
    terrains = _terrains()
    mu_model = [0.7, 0.35, 0.7, 0.7, 0.7, 0.7, 0.95, 0.7]
    batch = TerrainBatch(terrains, mu_model)
    rng = np.random.default_rng(11)
    out = np.empty((8, 4))
    on_patch = 0
    for t in np.concatenate([np.linspace(0.0, 30.0, 301), [1.0, 2.0, 3.0, 5.5]]).tolist():
        xy = rng.uniform(-1.0, 2.5, (8, 4, 2))
        xy[:, 0] = [0.3, 0.0]  # on some patches' edges and corners (closed regions)
        xy[:, 1] = [2.0, 0.5]
        batch.mu(t, xy, out)
        for i, terr in enumerate(terrains):
            want = _scalar_mu(terr, mu_model[i], t, xy[i])
            assert out[i].tobytes() == want.tobytes(), (t, i)
            if terr is not None:
                assert out[i].tobytes() == terr.mu(t, xy[i]).tobytes()  # the facade
                on_patch += int(np.sum(out[i] != [s(t) for s in terr.base.schedules]))
        # the batch is one formulation: a robot's values do not depend on the others
        alone = np.empty((1, 4))
        TerrainBatch([terrains[2]], 0.7).mu(t, xy[2:3], alone)
        assert alone.tobytes() == out[2:3].tobytes()
    assert on_patch > 100  # the patches were exercised
    for i, terr in enumerate(terrains):
        want = terr.bounds if terr is not None else (mu_model[i], mu_model[i])
        assert tuple(batch.bounds[i]) == want


def test_terrain_batch_bad_input() -> None:
    terr = Terrain(WheelFriction.constant(0.5))
    batch = TerrainBatch([terr, None], 0.7)
    out = np.empty((2, 4))
    with pytest.raises(InputError, match="time t must be finite"):
        batch.mu(math.nan, np.zeros((2, 4, 2)), out)
    with pytest.raises(InputError, match=r"shape \(2, 4, 2\)"):
        batch.mu(0.0, np.zeros((4, 2)), out)
    with pytest.raises(InputError, match="wheel_xy: must be finite"):
        batch.mu(0.0, np.full((2, 4, 2), np.inf), out)
    with pytest.raises(InputError, match=r"mu_model\[1\]: must be > 0"):
        TerrainBatch([terr, None], [0.7, 0.0])
    with pytest.raises(InputError, match="one value per robot"):
        TerrainBatch([terr, None], [0.7])
    with pytest.raises(InputError, match=r"terrains\[0\]: must be a Terrain or None"):
        TerrainBatch([WheelFriction.constant(0.5)], 0.7)

"""Scenarios: the shipped files say what the paper says, TOML <-> dataclasses round-trips, and
every kind of bad input gives one ScenarioError naming the file and the dotted key."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import pytest

from ssmr_mj.errors import InputError, ScenarioError
from ssmr_mj.friction import Patch, RandomSchedule, wheel_points
from ssmr_mj.paths import default_scene, models_dir, scenarios_dir
from ssmr_mj.plant_base import WHEELS, Geometry
from ssmr_mj.scenario import (
    FixedPoint,
    FrictionSection,
    Scenario,
    builtin_names,
    display_path,
    from_dict,
    load_scenario,
    mu_warnings,
    resolve_scene,
    to_dict,
    to_toml,
    with_overrides,
)

SHIPPED = builtin_names()


def _geometry(a: float = 0.075, b: float = 0.1) -> Geometry:
    """Made-up test geometry (a != b so the load split gamma_i matters); not the robot's."""
    return Geometry(
        a=a, b=b, c=0.125, r=0.0625, m=14.0, I=0.1, g=9.81, tau_max=4.0, wheel_speed_max=15.0
    )


def _write(tmp_path: Path, text: str, name: str = "x.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _error(path: Path) -> str:
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert "\n" not in msg, "messages are one line"
    return msg


# ------------------------------------------------------------------ shipped scenarios


def test_every_scenario_file_is_a_builtin_name():
    files = {p.stem for p in scenarios_dir().glob("*.toml")} | {
        p.stem for p in scenarios_dir().glob("*.py") if "\ndef scenario(" in p.read_text()
    }
    assert {n.replace("-", "_") for n in SHIPPED} == files
    for required in (
        "figure-eight",
        "figure-eight-unicycle",
        "figure-eight-kanayama",
        "split-mu",
        "friction-patch",
        "point-stabilization",
    ):
        assert required in SHIPPED


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_scenario_loads_and_round_trips(name):
    sc = load_scenario(name)
    assert sc.name == name
    assert resolve_scene(sc).is_file()
    assert 0 < sc.steady_from_s < sc.duration
    # dict round trip and TOML-text round trip give the identical scenario
    assert from_dict(Scenario, to_dict(sc), "rt") == sc
    again = from_dict(Scenario, tomllib.loads(to_toml(sc)), "rt")
    assert again == sc
    assert to_toml(again) == to_toml(sc)
    # loading twice is bit-identical, friction signals included
    sc2 = load_scenario(name)
    assert sc2 == sc and hash(sc2) == hash(sc)  # the dataclass hash: every section is typed
    t = np.linspace(0.0, sc.duration, 301)
    m1, m2 = sc.terrain_model(0.7), sc2.terrain_model(0.7)
    if m1 is not None:
        xy = np.zeros((4, 2))
        a = np.array([m1.mu(float(ti), xy) for ti in t])
        b = np.array([m2.mu(float(ti), xy) for ti in t])
        assert np.array_equal(a, b)


def test_figure_eight_is_the_papers_section_iv():
    sc = load_scenario("figure-eight")
    ref = sc.reference
    assert (ref.ax, ref.ay, ref.wx, ref.wy) == (0.7, 0.7, 0.4, 0.2)  # (49)
    assert sc.initial.q == (0.0, 1.0, -1.0)
    p = sc.controller.params
    assert sc.controller.kind == "transverse" and p is sc.controller.transverse
    k = np.asarray(p.K, dtype=float)
    assert np.array_equal(np.diag(k) if k.size == 3 else k.reshape(3, 3), np.eye(3))  # K = I
    got = (p.eps_s, p.rho, p.T, p.zs0, p.eps, p.c11a, p.c11b, p.c22)
    assert got == (0.05, 0.2, 1.5, 1.0, 0.08, 0.75, 6.0, 1.0)
    assert tuple(p.xi0) == (-1.0, 0.0)
    assert sc.duration == 60.0
    assert sc.plant.kind == "mujoco" and resolve_scene(sc) == default_scene()
    assert sc.torque_layer.kind == "backstepping"
    assert sc.limits.scaling is True
    # mu_i(t) strictly inside (0.4, 1) at every sample of the run, different on each wheel
    assert isinstance(sc.friction.all, RandomSchedule) and sc.friction.all.seed is None
    assert (sc.friction.all.lo, sc.friction.all.hi) == (0.4, 1.0)
    terrain = sc.terrain_model()
    t = np.arange(0.0, sc.duration + 1e-9, 0.01)
    mu = terrain.base.evaluate(t)
    assert mu.shape == (len(t), 4)
    assert np.all(mu > 0.4) and np.all(mu < 1.0)
    assert mu.max() - mu.min() > 0.3  # it does vary over the range
    for i in range(4):
        for j in range(i + 1, 4):
            assert not np.array_equal(mu[:, i], mu[:, j])


def test_the_variants_differ_from_figure_eight_only_where_they_say():
    base = to_dict(load_scenario("figure-eight"))
    uni = to_dict(load_scenario("figure-eight-unicycle"))
    assert uni["plant"]["kind"] == "unicycle"
    assert uni["controller"] == base["controller"] and uni["reference"] == base["reference"]
    assert uni["initial"] == base["initial"]
    kan = to_dict(load_scenario("figure-eight-kanayama"))
    assert kan["controller"]["kind"] == "kanayama"
    diff = {k for k in base if base[k] != kan.get(k)}
    assert diff == {"name", "description", "controller"}


def test_split_mu_puts_left_wheels_on_low_friction():
    sc = load_scenario("split-mu")
    terrain = sc.terrain_model()
    geo = _geometry()
    for t in (0.0, 17.3, 59.9):
        mu = terrain.mu(t, wheel_points([0.3, 0.2, -0.1], geo))
        left = geo.wheel_y > 0
        assert np.all(mu[left] == 0.4) and np.all(mu[~left] == 1.0)
    assert [w for w, y in zip(WHEELS, geo.wheel_y, strict=True) if y > 0] == ["fl", "rl"]


def test_friction_patch_lies_across_the_reference_path():
    sc = load_scenario("friction-patch")
    (patch,) = sc.terrain
    ref = sc.reference
    t = np.arange(0.0, sc.duration, 0.01)
    xy = np.stack([ref.ax * np.sin(ref.wx * t), ref.ay * np.cos(ref.wy * t)], axis=-1)  # (49)
    on = patch.contains(xy)
    assert 0.05 < on.mean() < 0.5  # the path goes on and off the patch
    crossings = np.count_nonzero(np.diff(on.astype(int)) == 1)
    assert crossings >= 4
    terrain = sc.terrain_model()
    assert patch.mu < terrain.base.bounds[0]  # it is a low-friction patch


def test_point_stabilization_holds_a_fixed_pose():
    sc = load_scenario("point-stabilization")
    assert isinstance(sc.reference, FixedPoint)
    assert np.linalg.norm(np.subtract(sc.initial.q, sc.reference.q)) > 1.0


def test_python_script_scenario(tmp_path):
    sc = load_scenario("checkerboard")
    assert sc.source == scenarios_dir() / "checkerboard.py"
    assert len(sc.terrain) == 64
    # the tiles tile the board: total area 4 m^2, no overlaps at tile centres
    area = sum((p.x_max - p.x_min) * (p.y_max - p.y_min) for p in sc.terrain)
    assert math.isclose(area, 4.0, rel_tol=1e-12)
    script = _write(tmp_path, "X = 1\n", "noscenario.py")
    assert "defines no function scenario()" in _error(script)
    script = _write(tmp_path, "def scenario():\n    return 3\n", "wrong.py")
    assert "returned int, not a Scenario" in _error(script)
    script = _write(
        tmp_path,
        "from ssmr_mj.scenario import Scenario\ndef scenario():\n"
        "    return Scenario(name='s', duration=-2.0)\n",
        "bad.py",
    )
    msg = _error(script)
    assert msg.startswith(display_path(script)) and "duration" in msg and "-2" in msg


def test_script_that_raises_names_the_type_and_its_line(tmp_path):
    script = _write(
        tmp_path,
        "def helper():\n    raise RuntimeError('boom from my script')\n\n"
        "def scenario():\n    return helper()\n",
        "raises.py",
    )
    # the script's innermost line: where it raised, not where scenario() was called
    assert _error(script) == f"{display_path(script)}:2: RuntimeError: boom from my script"
    script = _write(tmp_path, "import no_such_module_here\ndef scenario():\n    pass\n", "imp.py")
    msg = _error(script)
    assert msg.startswith(f"{display_path(script)}:1: ModuleNotFoundError: ")
    assert "no_such_module_here" in msg
    script = _write(tmp_path, "x = 1\ndef scenario(:\n    pass\n", "syntax.py")
    assert _error(script).startswith(f"{display_path(script)}:2: SyntaxError: ")
    script = _write(tmp_path, "def scenario():\n    return {}['k']\n", "key.py")
    assert _error(script) == f"{display_path(script)}:2: KeyError: 'k'"


@pytest.mark.parametrize("text", ["", "\n\n", "# only a comment\n  # and another\n"])
def test_empty_or_comment_only_file_is_refused_with_a_way_to_start(tmp_path, text):
    p = _write(tmp_path, text, "mine.toml")
    msg = _error(p)
    assert msg.startswith(f"{display_path(p)}: holds no settings")
    assert "ssmr-mj show figure-eight" in msg


def test_a_directory_is_not_a_scenario_file(tmp_path, monkeypatch):
    (tmp_path / "dir.toml").mkdir()
    for d in (tmp_path, tmp_path / "dir.toml"):
        msg = _error(d)
        assert msg.startswith(f"{d}: is a directory, not a scenario file"), msg
    monkeypatch.chdir(tmp_path)
    (tmp_path / "mine").mkdir()
    assert _error("mine").startswith("mine: is a directory, not a scenario file")
    # a built-in name still means the built-in when a folder of that name is here
    (tmp_path / "figure-eight").mkdir()
    assert load_scenario("figure-eight").source == scenarios_dir() / "figure_eight.toml"


# ------------------------------------------------------------------ round trip of non-defaults


def test_round_trip_with_every_optional_set(tmp_path):
    text = """
name = "all-set"
description = "every optional key"
duration = 12
seed = 7
[reference]
kind = "circle"
radius = 0.5
speed = -0.1
center = [0.2, -0.3]
phase = 1
[initial]
q = [0.1, 0.2, 0.3]
eta = [0.0, 0.1, 0]
[plant]
kind = "ideal"
[controller]
kind = "kanayama"
[torque_layer]
kind = "wheel-pi"
[limits]
scaling = false
v_max = 0.5
omega_max = 2
wheel_speed_max = 10
a_max = 1.5
safety = 0.5
[friction]
rl = { kind = "steps", times = [0, 3], values = [0.5, 0.9] }
fl = { kind = "sinusoid", mean = 0.7, amplitude = 0.2, period = 5 }
rr = { kind = "random", lo = 0.4, hi = 1.0, correlation_time = 1.0, seed = 3 }
fr = { kind = "constant", mu = 0.6 }
[[terrain]]
x_min = 0
x_max = 1
y_min = 0
y_max = 1
mu = 0.3
[[terrain]]
x_min = -1
x_max = 0
y_min = -1
y_max = 0
mu = 0.5
[rates]
control_dt = 0.02
log_dt = 0.05
[metrics]
steady_from = 4
[recording]
enabled = false
rate_3d = 10
"""
    sc = load_scenario(_write(tmp_path, text))
    assert isinstance(sc.duration, float) and sc.duration == 12.0  # int accepted as float
    assert sc.initial.eta == (0.0, 0.1, 0.0) and sc.limits.a_max == 1.5
    assert sc.torque_layer.params is sc.torque_layer.wheel_pi
    assert sc.terrain == (Patch(0.0, 1.0, 0.0, 1.0, 0.3), Patch(-1.0, 0.0, -1.0, 0.0, 0.5))
    assert sc.steady_from_s == 4.0
    assert from_dict(Scenario, to_dict(sc), "rt") == sc
    assert from_dict(Scenario, tomllib.loads(to_toml(sc)), "rt") == sc
    # an explicit seed on a random schedule is kept; the scenario seed does not move it
    a = sc.terrain_model().base.evaluate(np.linspace(0, 10, 50))
    b = with_overrides(sc, seed=99).terrain_model().base.evaluate(np.linspace(0, 10, 50))
    assert np.array_equal(a, b)


# ------------------------------------------------------------------ bad input


def test_unknown_top_level_key_names_file_and_suggests(tmp_path):
    p = _write(tmp_path, 'name = "x"\ndurration = 5.0\n')
    msg = _error(p)
    assert msg == f"{display_path(p)}: durration: unknown key (did you mean 'duration'?)"


def test_unknown_nested_key_names_dotted_path(tmp_path):
    p = _write(tmp_path, "[controller.transverse]\neps_ss = 0.1\n")
    msg = _error(p)
    assert msg.startswith(f"{display_path(p)}: controller.transverse.eps_ss: unknown key")
    assert "did you mean 'eps_s'" in msg
    p = _write(tmp_path, "[limits]\nomega_mx = 1.0\n")
    assert "limits.omega_mx: unknown key (did you mean 'omega_max'?)" in _error(p)
    p = _write(tmp_path, "[[terrain]]\nx_min=0\nx_max=1\ny_min=0\ny_max=1\nmuu=0.2\n")
    assert "terrain[0].muu: unknown key (did you mean 'mu'?)" in _error(p)


@pytest.mark.parametrize(
    ("text", "key", "what"),
    [
        ('duration = "long"', "duration", "expected a number, got a string"),
        ("duration = true", "duration", "expected a number, got a boolean"),
        ("seed = 1.5", "seed", "expected an integer"),
        ("seed = true", "seed", "expected an integer"),
        ("[limits]\nscaling = 1", "limits.scaling", "expected a boolean, got an integer"),
        ("[initial]\nq = [0.0, 1.0]", "initial.q", "expected an array of 3 elements, got 2"),
        ('[initial]\nq = [0.0, "a", 1.0]', "initial.q[1]", "expected a number"),
        ("[initial]\nq = 1.0", "initial.q", "expected an array"),
        ("[plant]\nkind = 'mujuco'", "plant.kind", "did you mean 'mujoco'"),
        ("[reference]\nkind = 'figure8'", "reference.kind", "did you mean 'figure-eight'"),
        ("[reference]\nax = 1.0", "reference.kind", "missing required key"),
        ("controller = 3", "controller", "expected a table, got an integer"),
        ("duration = nan", "duration", "must be finite"),
        ("[rates]\ncontrol_dt = inf", "rates.control_dt", "must be finite"),
    ],
)
def test_wrong_type_names_the_key(tmp_path, text, key, what):
    p = _write(tmp_path, text + "\n")
    msg = _error(p)
    assert msg.startswith(f"{display_path(p)}: {key}: "), msg
    assert what in msg


@pytest.mark.parametrize(
    ("text", "key", "value"),
    [
        ("[controller.transverse]\neps_s = -1", "controller.transverse.eps_s", "-1"),
        ("[controller.transverse]\nT = 0", "controller.transverse.T", "0"),
        ("[controller.kanayama]\nky = -2", "controller.kanayama.ky", "-2"),
        ("[torque_layer.wheel_pi]\nkp = -1", "torque_layer.wheel_pi.kp", "-1"),
        ("duration = -5", "duration", "-5"),
        ("seed = -1", "seed", "-1"),
        ("[rates]\ncontrol_dt = 0", "rates.control_dt", "0"),
        ("[limits]\nsafety = 1.5", "limits.safety", "1.5"),
        ("[limits]\nv_max = -0.2", "limits.v_max", "-0.2"),
        ("[torque_layer.backstepping]\nk_v = -3", "torque_layer.backstepping.k_v", "-3"),
        ("[reference]\nkind = 'circle'\nradius = -1", "reference.radius", "-1"),
        ("[[terrain]]\nx_min=1\nx_max=0\ny_min=0\ny_max=1\nmu=0.2", "terrain[0].x_max", "0"),
        ("[[terrain]]\nx_min=0\nx_max=1\ny_min=0\ny_max=1\nmu=-0.2", "terrain[0].mu", "-0.2"),
        ("duration = 10\n[metrics]\nsteady_from = 10", "metrics.steady_from", "10"),
    ],
)
def test_out_of_range_value_names_the_dotted_key(tmp_path, text, key, value):
    p = _write(tmp_path, text + "\n")
    msg = _error(p)
    assert msg.startswith(f"{display_path(p)}: {key}: "), msg
    assert value in msg.split(f"{key}: ", 1)[1]


def test_paper_example_message_exactly(tmp_path):
    p = _write(tmp_path, "[controller.transverse]\neps_s = -1\n")
    msg = _error(p)
    assert msg.startswith(f"{display_path(p)}: controller.transverse.eps_s: must be > 0, got -1")


def test_bad_friction_schedule_names_the_wheel(tmp_path):
    p = _write(
        tmp_path,
        "[friction]\nall = { kind = 'random', lo = 1.0, hi = 0.4, correlation_time = 1 }\n",
    )
    msg = _error(p)
    assert msg.startswith(f"{display_path(p)}: friction.all") and "hi" in msg
    p = _write(tmp_path, "[friction]\nfl = { kind = 'constant', mu = 0.5 }\n")
    msg = _error(p)
    assert msg.startswith(f"{display_path(p)}: friction") and "rl" in msg  # others missing
    p = _write(tmp_path, "[friction]\nall = { kind = 'constnt', mu = 0.5 }\n")
    assert "friction.all.kind" in _error(p)


def test_malformed_toml_names_the_line(tmp_path):
    p = _write(tmp_path, 'name = "x"\n\nduration = \nseed = 1\n')
    msg = _error(p)
    assert msg.startswith(f"{display_path(p)}:3:")
    assert "malformed TOML" in msg
    p = _write(tmp_path, '[plant]\nkind = "mujoco"\n[plant]\n')
    assert _error(p).startswith(f"{display_path(p)}:3:")


def test_missing_file_and_unknown_name(tmp_path):
    missing = tmp_path / "nope.toml"
    msg = _error(missing)
    assert str(missing) in msg and "no such scenario file" in msg
    msg = _error("figure-eigth")
    assert "did you mean 'figure-eight'" in msg and "figure-eight-unicycle" in msg


def test_missing_scene_names_plant_scene(tmp_path):
    p = _write(tmp_path, "[plant]\nscene = 'mms/nope.xml'\n")
    msg = _error(p)
    assert msg.startswith(f"{display_path(p)}: plant.scene: no such file 'mms/nope.xml'")


def test_scene_relative_to_the_file_or_models_dir(tmp_path):
    (tmp_path / "my.xml").write_text("<mujoco/>")
    sc = load_scenario(_write(tmp_path, "[plant]\nscene = 'my.xml'\n"))
    assert resolve_scene(sc) == tmp_path / "my.xml"
    sc = load_scenario(_write(tmp_path, "[plant]\nscene = 'mms/scene.xml'\n"))
    assert resolve_scene(sc) == models_dir() / "mms" / "scene.xml"


def test_builtin_names_resolve_to_underscored_files():
    sc = load_scenario("figure-eight")
    assert sc.source == scenarios_dir() / "figure_eight.toml"
    assert load_scenario(scenarios_dir() / "figure_eight.toml") == sc
    assert load_scenario(str(scenarios_dir() / "split_mu.toml")).name == "split-mu"
    for name in SHIPPED:
        assert "_" not in name


def test_name_defaults_to_the_file_stem(tmp_path):
    sc = load_scenario(_write(tmp_path, "duration = 5\n", "my_case.toml"))
    assert sc.name == "my-case"


# ------------------------------------------------------------------ overrides


def test_overrides_change_only_what_is_given():
    sc = load_scenario("figure-eight")
    o = with_overrides(sc, plant="ideal", scaling=False, duration=10, seed=3)
    assert o.plant.kind == "ideal" and o.limits.scaling is False
    assert o.duration == 10.0 and isinstance(o.duration, float) and o.seed == 3
    assert o.steady_from_s == pytest.approx(20.0 / 3.0)
    assert o.plant.scene == sc.plant.scene and o.limits.safety == sc.limits.safety
    back = with_overrides(o, plant="mujoco", scaling=True, duration=60.0, seed=0)
    assert back == sc
    assert with_overrides(sc, plant=None, scaling=None, duration=None, seed=None) == sc
    assert sc.plant.kind == "mujoco"  # the original is untouched
    # the scenario seed re-draws the random friction; the same seed gives bit-identical mu
    t = np.linspace(0.0, 20.0, 200)
    mu0 = sc.terrain_model().base.evaluate(t)
    mu3 = o.terrain_model().base.evaluate(t)
    assert not np.array_equal(mu0, mu3)
    assert np.array_equal(mu3, with_overrides(sc, seed=3).terrain_model().base.evaluate(t))


@pytest.mark.parametrize(
    ("kw", "at", "what"),
    [
        ({"duraton": 3.0}, "duraton", "unknown keyword (did you mean 'duration'?)"),
        ({"duration": -1.0}, "duration", "must be > 0, got -1.0"),
        ({"duration": "3"}, "duration", "expected a number"),
        ({"seed": 1.5}, "seed", "expected an integer"),
        ({"seed": -1}, "seed", "must be >= 0, got -1"),
        ({"plant": "mujuco"}, "plant", "did you mean 'mujoco'"),
        ({"scaling": "no"}, "scaling", "expected a boolean"),
        ({"record": 1}, "record", "expected a boolean"),
        ({"reference": 3}, "reference", "expected one of FigureEight"),
        ({"duration": 5.0, "metrics": None}, "metrics.steady_from", "must be < duration = 5.0"),
    ],
)
def test_bad_overrides_are_refused_in_one_form(kw, at, what):
    """Every override message reads ``NAME: override.KEY: what`` (one form, as a file's
    ``FILE: dotted.key: what``)."""
    sc = with_overrides(load_scenario("figure-eight"), duration=60.0)
    sc = dataclasses.replace(sc, metrics=dataclasses.replace(sc.metrics, steady_from=30.0))
    with pytest.raises(ScenarioError) as info:
        with_overrides(sc, **kw)
    msg = str(info.value)
    assert msg.startswith(f"figure-eight: override.{at}: "), msg
    assert what in msg and "\n" not in msg


# ------------------------------------------------------------------ the generic loader


class _Bad(ValueError):
    pass


@dataclass(frozen=True)
class _Inner:
    gain: float = 1.0
    mode: Literal["a", "b"] = "a"

    def __post_init__(self) -> None:
        if self.gain <= 0:
            raise InputError(f"_Inner.gain: must be > 0, got {self.gain}")


@dataclass(frozen=True)
class _Outer:
    count: int
    flags: tuple[bool, ...] = ()
    inner: _Inner = field(default_factory=_Inner)
    opt: float | None = None
    table: dict | None = None


def test_generic_from_dict_types_and_round_trip():
    d = {"count": 3, "flags": [True, False], "inner": {"gain": 2, "mode": "b"}, "table": {"k": [1]}}
    o = from_dict(_Outer, d, "f.toml")
    assert o == _Outer(3, (True, False), _Inner(2.0, "b"), None, {"k": [1]})
    assert isinstance(o.inner.gain, float)
    assert to_dict(o) == d  # None left out
    assert from_dict(_Outer, to_dict(o), "f.toml") == o
    with pytest.raises(ScenarioError, match=r"^f\.toml: count: missing required key$"):
        from_dict(_Outer, {}, "f.toml")
    with pytest.raises(ScenarioError, match=r"^f\.toml: flags\[1\]: expected a boolean"):
        from_dict(_Outer, {"count": 1, "flags": [True, 0]}, "f.toml")
    with pytest.raises(ScenarioError, match=r"^f\.toml: count: expected an integer"):
        from_dict(_Outer, {"count": 1.0}, "f.toml")
    with pytest.raises(ScenarioError, match=r"^f\.toml: inner\.mode: must be one of 'a', 'b'"):
        from_dict(_Outer, {"count": 1, "inner": {"mode": "c"}}, "f.toml")
    with pytest.raises(ScenarioError, match=r"^f\.toml: inner\.gain: must be > 0, got -1\.0$"):
        from_dict(_Outer, {"count": 1, "inner": {"gain": -1}}, "f.toml")
    with pytest.raises(ScenarioError, match=r"^f\.toml: opt: expected a number"):
        from_dict(_Outer, {"count": 1, "opt": "x"}, "f.toml")


def test_friction_section_draws_with_the_seed_only_where_missing():
    fs = FrictionSection(
        all=RandomSchedule(0.4, 1.0, correlation_time=1.0),
        fr=RandomSchedule(0.4, 1.0, correlation_time=1.0, seed=5),
    )
    wheels = fs.wheels(11)
    assert [s.seed for s in wheels.schedules] == [11, 11, 11, 5]
    assert fs.all.seed is None  # the section itself is not changed
    assert FrictionSection().wheels(1) is None


# ------------------------------------------------------------------ mu outside the paper's range


def test_mu_outside_the_papers_range_is_accepted_with_one_line_per_source(tmp_path):
    p = _write(
        tmp_path,
        "[friction]\n"
        "all = { kind = 'random', lo = 0.2, hi = 0.9, correlation_time = 1.0 }\n"
        "fr = { kind = 'constant', mu = 1.5 }\n"
        "rr = { kind = 'sinusoid', mean = 0.7, amplitude = 0.2, period = 5.0 }\n"
        "[[terrain]]\nx_min = 0\nx_max = 1\ny_min = 0\ny_max = 1\nmu = 0.7\n"
        "[[terrain]]\nx_min = 0\nx_max = 1\ny_min = 0\ny_max = 1\nmu = 0.25\n",
    )
    sc = load_scenario(p)  # accepted
    lines = mu_warnings(sc)
    where = display_path(p)
    assert len(lines) == 3, lines
    all_line, fr_line, patch_line = lines
    assert all_line.startswith(f"{where}: friction.all: mu in [0.2")
    assert "on wheels fl, rl is outside the paper's range [0.4, 1] (accepted)" in all_line
    # the random schedule's own bounds, strictly inside (lo, hi)
    lo, hi = sc.terrain_model().base.schedules[0].bounds
    assert 0.2 < lo < 0.4 and 0.4 < hi < 0.9 and f"[{lo:.3g}, {hi:.3g}]" in all_line
    assert fr_line == f"{where}: friction.fr: mu in [1.5, 1.5] on wheel fr is outside the " \
        "paper's range [0.4, 1] (accepted)"  # fmt: skip
    assert patch_line.startswith(f"{where}: terrain[1]: mu = 0.25 ")
    assert all("\n" not in ln for ln in lines)
    # the paper's own range, its ends included, gives no warning
    for name in SHIPPED:
        assert mu_warnings(load_scenario(name)) == [], name

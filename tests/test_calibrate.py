"""``ssmr-mj calibrate`` on the MMS model: a small manoeuvre set through the CLI (one run of the
command for the module), what its files say about the robot's physics, the held-out target;
and bad input refused with one line (exit 2) before anything runs."""

from __future__ import annotations

import json
import math
import warnings

import pytest

from ssmr_mj.calibrate.config import load_config, manoeuvres
from ssmr_mj.cli import main
from ssmr_mj.errors import InputError
from ssmr_mj.model import load_geometry
from ssmr_mj.multipliers import read_multipliers

#: A small set (6 runs of 4 s, one friction) and a 20 s held-out figure-eight: a few seconds.
SMALL = ["--mu", "0.7", "--speeds", "0.2", "--radii", "0.5", "--spin-rates", "1.0",
         "--duration", "4", "--settle", "1.5", "--heldout-duration", "20"]  # fmt: skip


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    out = tmp_path_factory.mktemp("calibrate") / "mms"
    with warnings.catch_warnings():
        # a deprecated use of matplotlib's API (raised inside it) is an output problem, which
        # the command lists in calibration.json: the figures must not depend on it
        warnings.filterwarnings("error", category=DeprecationWarning, module="matplotlib")
        rc = main(["calibrate", "mms", *SMALL, "--out", str(out)])
    data = json.loads((out / "calibration.json").read_text())
    return rc, out, data


def test_it_runs_and_writes_every_file(calibrated):
    rc, out, data = calibrated
    assert rc == 0
    for name in ("calibration.json", "diff_drive.yaml", "figures/fit.png",
                 "figures/multiplier.png", "figures/heldout.png"):  # fmt: skip
        assert (out / name).is_file(), name
    assert data["output_problems"] == []
    assert data["conditions"]["runs"] == data["conditions"]["fitted"] == 6
    assert set(data["provenance"]) >= {"mujoco", "git_commit", "model_sha256", "started_at"}


def test_heldout_target_holds_on_mms(calibrated):
    """The figure-eight's odometry from the wheel speeds: with the calibrated multipliers the
    heading error at the end is at most 1 deg or a quarter of the uncalibrated one."""
    h = calibrated[2]["heldout"]
    cal, unc = h["calibrated"], h["uncalibrated"]
    assert h["target"]["met"]
    assert (
        cal["heading_error_deg"] <= 1.0 or cal["heading_error_deg"] <= unc["heading_error_deg"] / 4
    )
    assert cal["position_drift_pct"] < unc["position_drift_pct"]


def test_skidding_widens_the_effective_track(calibrated):
    """The treads' ICRs lie outside the physical treads, symmetrically (the MMS is symmetric),
    and the two models agree: the ICR expansion factor is the diff drive's m / k."""
    data = calibrated[2]
    c = load_geometry().c
    fit = data["fits"]["pooled"]
    yl, yr = fit["icr"]["y_ICRl"], fit["icr"]["y_ICRr"]
    assert yl["value"] > 1.1 * c and yr["value"] < -1.1 * c
    half = 0.5 * (yl["ci95"][1] - yl["ci95"][0] + yr["ci95"][1] - yr["ci95"][0])
    assert abs(yl["value"] + yr["value"]) < half
    dd = fit["diff_drive"]
    m = dd["wheel_separation_multiplier"]["value"]
    k = 0.5 * (dd["left_wheel_radius_multiplier"]["value"]
               + dd["right_wheel_radius_multiplier"]["value"])  # fmt: skip
    assert m > 1.1
    assert fit["expansion_factor"]["value"] == pytest.approx(m / k, rel=0.01)
    assert abs(k - 1.0) < 0.02  # little longitudinal slip at these speeds
    # the fitted diff drive predicts the yaw rate far better than the nominal one
    assert fit["diff_drive_residual_rms"]["omega"]["value"] < 0.02


def test_manoeuvres_did_what_was_commanded(calibrated):
    """Held commands reach steady states: spins at the commanded yaw rate, circles at the
    commanded radius, straight runs at the commanded speed (the loop's torque layer tracks the
    body velocity)."""
    rows = calibrated[2]["manoeuvres"]
    assert {r["kind"] for r in rows} == {"spin", "circle", "straight"}
    for r in rows:
        if r["kind"] == "spin":
            assert r["omega_rad_s"] == pytest.approx(r["omega_cmd_rad_s"], rel=0.03)
            assert abs(r["v_x_m_s"]) < 0.005
        elif r["kind"] == "circle":
            assert r["radius_m"] == pytest.approx(r["radius_cmd_m"], rel=0.05)
            assert math.copysign(1, r["omega_rad_s"]) == math.copysign(1, r["omega_cmd_rad_s"])
        else:
            assert r["v_x_m_s"] == pytest.approx(r["v_x_cmd_m_s"], rel=0.02)


def test_yaml_is_ros2_parameters_and_reads_back(calibrated):
    _, out, data = calibrated
    text = (out / "diff_drive.yaml").read_text()
    lines = [ln for ln in text.splitlines() if not ln.startswith("#")]
    assert lines[0] == "diff_drive_controller:" and lines[1] == "  ros__parameters:"
    keys = {ln.split(":")[0].strip() for ln in lines[2:]}
    assert keys == {"left_wheel_names", "right_wheel_names", "wheels_per_side",
                    "wheel_separation", "wheel_radius", "wheel_separation_multiplier",
                    "left_wheel_radius_multiplier", "right_wheel_radius_multiplier"}  # fmt: skip
    g = load_geometry()
    assert data["diff_drive"]["wheel_separation"] == pytest.approx(2 * g.c)
    assert data["diff_drive"]["wheel_radius"] == pytest.approx(g.r)
    from_yaml = read_multipliers(out / "diff_drive.yaml")
    from_json = read_multipliers(out / "calibration.json")
    assert from_yaml == pytest.approx(from_json, rel=1e-6)
    assert (
        from_json["wheel_separation_multiplier"]
        == data["diff_drive"]["wheel_separation_multiplier"]
    )


# ------------------------------------------------------------------------------- bad input


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["nosuch"], "robot: 'nosuch' is neither a built-in robot (husky, mms)"),
        (["/nonexistent/robot.xml"], "robot: no such MJCF file"),
        (["--mu", "0.4,x"], "argument --mu: '0.4,x': must be numbers"),
        (["--mu", "0"], "mu: every value must be finite and > 0, got 0.0"),
        (["--radii", "0.5,0.5"], "radii: a value is given twice"),
        (["--duration", "1", "--settle", "2"], "duration: 1.0 s leaves no steady state"),
        (["--heldout", "nosuch"], "calibrate: heldout: nosuch: no such scenario"),
        (["--dask", "bogus"], "--dask"),
        (["--config", "{tmp}/missing.toml"], "missing.toml: no such calibration file"),
        (["--config", "{bad_key}"], "bad.toml: spede: unknown key"),
        (["--config", "{bad_value}"], "value.toml: speeds: every value must be finite"),
        (["{not_a_robot}"], "has no body named 'chassis'"),
        (["--out", "{a_file}"], "exists and is not a folder"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, match, tmp_path, capsys):
    files = {
        "tmp": str(tmp_path),
        "bad_key": _write(tmp_path, "bad.toml", "spede = [0.1]\n"),
        "bad_value": _write(tmp_path, "value.toml", "speeds = [0.1, -1]\n"),
        "not_a_robot": _write(tmp_path, "empty.xml", '<mujoco model="x"><worldbody/></mujoco>'),
        "a_file": _write(tmp_path, "file.txt", "x"),
    }
    argv = [a.format(**files) for a in argv]
    try:
        rc = main(["calibrate", *argv])
    except SystemExit as exc:  # argparse's own refusals exit from the parser
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith("ssmr-mj: error: "), err
    assert match in err, err


def test_read_multipliers_refuses_what_it_cannot_use(tmp_path):
    with pytest.raises(InputError, match="cannot read"):
        read_multipliers(tmp_path / "none.yaml")
    with pytest.raises(InputError, match="wheel_separation_multiplier: missing"):
        read_multipliers(_write(tmp_path, "c.json", '{"diff_drive": {}}'))
    with pytest.raises(InputError, match=r"must be finite and > 0, got -1\.0"):
        read_multipliers(_write(tmp_path, "d.yaml", "n:\n  ros__parameters:\n"
                                "    wheel_separation_multiplier: -1\n"
                                "    left_wheel_radius_multiplier: 1\n"
                                "    right_wheel_radius_multiplier: 1\n"))  # fmt: skip


def test_default_manoeuvre_set_and_config_file(tmp_path):
    """Spins, circles both ways and straight runs both ways; a file's keys and the flags'."""
    m = manoeuvres((0.1, 0.2), (0.5, 1.0, 2.0), (1.0,))
    kinds = [x.kind for x in m]
    assert kinds.count("spin") == 2 and kinds.count("straight") == 4
    assert kinds.count("circle") == 12
    circles = [x for x in m if x.kind == "circle"]
    assert {round(x.radius, 9) for x in circles} == {0.5, 1.0, 2.0}
    assert sum(x.omega > 0 for x in circles) == sum(x.omega < 0 for x in circles)
    assert all(x.v_x == 0 for x in m if x.kind == "spin")
    path = _write(tmp_path, "c.toml", "mu = [0.5]\nradii = [1.5]\nduration = 8.0\n")
    cfg = load_config(path, mu=(0.3, 0.6))
    assert cfg.mu == (0.3, 0.6) and cfg.radii == (1.5,) and cfg.duration == 8.0
    assert cfg.speeds is None  # from the model at run time

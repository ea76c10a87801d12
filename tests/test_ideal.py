"""The paper's plants (ssmr_mj.ideal): Coulomb lateral dynamics (12), (10) and the unicycle.

The physics checked here: the Moreau step solves the set-valued inclusion exactly (against an
independent bisection), Coulomb's law holds wheel by wheel, friction never does positive work, the
corrected friction limit (13) separates sticking from sliding on both sides, the scheme converges
with order 1 to a fine regularised (tanh) reference whose width does not matter, and the
kinematics give exact circles and the unicycle constraint (5) with p_Ix = 0.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ssmr_mj.errors import InputError
from ssmr_mj.ideal import (
    IdealBatchPlant,
    IdealPlant,
    UnicycleBatchPlant,
    UnicyclePlant,
    lateral_step,
    se2_step,
)
from ssmr_mj.plant_base import (
    BatchPlant,
    Geometry,
    Plant,
    measurement_buffers,
    rolling_speeds,
)

# The paper's a = b = 0.075 m, m = 14 kg, g = 9.81 m/s^2 (Sec. IV); c, r as in models/mms/README.md.
GEO = Geometry(
    a=0.075, b=0.075, c=0.125, r=0.0625, m=14.0, I=0.3, g=9.81, tau_max=4.0, wheel_speed_max=15.0
)
# An asymmetric robot, to tell a from b in the ICR bounds.
GEO_ASYM = Geometry(
    a=0.05, b=0.11, c=0.125, r=0.0625, m=9.0, I=0.2, g=9.81, tau_max=4.0, wheel_speed_max=15.0
)
MU_VAR = np.array([0.7, 0.5, 0.9, 0.6])
TOL = 1e-12


def friction_limit(geo: Geometry, mu: np.ndarray) -> float:
    """Corrected (13): |v_x omega| limit (g/2) sum_i gamma_i mu_i [m/s^2]."""
    gamma = np.array([geo.b, geo.a, geo.a, geo.b]) / (geo.a + geo.b)
    return 0.5 * geo.g * float(np.sum(gamma * mu))


def run_const(plant, omega: float, v_x: float, n: int, vy0: float = 0.0):
    """Hold (omega, v_x) for n steps; return per-step v_y, p_ix, wheel forces, v_yi, poses."""
    plant.reset([0.3, 0.1, -0.2], [omega, v_x, vy0])
    out = {"vy": [], "pix": [], "f": [], "vyi": [], "q": []}
    for _ in range(n):
        plant.step()
        m = plant.measure()
        out["vy"].append(m.eta[2])
        out["pix"].append(m.p_ix)
        out["f"].append(plant.wheel_lateral_force())
        out["vyi"].append(m.v_yi)
        out["q"].append(m.q)
    return {k: np.array(v) for k, v in out.items()}


def inputs(t: float) -> tuple[float, float]:
    """A time-varying command that crosses the friction limit: |v_x omega| up to ~8.7 m/s^2."""
    return 1.5 + 2.0 * math.sin(1.3 * t), 1.5 + 1.0 * math.cos(0.9 * t)


# --------------------------------------------------------------------------------------------
# The Moreau step itself
# --------------------------------------------------------------------------------------------


def bisect_inclusion(v, omega, v_x, h, m, x, fmax):
    """Independent solver: root of the monotone g(w) = w - u + (h/m) sum fmax_i Sgn(w + omega x_i).

    A breakpoint is the answer where the sign of g flips across it.
    """
    u = v - h * v_x * omega

    def g_lo(w):  # lower end of the value set of g at w
        return w - u + h / m * float(np.sum(fmax * np.where(w + omega * x > 0, 1.0, -1.0)))

    lo, hi = u - h / m * fmax.sum() - 1.0, u + h / m * fmax.sum() + 1.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if g_lo(mid) > 0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def test_lateral_step_solves_inclusion_against_bisection():
    rng = np.random.default_rng(7)
    x = GEO_ASYM.wheel_x
    n_stick = n_slip = 0
    for _ in range(400):
        omega = rng.choice([0.0, rng.uniform(-4, 4)])
        v_x, v = rng.uniform(-2, 2), rng.uniform(-0.6, 0.6)
        h = rng.choice([1e-4, 1e-3, 1e-2, 0.1])
        fmax = rng.uniform(5.0, 40.0, 4)
        vp, f = lateral_step(v, omega, v_x, h, GEO_ASYM.m, x, fmax)
        assert vp == pytest.approx(
            bisect_inclusion(v, omega, v_x, h, GEO_ASYM.m, x, fmax), abs=1e-9
        )
        vyi = vp + omega * x
        # the discrete (12) holds with these forces
        resid = GEO_ASYM.m * (vp - v) / h + GEO_ASYM.m * v_x * omega - f.sum()
        assert abs(resid) <= 1e-9 * (1 + np.abs(f).sum())
        # Coulomb (10) wheel by wheel: |f| <= mu N; sliding wheels take -mu N sgn(v_yi)
        assert np.all(np.abs(f) <= fmax * (1 + 1e-12))
        slide = np.abs(vyi) > 1e-12
        np.testing.assert_array_equal(f[slide], -fmax[slide] * np.sign(vyi[slide]))
        assert np.all(f * vyi <= 0.0)
        n_stick += int(np.any(~slide))
        n_slip += int(np.all(slide))
    assert n_stick > 50 and n_slip > 50  # both regimes were exercised


def test_sticking_is_exact_and_does_not_chatter():
    # below the limit the front axle sticks: v_y = -omega a exactly, and stays there bit for bit
    plant = IdealPlant(GEO, dt=1e-3, mu=MU_VAR)
    lim = friction_limit(GEO, MU_VAR)
    omega = 1.2
    r = run_const(plant, omega, 0.5 * lim / omega, 1500)
    stuck = np.flatnonzero(r["vyi"][:, 0] == 0.0)
    assert stuck.size > 0 and stuck[0] < 1000
    after = r["vy"][stuck[0] :]
    assert np.all(after == after[0])  # no chattering at all
    np.testing.assert_array_equal(r["vyi"][stuck[0] :, [0, 3]], 0.0)
    assert np.all(np.abs(r["pix"][stuck[0] :] - GEO.a) <= TOL)


def test_straight_line_lateral_slide_decays_linearly_and_stops():
    # omega = 0: every wheel slides with v_y; m v_y-dot = -sum mu_i N_i until v_y = 0, then stop
    plant = IdealPlant(GEO, dt=1e-3, mu=MU_VAR)
    v0 = 0.4
    r = run_const(plant, 0.0, 1.0, 400, vy0=v0)
    decel = float(np.sum(MU_VAR * GEO.static_loads)) / GEO.m
    t = plant.dt * np.arange(1, 401)
    exact = np.maximum(v0 - decel * t, 0.0)
    np.testing.assert_allclose(r["vy"], exact, atol=1e-12)
    assert r["vy"][-1] == 0.0


# --------------------------------------------------------------------------------------------
# Proposition 1 with (13) corrected
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("geo", [GEO, GEO_ASYM], ids=["a=b", "a!=b"])
@pytest.mark.parametrize("mu", [np.full(4, 0.7), MU_VAR], ids=["mu-uniform", "mu-varied"])
@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["vx-omega>0", "vx-omega<0"])
def test_friction_limit_separates_stick_from_slide(geo, mu, sign):
    """|v_x omega| < (g/2) sum gamma_i mu_i keeps p_Ix between the axles; above it, it leaves.

    The ICR of a wheel axle at x_i is p_Ix = x_i, so the interval is [-b, a] (the paper's (15)
    writes [-a, b]; the two coincide for the paper's a = b).
    """
    lim = friction_limit(geo, mu)
    omega = 2.0
    n = 600
    lo, hi = -geo.b - TOL, geo.a + TOL
    below = run_const(IdealPlant(geo, dt=1e-3, mu=mu), omega, sign * 0.98 * lim / omega, n)
    assert np.all((below["pix"] >= lo) & (below["pix"] <= hi))
    # it settles on the axle that the centripetal force pushes it to, exactly
    settled = geo.a if sign > 0 else -geo.b
    assert abs(below["pix"][-1] - settled) <= TOL
    above = run_const(IdealPlant(geo, dt=1e-3, mu=mu), omega, sign * 1.02 * lim / omega, n)
    assert not np.all((above["pix"] >= lo) & (above["pix"] <= hi))
    # and once every wheel slides, v_y accelerates at exactly -(v_x omega - sign * limit)
    acc = np.diff(above["vy"][-100:]) / 1e-3
    np.testing.assert_allclose(acc, -sign * 0.02 * lim, rtol=1e-6)


def test_printed_limit_13_is_twice_too_large():
    # at 1.5 x the corrected limit (inside the printed g sum gamma_i mu_i) the ICR leaves
    mu = np.full(4, 0.7)
    lim = friction_limit(GEO, mu)
    printed = GEO.g * 0.7 * 2.0  # g sum_i gamma_i mu_i with sum gamma_i = 2
    assert printed == pytest.approx(2.0 * lim)
    r = run_const(IdealPlant(GEO, dt=1e-3, mu=mu), 2.0, 1.5 * lim / 2.0, 300)
    assert np.nanmax(r["pix"]) > GEO.a + 0.01


def test_threshold_measured_by_bisection_matches_corrected_13():
    mu = MU_VAR
    lim = friction_limit(GEO_ASYM, mu)
    omega = 1.5

    def leaves(acc: float) -> bool:
        r = run_const(IdealPlant(GEO_ASYM, dt=1e-3, mu=mu), omega, acc / omega, 400)
        return bool(np.any(r["pix"] > GEO_ASYM.a + 1e-9))

    lo, hi = 0.5 * lim, 1.5 * lim
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if leaves(mid) else (mid, hi)
    assert 0.5 * (lo + hi) == pytest.approx(lim, rel=5e-4)  # resolution 2.4e-4


# --------------------------------------------------------------------------------------------
# Dissipation and convergence on a time-varying command that slips and sticks
# --------------------------------------------------------------------------------------------


def run_varying(plant, t_end: float):
    """Drive with inputs() sampled at mid-step; return v_y, wheel forces, v_yi and poses."""
    h = plant.dt
    plant.reset([0.0, 0.0, 0.0])
    n = round(t_end / h)
    vy, f, vyi, q = np.empty(n), np.empty((n, 4)), np.empty((n, 4)), np.empty((n, 3))
    for k in range(n):
        plant.set_velocity(*inputs((k + 0.5) * h))
        plant.step()
        m = plant.measure()
        vy[k], f[k], vyi[k], q[k] = m.eta[2], plant.wheel_lateral_force(), m.v_yi, m.q
    return vy, f, vyi, q


def test_friction_power_never_positive_and_lateral_energy_balance():
    plant = IdealPlant(GEO, dt=2e-3, mu=MU_VAR)
    vy, f, vyi, _ = run_varying(plant, 3.0)
    power = np.sum(f * vyi, axis=1)  # friction power on the contact points [W]
    assert np.all(power <= 0.0)
    assert np.min(power) < -1.0  # it does dissipate
    # discrete energy balance of (12): (m/2)(v+^2 - v^2) = h v+ (F_ry - m v_x omega) - (m/2) dv^2
    h, m = plant.dt, GEO.m
    v_prev = np.concatenate([[0.0], vy[:-1]])
    t_mid = (np.arange(vy.size) + 0.5) * h
    om, vx = np.array([inputs(t) for t in t_mid]).T
    lhs = 0.5 * m * (vy**2 - v_prev**2)
    rhs = h * vy * (f.sum(axis=1) - m * vx * om) - 0.5 * m * (vy - v_prev) ** 2
    np.testing.assert_allclose(lhs, rhs, atol=1e-12)


def test_spin_on_the_spot_slides_down_to_the_wheelbase_and_stops():
    # v_x = 0, a = b, uniform mu: the front and rear Coulomb forces balance between the axles, so
    # the lateral kinetic energy m v_y^2 / 2 never grows and v_y stops exactly where the rear axle
    # sticks (p_Ix = -b), reached at t = m (v0 - omega b) / sum mu_i N_i.
    mu = np.full(4, 0.7)
    plant = IdealPlant(GEO, dt=1e-3, mu=mu)
    omega, v0 = 2.5, 0.5
    r = run_const(plant, omega, 0.0, 300, vy0=v0)
    ke = 0.5 * GEO.m * r["vy"] ** 2
    assert np.all(np.diff(ke) <= 0.0)
    decel = float(np.sum(mu * GEO.static_loads)) / GEO.m
    t = plant.dt * np.arange(1, 301)
    np.testing.assert_allclose(r["vy"], np.maximum(v0 - decel * t, omega * GEO.b), atol=1e-12)
    assert abs(r["pix"][-1] + GEO.b) <= TOL


@pytest.fixture(scope="module")
def tanh_reference():
    """Regularised Coulomb F_ryi = -mu_i N_i tanh(v_yi / eps), stiff solver, two widths."""
    fmax = MU_VAR * GEO.static_loads
    x = GEO.wheel_x

    def rhs(t, y, eps):
        om, vx = inputs(t)
        th, _, _, vy = y
        fr = -np.sum(fmax * np.tanh((vy + om * x) / eps))
        return [
            om,
            vx * math.cos(th) - vy * math.sin(th),
            vx * math.sin(th) + vy * math.cos(th),
            -vx * om + fr / GEO.m,
        ]

    def jac(t, y, eps):
        om, vx = inputs(t)
        th, _, _, vy = y
        j = np.zeros((4, 4))
        j[1, 0], j[1, 3] = -vx * math.sin(th) - vy * math.cos(th), -math.sin(th)
        j[2, 0], j[2, 3] = vx * math.cos(th) - vy * math.sin(th), math.cos(th)
        j[3, 3] = -np.sum(fmax * (1 - np.tanh((vy + om * x) / eps) ** 2) / eps) / GEO.m
        return j

    out = {}
    for eps in (1e-6, 1e-7):
        out[eps] = solve_ivp(
            rhs,
            (0.0, 2.0),
            [0.0, 0.0, 0.0, 0.0],
            method="Radau",
            args=(eps,),
            jac=jac,
            rtol=1e-10,
            atol=1e-12,
            dense_output=True,
        )
        assert out[eps].success
    return out


def test_moreau_converges_to_regularised_reference_with_order_one(tanh_reference):
    ref, ref_wide = tanh_reference[1e-7], tanh_reference[1e-6]
    t_chk = np.linspace(0.01, 2.0, 200)
    width_effect = np.max(np.abs(ref.sol(t_chk)[3] - ref_wide.sol(t_chk)[3]))
    errs = []
    for h in (4e-3, 2e-3, 1e-3, 5e-4):
        vy, _, _, q = run_varying(IdealPlant(GEO, dt=h, mu=MU_VAR), 2.0)
        idx = np.round(t_chk / h).astype(int) - 1
        t_s = (idx + 1) * h
        e_vy = np.max(np.abs(vy[idx] - ref.sol(t_s)[3]))
        e_q = np.max(np.abs(q[-1] - ref.sol(2.0)[:3]))
        errs.append((e_vy, e_q))
    errs = np.array(errs)
    # the width of the regularisation is far below the smallest step's error
    assert width_effect < 0.3 * errs[-1, 0]
    # the run does leave the wheelbase (slides) and comes back (sticks)
    vy_ref = ref.sol(t_chk)[3]
    om_ref = np.array([inputs(t)[0] for t in t_chk])
    assert np.max(-vy_ref / om_ref) > GEO.a + 0.02
    order = np.log2(errs[:-1] / errs[1:])
    assert np.all((order > 0.85) & (order < 1.15)), order
    assert errs[-1, 0] < 1e-4 and errs[-1, 1] < 3e-4


# --------------------------------------------------------------------------------------------
# Kinematics (1) and the unicycle
# --------------------------------------------------------------------------------------------


def test_unicycle_constant_command_is_the_exact_circle():
    plant = UnicyclePlant(GEO, dt=1e-2, mu=0.7)
    q0 = np.array([0.4, 1.0, -1.0])
    omega, v_x = 0.8, 0.5
    plant.reset(q0, [omega, v_x, 0.0])
    rad = v_x / omega
    centre = q0[1:] + rad * np.array([-math.sin(q0[0]), math.cos(q0[0])])
    for k in range(1, 1001):
        plant.step()
        q = plant.measure().q
        th = q0[0] + omega * k * plant.dt
        exact = centre + rad * np.array([math.sin(th), -math.cos(th)])
        assert abs(q[0] - th) <= 1e-9
        assert np.max(np.abs(q[1:] - exact)) <= 1e-12


def test_ideal_stuck_motion_is_a_circle_about_the_world_fixed_icr():
    plant = IdealPlant(GEO_ASYM, dt=1e-3, mu=MU_VAR)
    omega, v_x = 1.1, 0.9
    r = run_const(plant, omega, v_x, 3000)
    stuck = np.flatnonzero(r["vyi"][:, 0] == 0.0)[0]
    # ICR in the body frame: (p_Ix, v_x / omega); in the world it must not move while stuck
    th, xy = r["q"][stuck:, 0], r["q"][stuck:, 1:]
    body = np.array([GEO_ASYM.a, v_x / omega])
    icr = xy + np.column_stack(
        [np.cos(th) * body[0] - np.sin(th) * body[1], np.sin(th) * body[0] + np.cos(th) * body[1]]
    )
    assert np.max(np.abs(icr - icr[0])) <= 1e-11
    assert th[-1] - th[0] > math.pi  # more than half a turn checked


def test_unicycle_satisfies_constraint_5_with_zero_icr():
    plant = UnicyclePlant(GEO, dt=5e-3, mu=0.7)
    _, _, _, q = run_varying(plant, 2.0)
    q = np.vstack([[0.0, 0.0, 0.0], q])
    dq = np.diff(q, axis=0)
    th_mid = 0.5 * (q[:-1, 0] + q[1:, 0])  # chord of an arc points along the mid angle
    lateral = -np.sin(th_mid) * dq[:, 1] + np.cos(th_mid) * dq[:, 2]
    assert np.max(np.abs(lateral)) <= 1e-14
    assert np.max(np.abs(dq[:, 1:])) > 1e-3
    m = plant.measure()
    assert m.eta[2] == 0.0 and m.p_ix == 0.0
    f = plant.wheel_lateral_force()
    assert f.sum() == pytest.approx(GEO.m * m.eta[0] * m.eta[1], rel=1e-12)


def test_se2_step_matches_integrated_kinematics():
    q0, eta, h = np.array([0.7, 0.2, -0.3]), np.array([3.0, 0.8, -0.25]), 0.4
    sol = solve_ivp(
        lambda t, q: [
            eta[0],
            eta[1] * math.cos(q[0]) - eta[2] * math.sin(q[0]),
            eta[1] * math.sin(q[0]) + eta[2] * math.cos(q[0]),
        ],
        (0.0, h),
        q0,
        rtol=1e-12,
        atol=1e-13,
    )
    np.testing.assert_allclose(se2_step(q0, eta, h), sol.y[:, -1], atol=1e-10)
    # and the omega -> 0 limit is the straight line
    np.testing.assert_allclose(
        se2_step(q0, np.array([0.0, 0.8, -0.25]), h),
        q0
        + h
        * np.array(
            [
                0.0,
                0.8 * math.cos(0.7) + 0.25 * math.sin(0.7),
                0.8 * math.sin(0.7) - 0.25 * math.cos(0.7),
            ]
        ),
        atol=1e-15,
    )


def test_measurement_is_the_kinematic_one():
    plant = IdealPlant(GEO_ASYM, dt=1e-3, mu=MU_VAR)
    plant.reset([0.5, 1.0, 2.0], [0.9, 0.6, 0.05])
    plant.step(7)
    m = plant.measure()
    om, vx, vy = m.eta
    assert m.t == pytest.approx(7e-3, abs=1e-15)
    assert m.p_ix == pytest.approx(-vy / om, rel=1e-15)
    np.testing.assert_allclose(m.v_yi, vy + om * np.array([0.05, -0.11, -0.11, 0.05]), atol=1e-15)
    # rolling wheels: r w_i = v_x -/+ c omega, left/right; slip zero
    np.testing.assert_allclose(
        m.wheel_speed * GEO_ASYM.r, vx + np.array([-1, -1, 1, 1]) * GEO_ASYM.c * om
    )
    np.testing.assert_array_equal(m.slip, 0.0)
    np.testing.assert_allclose(m.normal_force.sum(), GEO_ASYM.m * GEO_ASYM.g)
    np.testing.assert_array_equal(m.mu, MU_VAR)
    # contact points: each at its body offset from the COM, rotated by theta
    xy = plant.wheel_contact_xy()
    rot = np.array([[math.cos(m.q[0]), -math.sin(m.q[0])], [math.sin(m.q[0]), math.cos(m.q[0])]])
    body = (xy - m.q[1:]) @ rot
    np.testing.assert_allclose(body[:, 0], GEO_ASYM.wheel_x, atol=1e-14)
    np.testing.assert_allclose(body[:, 1], GEO_ASYM.wheel_y, atol=1e-14)
    assert isinstance(plant, Plant) and isinstance(UnicyclePlant(GEO, dt=1e-3, mu=0.7), Plant)


def test_set_friction_acts_on_next_step():
    # sliding straight sideways: the deceleration is sum mu_i N_i / m with the mu in force
    plant = IdealPlant(GEO, dt=1e-3, mu=0.4)
    plant.reset([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    plant.step()
    v1 = plant.measure().eta[2]
    plant.set_friction([0.9, 0.8, 0.7, 0.6])
    plant.step()
    v2 = plant.measure().eta[2]
    assert 1.0 - v1 == pytest.approx(0.4 * GEO.g * 1e-3, rel=1e-9)
    assert v1 - v2 == pytest.approx(
        np.sum([0.9, 0.8, 0.7, 0.6] * GEO.static_loads) / GEO.m * 1e-3, rel=1e-9
    )


def test_deterministic_bit_identical():
    a = run_varying(IdealPlant(GEO, dt=2e-3, mu=MU_VAR), 1.0)
    b = run_varying(IdealPlant(GEO, dt=2e-3, mu=MU_VAR), 1.0)
    for x, y in zip(a, b, strict=True):
        assert x.tobytes() == y.tobytes()


# --------------------------------------------------------------------------------------------
# Bad input: typed, one-line errors naming what is wrong
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda p: p.set_velocity(float("nan"), 0.1), "omega"),
        (lambda p: p.set_velocity(0.1, float("inf")), "v_x"),
        (lambda p: p.set_friction([0.7, 0.7, 0.0, 0.7]), r"mu\[2\] \(wheel 3\).*> 0"),
        (lambda p: p.set_friction(-0.5), r"mu\[0\]"),
        (lambda p: p.set_friction([0.7, float("nan"), 0.7, 0.7]), r"mu\[1\].*finite"),
        (lambda p: p.set_friction([0.7, 0.7]), "shape"),
        (lambda p: p.reset([0.0, float("nan"), 0.0]), "pose q"),
        (lambda p: p.reset([0.0, 0.0]), "pose q.*shape"),
        (lambda p: p.reset([0.0, 0.0, 0.0], [0.0, 0.0, float("inf")]), "velocity eta"),
        (lambda p: p.step(0), "step count"),
        (lambda p: p.step(1.5), "step count"),
    ],
)
def test_bad_input_raises_named_input_error(call, match):
    plant = IdealPlant(GEO, dt=1e-3, mu=0.7)
    with pytest.raises(InputError, match=match) as info:
        call(plant)
    assert "\n" not in str(info.value)


def test_bad_construction_and_unicycle_lateral_velocity():
    with pytest.raises(InputError, match="dt"):
        IdealPlant(GEO, dt=0.0, mu=0.7)
    with pytest.raises(InputError, match="dt"):
        IdealPlant(GEO, dt=float("nan"), mu=0.7)
    with pytest.raises(InputError, match=r"mu\[0\]"):
        IdealPlant(GEO, dt=1e-3, mu=0.0)
    with pytest.raises(InputError, match=r"geometry\.m "):
        IdealPlant(Geometry(0.075, 0.075, 0.125, 0.0625, -1.0, 0.3, 9.81, 4.0, 15.0), dt=1e-3)
    with pytest.raises(InputError, match=r"unicycle.*v_y"):
        UnicyclePlant(GEO, dt=1e-3, mu=0.7).reset([0.0, 0.0, 0.0], [0.0, 0.0, 0.1])


def test_defaults_come_from_the_mjcf():
    model = pytest.importorskip("ssmr_mj.model", reason="ssmr_mj.model not written yet")
    mj = model.load_model()
    mu_mjcf = mj.geom_friction[model.RobotIds.resolve(mj).wheel_geoms, 0]
    for cls in (IdealPlant, UnicyclePlant):
        plant = cls()
        assert plant.geometry == model.read_geometry(mj)
        assert plant.dt == mj.opt.timestep
        np.testing.assert_array_equal(plant.measure().mu, mu_mjcf)
        np.testing.assert_array_equal(plant.measure().normal_force, plant.geometry.static_loads)
        same = cls.from_model(mj)
        assert same.geometry == plant.geometry and same.dt == plant.dt
        np.testing.assert_array_equal(same.mu, plant.mu)
    # explicit values win over the file's
    plant = IdealPlant(GEO, dt=2e-3, mu=0.4)
    assert plant.geometry == GEO and plant.dt == 2e-3
    np.testing.assert_array_equal(plant.mu, 0.4)


# --------------------------------------------------------------------------------------------
# N robots at once: IdealBatchPlant, UnicycleBatchPlant
# --------------------------------------------------------------------------------------------

N_BATCH = 5
MU_ROWS = np.array(
    [
        [0.7, 0.5, 0.9, 0.6],
        [0.4, 0.4, 0.4, 0.4],
        [1.0, 0.8, 0.6, 0.9],
        [0.55, 0.7, 0.7, 0.55],
        MU_VAR,
    ]
)
Q0_ROWS = np.array(
    [[0.3, 0.1, -0.2], [-2.0, 4.0, 1.0], [7.0, -1.0, 0.5], [0.0, 0.0, 0.0], [3.1, 2.0, -3.0]]
)


def batch_inputs(t: float) -> np.ndarray:
    """(5, 2) commands (omega, v_x): each robot its own, several crossing the friction limit."""
    k = np.arange(N_BATCH)
    return np.column_stack(
        [(0.5 + 0.4 * k) * np.sin((0.7 + 0.3 * k) * t) + 0.3 * k, 1.5 - 0.2 * k + np.cos(0.9 * t)]
    )


def run_batch(plant, t_end: float, active=None):
    """Drive every robot with batch_inputs at mid-step; per step (q, eta, lateral force)."""
    h = plant.dt
    active = np.ones(plant.n, dtype=bool) if active is None else active
    eta0 = np.zeros((plant.n, 3))
    if plant.input_kind == "velocity" and isinstance(plant, IdealBatchPlant):
        eta0[:, 2] = np.linspace(-0.3, 0.3, plant.n)
    plant.reset(Q0_ROWS[: plant.n], eta0)
    n = round(t_end / h)
    q, eta, f = np.empty((n, plant.n, 3)), np.empty((n, plant.n, 3)), np.empty((n, plant.n, 4))
    for k in range(n):
        plant.set_velocity(batch_inputs((k + 0.5) * h)[: plant.n], active)
        plant.step(active)
        q[k], eta[k], f[k] = plant.q, plant.eta, plant.lateral_force
    return q, eta, f


def test_ideal_batch_is_the_scalar_kernels_robot_by_robot_and_any_position():
    plant = IdealBatchPlant(GEO_ASYM, dt=2e-3, mu=MU_ROWS, n=N_BATCH)
    q, eta, f = run_batch(plant, 1.5)
    h, loads = plant.dt, GEO_ASYM.static_loads
    for i in range(N_BATCH):
        # the scalar functions, one robot at a time: the same bits
        qi, vy = Q0_ROWS[i].copy(), np.linspace(-0.3, 0.3, N_BATCH)[i]
        for k in range(q.shape[0]):
            om, vx = batch_inputs((k + 0.5) * h)[i]
            vy, fi = lateral_step(vy, om, vx, h, GEO_ASYM.m, GEO_ASYM.wheel_x, MU_ROWS[i] * loads)
            qi = se2_step(qi, np.array([om, vx, vy]), h)
            assert qi.tobytes() == q[k, i].tobytes() and fi.tobytes() == f[k, i].tobytes()
            assert eta[k, i].tobytes() == np.array([om, vx, vy]).tobytes()
    # robot 2 alone, and robot 2 at the end of a batch whose other robots differ: the same bits
    alone = IdealBatchPlant(GEO_ASYM, dt=2e-3, mu=MU_ROWS[2:3], n=1)
    alone.reset(Q0_ROWS[2:3], [[0.0, 0.0, 0.0]])
    order = [4, 0, 3, 1, 2]
    perm = IdealBatchPlant(GEO_ASYM, dt=2e-3, mu=MU_ROWS[order], n=N_BATCH)
    eta0 = np.zeros((N_BATCH, 3))
    eta0[:, 2] = np.linspace(-0.3, 0.3, N_BATCH)[order]
    perm.reset(Q0_ROWS[order], eta0)
    alone.reset(Q0_ROWS[2:3], eta0[4:5])
    one = np.ones(1, dtype=bool)
    for k in range(q.shape[0]):
        cmd = batch_inputs((k + 0.5) * h)
        perm.set_velocity(cmd[order], np.ones(N_BATCH, dtype=bool))
        perm.step(np.ones(N_BATCH, dtype=bool))
        alone.set_velocity(cmd[2:3], one)
        alone.step(one)
        assert perm.q[4].tobytes() == q[k, 2].tobytes() == alone.q[0].tobytes()
        assert perm.eta[4].tobytes() == eta[k, 2].tobytes() == alone.eta[0].tobytes()


def test_ideal_batch_friction_never_does_work_and_sticks_at_the_axles():
    plant = IdealBatchPlant(GEO, dt=1e-3, mu=MU_ROWS, n=N_BATCH)
    _, eta, f = run_batch(plant, 2.0)
    v_yi = eta[..., 2:3] + eta[..., 0:1] * GEO.wheel_x  # (steps, N, 4)
    power = np.sum(f * v_yi, axis=-1)  # friction power of each robot at every step [W]
    assert np.all(power <= 0.0)
    assert np.all(np.min(power, axis=0) < -0.1)  # every robot dissipates
    assert np.all(np.abs(f) <= MU_ROWS * GEO.static_loads * (1 + 1e-12))
    # Coulomb (10) wheel by wheel: a sliding wheel takes -mu N sgn(v_yi)
    slide = np.abs(v_yi) > 1e-12
    np.testing.assert_array_equal(
        f[slide],
        -(MU_ROWS * GEO.static_loads)[None].repeat(len(f), 0)[slide] * np.sign(v_yi[slide]),
    )
    assert np.any(~slide) and np.any(slide)  # both regimes, in the batch


def test_unicycle_batch_constant_commands_are_exact_circles():
    plant = UnicycleBatchPlant(GEO, dt=1e-2, mu=0.7, n=4)
    q0 = Q0_ROWS[:4]
    cmd = np.array([[0.8, 0.5], [-1.3, 0.2], [2.0, -0.7], [0.05, 1.0]])
    plant.reset(q0, np.column_stack([cmd, np.zeros(4)]))
    rad = cmd[:, 1] / cmd[:, 0]
    centre = q0[:, 1:] + rad[:, None] * np.column_stack([-np.sin(q0[:, 0]), np.cos(q0[:, 0])])
    every = np.ones(4, dtype=bool)
    for k in range(1, 1001):
        plant.step(every)
        th = q0[:, 0] + cmd[:, 0] * k * plant.dt
        exact = centre + rad[:, None] * np.column_stack([np.sin(th), -np.cos(th)])
        assert np.max(np.abs(plant.q[:, 0] - th)) <= 1e-9
        assert np.max(np.abs(plant.q[:, 1:] - exact)) <= 1e-11
        np.testing.assert_array_equal(plant.eta[:, 2], 0.0)
    # the lateral constraint force is m v_x omega, shared by the static loads
    np.testing.assert_allclose(plant.lateral_force.sum(axis=1), GEO.m * cmd[:, 0] * cmd[:, 1])


def test_batch_non_finite_robot_stops_alone_and_inactive_robots_stay():
    plant = IdealBatchPlant(GEO, dt=1e-3, mu=0.7, n=3)
    ref = IdealBatchPlant(GEO, dt=1e-3, mu=0.7, n=3)
    q0 = Q0_ROWS[:3]
    for p in (plant, ref):
        p.reset(q0, [[1.0, 0.5, 0.0]] * 3)
    every = np.ones(3, dtype=bool)
    plant.step(every)
    ref.step(every)
    before = plant.q[1].copy(), plant.eta[1].copy()
    plant.set_velocity(np.array([[1.0, 0.5], [1e200, 1e200], [1.0, 0.5]]), every)  # v_x omega = inf
    for _ in range(20):
        plant.step(every)
        ref.step(every)
    assert plant.failed.tolist() == [False, True, False] and plant.n_failed == 1
    assert plant.reasons[1].startswith("state became non-finite at t = 0.002 s (v_y = ")
    assert plant.reasons[0] is None and plant.reasons[2] is None
    # the failed robot keeps its last finite state (its command aside), the others step on
    assert plant.q[1].tobytes() == before[0].tobytes() and plant.eta[1, 2] == before[1][2]
    for i in (0, 2):
        assert plant.q[i].tobytes() == ref.q[i].tobytes()
    # an inactive robot is not stepped, not commanded and not measured
    idle = np.array([True, False, True])
    q_idle = plant.q[0].copy()
    out = measurement_buffers(3, 2)
    plant.measure(out, 1, every)
    q_all = plant.q.copy()
    plant.set_velocity(np.array([[9.0, 9.0]] * 3), ~idle)
    plant.step(~idle)
    plant.measure(out, 0, ~idle)
    assert plant.q[0].tobytes() == q_idle.tobytes() and plant.eta[0, 0] == 1.0
    np.testing.assert_array_equal(out["q"][[0, 2], 0], 0.0)  # row 0 of the idle robots untouched
    np.testing.assert_array_equal(out["q"][[0, 2], 1], q_all[[0, 2]])
    np.testing.assert_array_equal(out["q"][1], 0.0)  # a failed robot is not measured
    plant.reset(q0)  # a reset clears the failure
    assert not plant.failed.any() and plant.reasons == [None] * 3


def test_batch_measure_writes_the_kinematic_signals():
    plant = IdealBatchPlant(GEO_ASYM, dt=1e-3, mu=MU_ROWS, n=N_BATCH)
    run_batch(plant, 0.2)
    out = measurement_buffers(N_BATCH, 3)
    plant.measure(out, 2, np.ones(N_BATCH, dtype=bool))
    om, vx, vy = plant.eta.T
    np.testing.assert_array_equal(out["q"][:, 2], plant.q)
    np.testing.assert_array_equal(out["eta"][:, 2], plant.eta)
    np.testing.assert_allclose(out["p_ix"][:, 2], -vy / om, rtol=1e-15)
    np.testing.assert_allclose(out["wheel_vy"][:, 2], vy[:, None] + om[:, None] * GEO_ASYM.wheel_x)
    side = np.array([-1.0, -1.0, 1.0, 1.0])
    np.testing.assert_allclose(
        out["wheel_speed"][:, 2] * GEO_ASYM.r, vx[:, None] + side * GEO_ASYM.c * om[:, None]
    )
    np.testing.assert_array_equal(out["wheel_slip"][:, 2], 0.0)
    np.testing.assert_allclose(out["wheel_normal"][:, 2].sum(axis=1), GEO_ASYM.m * GEO_ASYM.g)
    np.testing.assert_array_equal(out["mu"][:, 2], MU_ROWS)
    xy = plant.wheel_contact_xy()
    np.testing.assert_array_equal(out["wheel_xy"][:, 2], xy)
    for i in range(N_BATCH):  # each contact at its body offset from the COM, rotated by theta
        th = plant.q[i, 0]
        rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
        body = (xy[i] - plant.q[i, 1:]) @ rot
        np.testing.assert_allclose(body[:, 0], GEO_ASYM.wheel_x, atol=1e-14)
        np.testing.assert_allclose(body[:, 1], GEO_ASYM.wheel_y, atol=1e-14)
    np.testing.assert_array_equal(out["q"][:, :2], 0.0)  # the other rows untouched
    assert isinstance(plant, BatchPlant)
    with pytest.raises(InputError, match=r"out\['mu'\] must be a float64 array of shape"):
        plant.measure({**out, "mu": np.zeros((N_BATCH, 3, 3))}, 0, np.ones(N_BATCH, dtype=bool))
    with pytest.raises(InputError, match="row 3 < S"):
        plant.measure(out, 3, np.ones(N_BATCH, dtype=bool))


def test_batch_wheel_speeds_are_the_rolling_formula_bit_for_bit():
    """The kinematic wheel speeds are (v_x - c omega) / r on the left, (v_x + c omega) / r on the
    right, exactly (one kernel, ``plant_base.rolling_speeds``, shared with the MuJoCo reset and the
    reduced model)."""
    plant = IdealBatchPlant(GEO_ASYM, dt=1e-3, mu=MU_ROWS, n=N_BATCH)
    run_batch(plant, 0.05)
    om, vx = plant.eta[:, 0], plant.eta[:, 1]
    c, r = GEO_ASYM.c, GEO_ASYM.r
    left, right = (vx - c * om) / r, (vx + c * om) / r
    want = np.column_stack([left, left, right, right])
    assert plant.wheel_speed.tobytes() == want.tobytes()
    for i in range(N_BATCH):
        assert rolling_speeds(vx[i], om[i], c, r) == (left[i], right[i])


def test_batch_bad_input_names_the_robot():
    plant = IdealBatchPlant(GEO, dt=1e-3, mu=0.7, n=3)
    every = np.ones(3, dtype=bool)
    with pytest.raises(InputError, match=r"mu\[2\] \(wheel 3\) of robot 1 must be finite and > 0"):
        plant.set_friction([[0.7] * 4, [0.7, 0.7, 0.0, 0.7], [0.7] * 4])
    with pytest.raises(InputError, match=r"of robot 2 must be finite, got \[nan, 1.0\]"):
        plant.set_velocity(np.array([[1.0, 1.0], [1.0, 1.0], [np.nan, 1.0]]), every)
    np.testing.assert_array_equal(plant.eta[:, :2], 0.0)  # nothing applied
    with pytest.raises(InputError, match=r"shape \(3, 2\)"):
        plant.set_velocity(np.zeros((2, 2)), every)
    for ragged in ([[1.0, 1.0], [1.0], [1.0, 1.0]], [[1.0, 1.0]] * 2, "fast"):  # not (3, 2) floats
        with pytest.raises(InputError, match=r"velocity command must") as info:
            plant.set_velocity(ragged, every)
        assert "\n" not in str(info.value)
    np.testing.assert_array_equal(plant.eta[:, :2], 0.0)  # nothing applied
    with pytest.raises(InputError, match=r"active must be an \(3,\) bool array"):
        plant.step(np.ones(3))
    with pytest.raises(InputError, match=r"pose q must have shape \(3, 3\)"):
        plant.reset(np.zeros((2, 3)))
    with pytest.raises(InputError, match=r"eta\[2\] = 0.1 of robot 1"):
        UnicycleBatchPlant(GEO, dt=1e-3, mu=0.7, n=2).reset(
            np.zeros((2, 3)), [[0, 0, 0], [0, 0, 0.1]]
        )

"""Reference generators: analytic derivatives, shapes, waypoint limits, the join and the YAML factory."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from offboard.config import ConfigError, Section
from offboard.trajectory import (
    Circle, FigureEight, Helix, Hover, Joined, JoinSpec, PaperTrajectory, Trajectory, Waypoint, WaypointPath,
    default_join_time, join_section, make_trajectory, smoothstep7, smoothstep9, with_join, wrap_angle,
)
from offboard.trajectory.waypoints import A_PEAK, V_PEAK

FIELDS = ("p", "v", "a", "j", "s")
SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _waypoint_path() -> WaypointPath:
    return WaypointPath(
        [Waypoint((0, 0, -2), yaw=0.0, hold=1.0), Waypoint((6, 0, -2), yaw=math.radians(170)),
         Waypoint((6, 4, -5), yaw=math.radians(-170), hold=0.5, speed=1.5), Waypoint((6, 4, -5), yaw=2.0),
         Waypoint((0, 0, -2))],
        max_speed=4.0, max_acc=3.0)


TRAJECTORIES = {
    "paper": PaperTrajectory,
    "helix_tangent_cw": lambda: Helix(2.0, period=10.0, climb_rate=0.3, center=(1, -1, -2), phase=0.7,
                                      yaw="tangent"),
    "helix_tangent_ccw_fast": lambda: Helix(1.5, angular_rate=2.5, climb_rate=-0.2, center=(0, 0, -5),
                                            clockwise=False, yaw="tangent"),
    "helix_fixed_yaw": lambda: Helix(3.0, period=7.0, climb_rate=1.0, center=(0, 0, -2), yaw=0.4),
    "circle_tangent": lambda: Circle(2.5, speed=3.0, center=(1, 2), altitude=3.0, yaw="tangent"),
    "circle_fixed": lambda: Circle(2.5, period=6.0, center=(1, 2, -3), clockwise=False, yaw=-1.0),
    "eight_gerono_tangent": lambda: FigureEight(6.0, 3.0, 12.0, altitude=2.0, phase=0.3, yaw="tangent"),
    "eight_bernoulli_tangent": lambda: FigureEight(8.0, 2.0, 9.0, shape="bernoulli", center=(0, 0, -2),
                                                   yaw="tangent"),
    "eight_bernoulli_fixed": lambda: FigureEight(4.0, 4.0, 10.0, shape="bernoulli", altitude=2.0, yaw=1.0),
    "hover": lambda: Hover((1, 2, -3), yaw=0.5),
    "waypoints": _waypoint_path,
    "joined_paper": lambda: Joined(PaperTrajectory(), (1.0, -2.0, 0.5), 3.0, 3.0),
    "joined_helix_tangent": lambda: Joined(Helix(2.0, period=8.0, climb_rate=0.3, center=(0, 0, -2),
                                                 yaw="tangent"), (4, 4, 0), -2.5, 5.0),
    "joined_bernoulli": lambda: Joined(FigureEight(6.0, 3.0, 10.0, shape="bernoulli", altitude=2.0,
                                                   yaw="tangent"), (0, 0, 0), 3.0, 4.0),
    "joined_waypoints": lambda: Joined(_waypoint_path(), (-1, 1, 0), 1.0, 2.0),
}


def _knots(traj: Trajectory) -> list[float]:
    """Times where some derivative up to snap may be discontinuous (finite differences must avoid them)."""
    ks = [traj.duration] if math.isfinite(traj.duration) else []
    if isinstance(traj, WaypointPath):
        ks += list(traj._starts)
    if isinstance(traj, Joined):
        ks += [traj.t_join] + _knots(traj.traj)
    return ks


def _close(fd, exact, rtol=1e-6):
    fd, exact = np.atleast_1d(fd), np.atleast_1d(exact)
    scale = 1.0 + max(np.max(np.abs(exact)), np.max(np.abs(fd)))
    return np.max(np.abs(fd - exact)) <= rtol * scale


# -- derivatives ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(TRAJECTORIES))
@SETTINGS
@given(t=st.floats(min_value=1e-3, max_value=25.0))
def test_derivatives_match_finite_differences(name, t):
    traj = TRAJECTORIES[name]()
    h = 1e-5
    assume(all(abs(t - k) > 3 * h for k in _knots(traj)))
    lo, mid, hi = traj.sample(t - h), traj.sample(t), traj.sample(t + h)
    for low, high in zip(FIELDS, FIELDS[1:]):
        fd = (getattr(hi, low) - getattr(lo, low)) / (2 * h)
        assert _close(fd, getattr(mid, high)), (name, t, high, fd, getattr(mid, high))
    assert _close((hi.yaw - lo.yaw) / (2 * h), mid.yaw_rate), (name, t, "yaw_rate")
    assert _close((hi.yaw_rate - lo.yaw_rate) / (2 * h), mid.yaw_acc), (name, t, "yaw_acc")


@pytest.mark.parametrize("name", sorted(TRAJECTORIES))
def test_yaw_is_continuous_and_fields_are_finite(name):
    traj = TRAJECTORIES[name]()
    ts = np.arange(0.0, 25.0, 0.01)
    refs = [traj.sample(t) for t in ts]
    yaw = np.array([r.yaw for r in refs])
    rate = np.array([r.yaw_rate for r in refs])
    jumps = np.abs(np.diff(yaw))
    assert np.all(jumps <= 0.01 * np.maximum(np.abs(rate[:-1]), np.abs(rate[1:])) + 1e-3 + 1e-9), name
    for r in refs:
        assert all(getattr(r, f).shape == (3,) and np.all(np.isfinite(getattr(r, f))) for f in FIELDS)


@pytest.mark.parametrize("name", [n for n in TRAJECTORIES if "tangent" in n])
def test_tangent_yaw_faces_the_direction_of_travel(name):
    traj = TRAJECTORIES[name]()
    t0 = traj.t_join if isinstance(traj, Joined) else 0.0
    for t in np.linspace(t0, t0 + 20.0, 97):
        r = traj.sample(t)
        assert abs(wrap_angle(r.yaw - math.atan2(r.v[1], r.v[0]))) < 1e-9


def test_before_start_and_after_end():
    p = PaperTrajectory(duration=10.0)
    r0, rm = p.sample(0.0), p.sample(-3.0)
    for f in FIELDS:
        assert np.array_equal(getattr(r0, f), getattr(rm, f))
    assert np.linalg.norm(r0.v) > 8.0  # the t=0 sample keeps its derivatives
    end, later = p.sample(10.0), p.sample(1e6)
    assert np.allclose(end.p, [-5 * math.sin(5 * math.pi), 2.5 * math.sin(5 * math.pi), -5.0])
    for r in (end, later):
        assert np.allclose(r.p, end.p) and all(not getattr(r, f).any() for f in FIELDS[1:])
        assert r.yaw_rate == 0.0 and r.yaw_acc == 0.0
    assert PaperTrajectory().duration == math.inf and Circle(1, period=5, altitude=2).duration == math.inf
    h = Hover((1, 2, -3), yaw=0.3, duration=5.0)
    assert np.array_equal(h.sample(7.0).p, [1, 2, -3]) and h.sample(7.0).yaw == 0.3
    assert np.array_equal(h.initial_position(), [1, 2, -3])
    with pytest.raises(ValueError):
        p.sample(float("nan"))


# -- the paper's reference and the shapes -----------------------------------------------------------------------
@SETTINGS
@given(t=st.floats(min_value=0.0, max_value=100.0))
def test_paper_matches_the_printed_formula(t):
    r = PaperTrajectory().sample(t)
    w = math.pi / 2
    assert np.allclose(r.p, [-5 * math.sin(w * t), 2.5 * math.sin(w * t), -0.5 * t], rtol=0, atol=1e-12)
    assert np.allclose(r.v, [-5 * w * math.cos(w * t), 2.5 * w * math.cos(w * t), -0.5], rtol=0, atol=1e-12)
    assert (r.yaw, r.yaw_rate, r.yaw_acc) == (0.0, 0.0, 0.0)
    # as printed, the horizontal track is a straight line through the origin along (-2, 1)
    assert abs(r.p[0] + 2.0 * r.p[1]) < 1e-12


@SETTINGS
@given(radius=st.floats(0.2, 10), period=st.floats(1, 60), climb=st.floats(-2, 2), phase=st.floats(-4, 4),
       cw=st.booleans(), t=st.floats(0, 200))
def test_helix_has_constant_radius_and_climb_rate(radius, period, climb, phase, cw, t):
    c = np.array([3.0, -2.0, -4.0])
    traj = Helix(radius, period=period, climb_rate=climb, center=c, phase=phase, clockwise=cw)
    r = traj.sample(t)
    assert math.hypot(r.p[0] - c[0], r.p[1] - c[1]) == pytest.approx(radius, rel=1e-12)
    assert r.p[2] == pytest.approx(c[2] - climb * t, abs=1e-9)
    assert r.v[2] == -climb and r.a[2] == 0.0 and r.j[2] == 0.0 and r.s[2] == 0.0
    assert math.hypot(r.v[0], r.v[1]) == pytest.approx(2 * math.pi * radius / period, rel=1e-12)
    # it really turns: the angle about the axis advances at 2 pi / period in the chosen sense
    ang = math.atan2(r.p[1] - c[1], r.p[0] - c[0])
    expect = phase + (1 if cw else -1) * 2 * math.pi * t / period
    assert abs(wrap_angle(ang - expect)) < 1e-6


def test_circle_speed_and_figure_eight_extent():
    circ = Circle(2.0, speed=3.0, altitude=5.0)
    r = circ.sample(1.234)
    assert np.linalg.norm(r.v) == pytest.approx(3.0) and r.p[2] == -5.0
    for shape in ("gerono", "bernoulli"):
        f8 = FigureEight(6.0, 3.0, 10.0, shape=shape, center=(1, 1, -2))
        ps = np.array([f8.sample(t).p for t in np.linspace(0, 10, 4001)])
        assert np.allclose(ps.max(axis=0) - ps.min(axis=0), [6.0, 3.0, 0.0], atol=1e-3)
        assert np.allclose(f8.sample(0.0).p, f8.sample(10.0).p)  # periodic
        assert np.linalg.norm(ps - [1, 1, -2], axis=1).min() < 1e-2  # crosses its centre


# -- waypoints --------------------------------------------------------------------------------------------------
def test_peak_factors_of_the_septic():
    u = np.linspace(0.0, 1.0, 200001)
    vals = [smoothstep7(x) for x in (0.0, 1.0)]
    assert vals[0] == (0.0, 0.0, 0.0, 0.0, 840.0) and vals[1][:4] == (1.0, 0.0, 0.0, 0.0)
    w = u * (1 - u)
    assert np.max(140 * w ** 3) == pytest.approx(V_PEAK, rel=1e-12)
    assert np.max(np.abs(420 * w ** 2 * (1 - 2 * u))) == pytest.approx(A_PEAK, rel=1e-8)
    coeffs = np.polynomial.Polynomial([0, 0, 0, 0, 35, -84, 70, -20])
    for k in range(5):
        assert np.allclose([smoothstep7(x)[k] for x in u[::5000]], coeffs.deriv(k)(u[::5000]), atol=1e-9)
    coeffs9 = np.polynomial.Polynomial([0, 0, 0, 0, 0, 126, -420, 540, -315, 70])
    for k in range(5):
        assert np.allclose([smoothstep9(x)[k] for x in u[::5000]], coeffs9.deriv(k)(u[::5000]), atol=1e-9)
    assert smoothstep9(0.0) == (0.0,) * 5 and smoothstep9(1.0) == (1.0, 0.0, 0.0, 0.0, 0.0)


def _dense(traj, t0, t1, n=1500):
    refs = [traj.sample(t) for t in np.linspace(t0, t1, n)]
    return (max(np.linalg.norm(r.v) for r in refs), max(np.linalg.norm(r.a) for r in refs),
            max(abs(r.yaw_rate) for r in refs))


point = st.tuples(*[st.floats(-10, 10)] * 3)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(pts=st.lists(point, min_size=2, max_size=4), yaws=st.lists(st.floats(-4, 4) | st.none(), min_size=4,
       max_size=4), holds=st.lists(st.floats(0, 2), min_size=4, max_size=4), vmax=st.floats(0.5, 8),
       amax=st.floats(0.5, 6), slow=st.booleans())
def test_waypoints_pass_at_rest_and_respect_limits(pts, yaws, holds, vmax, amax, slow):
    wps = [Waypoint(p, yaws[i], holds[i], 0.5 * vmax if (slow and i == 1) else None) for i, p in enumerate(pts)]
    path = WaypointPath(wps, vmax, amax)
    assert path.sample(0.0).yaw == path.yaws[0]
    for i, p in enumerate(pts):
        for t in (path.arrival_times[i], path.departure_times[i]):
            r = path.sample(t)
            assert np.allclose(r.p, p, rtol=0, atol=1e-9)
            assert np.allclose(np.concatenate([r.v, r.a, r.j]), 0.0, atol=1e-9)
            assert r.yaw_rate == pytest.approx(0.0, abs=1e-9)
            if yaws[i] is not None:
                assert abs(wrap_angle(r.yaw - yaws[i])) < 1e-9
    for i in range(1, len(pts)):  # each leg: limits respected, and the binding one is attained (tight factors)
        t0, t1 = path.departure_times[i - 1], path.arrival_times[i]
        if t1 <= t0:
            continue
        L = float(np.linalg.norm(np.subtract(pts[i], pts[i - 1])))
        v_leg = wps[i].speed or vmax
        peak_v, peak_a, peak_yr = _dense(path, t0, t1)
        assert peak_v <= v_leg * (1 + 1e-9) and peak_a <= amax * (1 + 1e-9)
        assert peak_yr <= path.max_yaw_rate * (1 + 1e-9)
        T = t1 - t0
        assert abs(dy := path.yaws[i] - path.yaws[i - 1]) <= math.pi + 1e-12  # shortest way round
        if T == pytest.approx(V_PEAK * L / v_leg) and L > 0:
            assert peak_v >= v_leg * (1 - 1e-4)
        elif T == pytest.approx(math.sqrt(A_PEAK * L / amax)) and L > 0:
            assert peak_a >= amax * (1 - 1e-3)
        elif T == pytest.approx(V_PEAK * abs(dy) / path.max_yaw_rate):
            assert peak_yr >= path.max_yaw_rate * (1 - 1e-4)
    end = path.sample(path.duration + 1.0)
    assert np.array_equal(end.p, pts[-1]) and not end.v.any()


def test_waypoint_yaw_takes_the_short_way_and_duplicate_points_turn_in_place():
    path = _waypoint_path()
    # 170 deg -> -170 deg is a 20 deg turn, not 340
    assert path.yaws[2] - path.yaws[1] == pytest.approx(math.radians(20))
    assert path.leg_times[2] > 0 and path.leg_times[3] > 0  # leg 3 is a pure yaw turn at (6, 4, -5)
    mid = path.sample(0.5 * (path.departure_times[2] + path.arrival_times[3]))
    assert np.allclose(mid.p, [6, 4, -5]) and mid.yaw_rate != 0.0


# -- join -------------------------------------------------------------------------------------------------------
def _join_cases():
    return {
        "paper": PaperTrajectory(),
        "helix": Helix(2.0, period=8.0, climb_rate=0.3, center=(0, 0, -2), yaw="tangent"),
        "bernoulli": FigureEight(6.0, 3.0, 10.0, shape="bernoulli", altitude=2.0, yaw="tangent"),
        "waypoints": _waypoint_path(),
    }


@pytest.mark.parametrize("name", sorted(_join_cases()))
@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(p0=point, yaw0=st.floats(-10, 10), t_join=st.floats(0.3, 8.0))
def test_join_starts_at_rest_at_p0_and_becomes_the_trajectory(name, p0, yaw0, t_join):
    traj = _join_cases()[name]
    jt = Joined(traj, p0, yaw0, t_join)
    r0 = jt.sample(0.0)
    assert np.array_equal(r0.p, np.asarray(p0, dtype=float)) and r0.yaw == yaw0
    assert all(not getattr(r0, f).any() for f in FIELDS[1:]) and r0.yaw_rate == 0.0 and r0.yaw_acc == 0.0
    assert np.array_equal(jt.sample(-1.0).p, r0.p)
    assert abs(traj.sample(0.0).yaw + jt.yaw_shift - yaw0) <= math.pi + 1e-9  # shortest initial turn
    for t in (t_join, t_join + 0.37, t_join + 5.0):
        a, b = jt.sample(t), traj.sample(t)
        assert all(np.array_equal(getattr(a, f), getattr(b, f)) for f in FIELDS)
        assert abs(wrap_angle(a.yaw - b.yaw)) < 1e-9 and a.yaw_rate == b.yaw_rate and a.yaw_acc == b.yaw_acc
    # continuity of p..s (and yaw..yaw_acc) at t_join: the gap to the trajectory closes as t -> t_join from
    # below (it is O(t_join - t) for snap, the highest-order term)
    def gaps(eps):
        a, b = jt.sample(t_join - eps), traj.sample(t_join - eps)
        return [np.max(np.abs(getattr(a, f) - getattr(b, f))) for f in FIELDS] + [
            abs(wrap_angle(a.yaw - b.yaw)), abs(a.yaw_rate - b.yaw_rate), abs(a.yaw_acc - b.yaw_acc)]

    scale = 1.0 + max(np.max(np.abs(getattr(traj.sample(t_join), f))) for f in FIELDS) + np.max(np.abs(p0))
    for far, near in zip(gaps(1e-5), gaps(1e-8)):
        assert near <= 2e-3 * far + 1e-9 * scale, (far, near)


def test_join_absorbs_the_start_velocity():
    paper = PaperTrajectory()
    assert np.linalg.norm(paper.sample(0.0).v) > 8.0
    jt = Joined(paper, paper.initial_position(), 0.0, 2.0)
    assert not jt.sample(0.0).v.any()
    assert np.linalg.norm(jt.sample(1e-3).v) < 1e-6


def _check_join_limits(traj, p0, vmax, amax, overshoot=0.1):
    T = default_join_time(traj, p0, vmax, amax)
    jt = Joined(traj, p0, 0.0, T)
    ts = np.arange(0.0, T, 5e-4)
    refs = [jt.sample(t) for t in ts]
    own = [traj.sample(t) for t in ts]
    v_lim = max(vmax, (1 + overshoot) * max(np.linalg.norm(r.v) for r in own))
    a_lim = max(amax, (1 + overshoot) * max(np.linalg.norm(r.a) for r in own))
    assert max(np.linalg.norm(r.v) for r in refs) <= v_lim
    assert max(np.linalg.norm(r.a) for r in refs) <= a_lim
    return T, jt


def test_default_join_time_respects_the_limits():
    helix = Helix(2.0, period=10.0, climb_rate=0.3, center=(0, 0, -2), yaw="tangent")  # 1.26 m/s, 0.8 m/s^2
    T, jt = _check_join_limits(helix, (5.0, 5.0, 0.0), 3.0, 2.0)
    assert 1.0 < T < 30.0
    peak_v, peak_a, _ = _dense(jt, 0.0, T, 3000)
    assert peak_v <= 3.0 and peak_a <= 2.0  # the helix is within the limits: they hold as given
    T_fast, _ = _check_join_limits(helix, (5.0, 5.0, 0.0), 6.0, 6.0)
    assert T_fast < T  # looser limits give a quicker join
    _check_join_limits(_waypoint_path(), (-3.0, 2.0, 0.0), 4.0, 3.0)
    # the paper's reference exceeds 2 m/s by itself: the join stays within 10 % of its own peaks
    _check_join_limits(PaperTrajectory(), (0.0, 0.0, 0.0), 2.0, 2.0)
    with pytest.raises(ValueError, match="no join time"):
        default_join_time(Hover((0, 0, -2)), (500.0, 0.0, 0.0), 0.5, 0.5, t_max=5.0)


def test_with_join_variants():
    helix = Helix(2.0, period=10.0, center=(0, 0, -2))
    assert with_join(helix, (0, 0, 0), 0.0, None) is helix
    assert with_join(helix, (0, 0, 0), 0.0, 2.5).t_join == 2.5
    assert with_join(helix, (0, 0, 0), 0.0, JoinSpec(time_s=4.0)).t_join == 4.0
    auto = with_join(helix, (3, 0, 0), 0.0, "auto", max_speed=3.0, max_acc=2.0)
    assert auto.t_join == default_join_time(helix, (3, 0, 0), 3.0, 2.0)
    wp = _waypoint_path()  # 'auto' on a waypoint path uses the path's own limits
    assert with_join(wp, (1, 1, 0), 0.0, "auto").t_join == default_join_time(wp, (1, 1, 0), 4.0, 3.0)
    assert with_join(helix, (0, 0, 0), 0.0, {"time_s": 1.5}).t_join == 1.5  # a raw YAML mapping
    assert with_join(helix, (3, 0, 0), 0.0, {"max_speed_m_s": 3.0, "max_acc_m_s2": 2.0}).t_join == auto.t_join
    with pytest.raises(ConfigError, match="join.tme_s"):
        with_join(helix, (0, 0, 0), 0.0, {"tme_s": 1.5})
    for bad in ("soon", True):
        with pytest.raises(ValueError):
            with_join(helix, (0, 0, 0), 0.0, bad)
    with pytest.raises(ValueError):
        Joined(helix, (0, 0, 0), 0.0, 0.0)


# -- YAML factory -----------------------------------------------------------------------------------------------
def _sec(data) -> Section:
    return Section(data, "mission.yaml", "trajectory")


GOOD = [
    ({"type": "paper"}, PaperTrajectory),
    ({"type": "helix", "radius_m": 2, "period_s": 10, "climb_rate_m_s": 0.3, "center_m": [0, 0, -2],
      "yaw": "tangent"}, Helix),
    ({"type": "helix", "radius_m": 2, "angular_rate_rad_s": 0.5, "center_m": [0, 0], "altitude_m": 2,
      "direction": "ccw", "phase_deg": 90, "duration_s": 30}, Helix),
    ({"type": "circle", "radius_m": 3, "speed_m_s": 2, "altitude_m": 4, "yaw_deg": 45}, Circle),
    ({"type": "figure_eight", "width_m": 6, "height_m": 3, "period_s": 20, "shape": "bernoulli",
      "center_m": [0, 0, -3], "yaw": "tangent"}, FigureEight),
    ({"type": "hover", "position_m": [0, 0, -2], "yaw_deg": 0, "duration_s": 10}, Hover),
    ({"type": "waypoints", "max_speed_m_s": 5, "max_acc_m_s2": 4, "join": "auto",
      "waypoints": [{"position_m": [0, 0, -2], "yaw_deg": 0, "hold_s": 1},
                    {"position_m": [5, 0, -2], "speed_m_s": 2}, {"position_m": [5, 5, -2], "yaw_deg": 90}]},
     WaypointPath),
]


@pytest.mark.parametrize("data,cls", GOOD)
def test_factory_builds_each_type(data, cls):
    traj = make_trajectory(_sec(data))
    assert type(traj) is cls
    traj.sample(0.5)


def test_factory_values():
    h = make_trajectory(_sec(GOOD[2][0]))
    assert h.omega == -0.5 and h.center.tolist() == [0, 0, -2] and h.duration == 30.0
    assert h.phase == pytest.approx(math.pi / 2)
    c = make_trajectory(_sec(GOOD[3][0]))
    assert c.yaw == pytest.approx(math.pi / 4) and c.speed == pytest.approx(2.0)
    w = make_trajectory(_sec(GOOD[6][0]))
    assert w.yaws[1] == 0.0 and w.yaws[2] == pytest.approx(math.pi / 2)  # no yaw_deg keeps the previous yaw
    assert w.leg_times[0] == pytest.approx(max(V_PEAK * 5 / 2, math.sqrt(A_PEAK * 5 / 4)))


def test_join_section():
    assert join_section(_sec({"type": "paper"})) is None
    assert join_section(_sec({"type": "paper", "join": False})) is None
    assert join_section(_sec({"type": "paper", "join": "auto"})).time_s is None
    assert join_section(_sec({"type": "paper", "join": 2.5})).time_s == 2.5
    assert join_section(_sec({"type": "paper", "join": {"time_s": 3}})).time_s == 3.0
    spec = join_section(_sec({"type": "paper", "join": {"time_s": "auto", "max_speed_m_s": 9, "max_acc_m_s2": 15}}))
    assert (spec.time_s, spec.max_speed_m_s, spec.max_acc_m_s2) == (None, 9.0, 15.0)
    assert "mission.yaml: trajectory.join" in spec.where
    sec = _sec({"type": "hover", "position_m": [0, 0, -2], "join": {"max_speed_m_s": 0.01, "max_acc_m_s2": 0.01}})
    with pytest.raises(ConfigError, match=r"mission\.yaml: trajectory\.join: no join time"):
        with_join(make_trajectory(sec), (300, 0, 0), 0.0, join_section(sec))


HELIX = {"type": "helix", "radius_m": 2, "period_s": 10, "center_m": [0, 0, -2]}
CIRCLE = {"type": "circle", "radius_m": 2, "period_s": 10, "altitude_m": 2}
EIGHT = {"type": "figure_eight", "width_m": 6, "height_m": 3, "period_s": 20, "altitude_m": 2}
WPS = {"type": "waypoints", "max_speed_m_s": 5, "max_acc_m_s2": 4,
       "waypoints": [{"position_m": [0, 0, -2]}, {"position_m": [5, 0, -2]}]}


def _wps(**changes):
    d = {**WPS, "waypoints": [dict(w) for w in WPS["waypoints"]]}
    for k, v in changes.items():
        if k.startswith("wp"):
            i, key = int(k[2]), k[4:]
            d["waypoints"][i][key] = v
        else:
            d[k] = v
    return d


BAD = [
    ({"type": "spiral"}, "trajectory.type"),
    ({}, "trajectory.type"),
    ({**HELIX, "colour": "red"}, "trajectory.colour"),
    ({**HELIX, "radius_m": -2}, "trajectory.radius_m"),
    ({**HELIX, "radius_m": "big"}, "trajectory.radius_m"),
    ({k: v for k, v in HELIX.items() if k != "period_s"}, "trajectory.period_s"),
    ({**HELIX, "angular_rate_rad_s": 1.0}, "trajectory.angular_rate_rad_s"),
    ({**HELIX, "direction": "up"}, "trajectory.direction"),
    ({**HELIX, "center_m": [0, 0, 0, 0]}, "trajectory.center_m"),
    ({**HELIX, "duration_s": 0}, "trajectory.duration_s"),
    ({k: v for k, v in CIRCLE.items() if k != "altitude_m"}, "trajectory.altitude_m"),
    ({**CIRCLE, "center_m": [0, 0, -2]}, "trajectory.altitude_m"),
    ({**CIRCLE, "center_m": [0, "x"]}, "trajectory.center_m[1]"),
    ({**CIRCLE, "speed_m_s": 2}, "trajectory.speed_m_s"),
    ({**CIRCLE, "yaw": "sideways"}, "trajectory.yaw"),
    ({**CIRCLE, "yaw": "tangent", "yaw_deg": 3}, "trajectory.yaw_deg"),
    ({**CIRCLE, "yaw_deg": "north"}, "trajectory.yaw_deg"),
    ({**EIGHT, "shape": "trefoil"}, "trajectory.shape"),
    ({k: v for k, v in EIGHT.items() if k != "height_m"}, "trajectory.height_m"),
    ({"type": "hover", "position_m": [0, 0]}, "trajectory.position_m"),
    ({"type": "hover"}, "trajectory.position_m"),
    ({"type": "hover", "position_m": [0, 0, -2], "yaw": "tangent"}, "trajectory.yaw"),
    ({"type": "paper", "radius_m": 3}, "trajectory.radius_m"),
    (_wps(waypoints=[]), "trajectory.waypoints"),
    (_wps(waypoints="a,b"), "trajectory.waypoints"),
    ({k: v for k, v in WPS.items() if k != "max_acc_m_s2"}, "trajectory.max_acc_m_s2"),
    (_wps(max_speed_m_s=0), "trajectory.max_speed_m_s"),
    (_wps(speed_m_s=9), "trajectory.speed_m_s"),
    (_wps(duration_s=3), "trajectory.duration_s"),
    (_wps(wp1_hed=3), "trajectory.waypoints[1].hed"),
    (_wps(wp0_position_m=[1, 2]), "trajectory.waypoints[0].position_m"),
    (_wps(wp1_hold_s=-1), "trajectory.waypoints[1].hold_s"),
    (_wps(wp0_speed_m_s=1), "trajectory.waypoints[0].speed_m_s"),
    (_wps(wp1_speed_m_s=7), "trajectory.waypoints[1].speed_m_s"),
    (_wps(wp1_yaw_deg=[1]), "trajectory.waypoints[1].yaw_deg"),
    ({**WPS, "waypoints": [{"position_m": [0, 0, 0]}, 5]}, "trajectory.waypoints[1]"),
]
BAD_JOIN = [
    ("soon", "trajectory.join"),
    (-1, "trajectory.join"),
    (True, "trajectory.join"),
    ({"time_s": -1}, "trajectory.join.time_s"),
    ({"time_s": "later"}, "trajectory.join.time_s"),
    ({"tme_s": 3}, "trajectory.join.tme_s"),
    ({"time_s": 3, "max_speed_m_s": 2}, "trajectory.join.max_speed_m_s"),
    ({"max_acc_m_s2": -2}, "trajectory.join.max_acc_m_s2"),
]


@pytest.mark.parametrize("data,field", BAD)
def test_broken_sections_name_file_and_field(data, field):
    with pytest.raises(ConfigError) as exc:
        make_trajectory(_sec(data))
    assert str(exc.value).startswith(f"mission.yaml: {field}:"), str(exc.value)


@pytest.mark.parametrize("join,field", BAD_JOIN)
def test_broken_join_names_file_and_field(join, field):
    with pytest.raises(ConfigError) as exc:
        join_section(_sec({"type": "paper", "join": join}))
    assert str(exc.value).startswith(f"mission.yaml: {field}:"), str(exc.value)

"""The baseline controllers (PID, backstepping, geometric) behind the Controller interface, on an ideal plant.

The controllers are told the NOMINAL (wrong) parameters m = 3.0 kg, I = 0.039 kg m^2; the plant has the true
m = 3.5 kg, I = 0.045 kg m^2, g = 9.8.  Rates output is closed with an ideal first-order rate loop (tau = 0.03 s).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from offboard.config import ConfigError, Section
from offboard.control.backstepping import Backstepping, BacksteppingGains
from offboard.control.base import Command, ControllerSetup, Limits
from offboard.control.geometric import Geometric, GeometricGains
from offboard.control.pid import PID, PIDGains
from offboard.math.rotations import quat_from_euler, quat_from_yaw, quat_to_euler, tilt_angle
from offboard.state import Reference, VehicleState

try:  # tests/unit as a package or as a plain directory on sys.path
    from ._ideal_plant import IdealPlant, simulate
except ImportError:
    from _ideal_plant import IdealPlant, simulate

M_NOM, I_NOM, M_TRUE, I_TRUE, G = 3.0, 0.039, 3.5, 0.045, 9.8
DT = 1e-3
CONTROLLERS = [PID, Backstepping, Geometric]
GAINS = {PID: PIDGains, Backstepping: BacksteppingGains, Geometric: GeometricGains}
OUTPUTS = ["torque", "rates"]
P_D = np.array([0.5, -0.3, -2.0])


def make_setup(output="torque", limits=Limits()):
    return ControllerSetup(output=output, rate_hz=1.0 / DT, nominal_mass_kg=M_NOM,
                           nominal_inertia_kg_m2=(I_NOM,) * 3, gravity_m_s2=G, mass_bounds_kg=(2.0, 5.0),
                           inertia_bounds_kg_m2=(0.02, 0.08), limits=limits)


def true_plant(**kw):
    return IdealPlant(m=M_TRUE, inertia=(I_TRUE,) * 3, g=G, tau_rate=0.03, **kw)


ids = [c.name for c in CONTROLLERS]


# ------------------------------------------------------------------------------------------ the test plant
def test_ideal_plant_free_fall_and_hover():
    pl = IdealPlant(m=2.0, g=9.8)
    st = pl.state()
    z3 = np.zeros(3)
    for _ in range(100):
        pl.step(Command.make(0.0, 0.0, torque=z3, q_d=st.q), 0.01)
    assert pl.state().v[2] == pytest.approx(9.8, rel=1e-9)  # NED: falls along +z
    pl = IdealPlant(m=2.0, g=9.8)
    for _ in range(100):
        pl.step(Command.make(0.0, 2.0 * 9.8, torque=z3, q_d=st.q), 0.01)
    assert np.allclose(pl.state().p, 0.0, atol=1e-12)


# ------------------------------------------------------------------------------------- closed-loop hovering
@pytest.mark.parametrize("output", OUTPUTS)
@pytest.mark.parametrize("cls", CONTROLLERS, ids=ids)
def test_converges_to_setpoint_from_1m_offset_with_wrong_mass(cls, output):
    ctl = cls(make_setup(output))
    offset = np.array([1.0, -1.0, 1.0]) / math.sqrt(3.0)
    ref = Reference.hover(P_D)
    ts, err, states, cmds = simulate(ctl, true_plant(p0=P_D + offset), lambda t: ref, 12.0, DT)
    assert err[0] == pytest.approx(1.0)
    late = ts >= 10.0
    assert err[late].max() < 0.05, f"|e| after 10 s up to {err[late].max():.3f} m"
    # the default gains have integral action: no steady offset from the 0.5 kg mass error (without it the
    # offset would be (m - m_nom) g / stiffness, 0.024 m for the geometric defaults with k_i = 0)
    assert err[ts >= 11.5].max() < 1e-3
    assert all(c.diag.m_hat == M_NOM and np.all(c.diag.I_hat == I_NOM) for c in cmds[::500])  # never adapts
    assert not any(c.diag.adapting for c in cmds[::500])


@pytest.mark.parametrize("output", OUTPUTS)
@pytest.mark.parametrize("cls", CONTROLLERS, ids=ids)
def test_yaw_reference_1rad_converges(cls, output):
    ctl = cls(make_setup(output))
    ref = Reference.hover(P_D, yaw=1.0)
    ts, err, states, cmds = simulate(ctl, true_plant(p0=P_D), lambda t: ref, 8.0, DT)
    yaw = np.array([quat_to_euler(s.q)[2] for s in states])
    assert abs(yaw[ts >= 5.0] - 1.0).max() < 0.01
    assert err.max() < 0.05  # turning on the spot does not throw the position off
    assert quat_to_euler(cmds[-1].q_d)[2] == pytest.approx(1.0, abs=0.01)


@pytest.mark.parametrize("output", OUTPUTS)
@pytest.mark.parametrize("cls", CONTROLLERS, ids=ids)
def test_exact_hover_gives_nominal_hover_thrust(cls, output):
    for yaw in (0.0, 1.0):
        ctl = cls(make_setup(output))
        st = VehicleState.make(p=P_D, q=quat_from_yaw(yaw))
        cmd = ctl.update(0.0, st, Reference.hover(P_D, yaw=yaw))
        assert cmd.thrust_n == pytest.approx(M_NOM * G, rel=1e-12)
        u = cmd.torque if output == "torque" else cmd.rates
        assert (cmd.rates is None) == (output == "torque") and (cmd.torque is None) == (output == "rates")
        assert np.allclose(u, 0.0, atol=1e-12)
        assert abs(abs(np.dot(cmd.q_d, quat_from_yaw(yaw))) - 1.0) < 1e-12
        d = cmd.diag
        assert np.allclose(d.e, 0.0) and np.allclose(d.S, 0.0) and np.allclose(d.X, 0.0, atol=1e-12)
        assert d.q_err[3] == pytest.approx(1.0) and np.allclose(d.F, [0.0, 0.0, M_NOM * G])
        assert not (d.thrust_sat or d.tilt_sat or d.rate_sat or d.torque_sat)


# exact model (nominal = true), the paper's fast reference: checks the feed-forward (jets, Omega_d, Omega_d_dot)
# (measured: PID 1.0e-3 / 1.3e-2, backstepping and geometric 8.7e-5 / 1.8e-3; a sign error in the snap term of
# F_ddot alone raises the geometric torque-mode error to 4.7e-4)
TRACK_TOL = {(PID, "torque"): 2e-3, (PID, "rates"): 2.5e-2, (Backstepping, "torque"): 2e-4,
             (Backstepping, "rates"): 3e-3, (Geometric, "torque"): 2e-4, (Geometric, "rates"): 3e-3}


def paper_ref(t):
    w = math.pi / 2
    s, c = math.sin(w * t), math.cos(w * t)
    A = np.array([-5.0, 2.5, 0.0])
    return Reference(p=A * s + np.array([0, 0, -0.5 * t]), v=A * w * c + np.array([0, 0, -0.5]), a=-A * w * w * s,
                     j=-A * w ** 3 * c, s=A * w ** 4 * s)


@pytest.mark.parametrize("output", OUTPUTS)
@pytest.mark.parametrize("cls", CONTROLLERS, ids=ids)
def test_tracks_paper_reference_with_exact_model(cls, output):
    ctl = cls(make_setup(output))
    pl = IdealPlant(m=M_NOM, inertia=(I_NOM,) * 3, g=G, tau_rate=0.03, p0=(0.2, -0.1, 0.1))
    ts, err, _, _ = simulate(ctl, pl, paper_ref, 10.0, DT)
    assert err[ts >= 7.0].max() < TRACK_TOL[(cls, output)]


# ------------------------------------------------------------------------------------------------ gains
@pytest.mark.parametrize("cls", CONTROLLERS, ids=ids)
def test_unknown_gain_key_raises_config_error_naming_it(cls):
    sec = Section({"k_bogus_gain": 1.0}, "test.yaml", "controller.gains")
    with pytest.raises(ConfigError, match="k_bogus_gain"):
        cls(make_setup(), sec)
    with pytest.raises(ConfigError, match="k_bogus_gain"):
        GAINS[cls].from_section(sec)


@pytest.mark.parametrize("cls,key,bad", [(PID, "vel_i", -1.0), (PID, "pos_p", 0.0), (PID, "att_p", [1, 2]),
                                         (Backstepping, "c1", -3.0), (Backstepping, "lam", "x"),
                                         (Geometric, "k_x", 0.0), (Geometric, "k_i", -1.0)])
def test_invalid_gain_value_raises_config_error(cls, key, bad):
    with pytest.raises(ConfigError, match=key):
        cls(make_setup(), Section({key: bad}, "test.yaml", "controller.gains"))


def test_gains_from_section_and_frozen():
    g = PIDGains.from_section(Section({"pos_p": 1.5, "vel_i": [1, 2, 3]}, "t.yaml"))
    assert g.pos_p == (1.5, 1.5, 1.5) and g.vel_i == (1.0, 2.0, 3.0) and g.vel_p == PIDGains().vel_p
    b = BacksteppingGains.from_section(Section({"c1": 2.0, "lam": 0}, "t.yaml"))
    assert b.c1 == 2.0 and b.lam == 0.0 and b.c2 == BacksteppingGains().c2
    e = GeometricGains.from_section(Section({"k_R": 5.0}, "t.yaml"))
    assert e.k_R == 5.0 and GeometricGains.from_section(None) == GeometricGains()
    for obj, field in ((g, "pos_p"), (b, "c1"), (e, "k_R")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(obj, field, 1.0)
    assert {PID.name, Backstepping.name, Geometric.name} == {"pid", "backstepping", "geometric"}


# ------------------------------------------------------------------------------------------- saturation
@pytest.mark.parametrize("output", OUTPUTS)
@pytest.mark.parametrize("cls", CONTROLLERS, ids=ids)
def test_thrust_and_tilt_limits_bite_and_are_flagged(cls, output):
    ctl = cls(make_setup(output, Limits(thrust_n=(0.0, 20.0))))
    cmd = ctl.update(0.0, VehicleState.make(p=P_D), Reference.hover(P_D))
    assert cmd.thrust_n == pytest.approx(20.0) and cmd.diag.thrust_sat and not cmd.diag.tilt_sat
    tilt = math.radians(10.0)
    ctl = cls(make_setup(output, Limits(tilt_max_rad=tilt)))
    cmd = ctl.update(0.0, VehicleState.make(p=P_D + [5.0, 0.0, 0.0]), Reference.hover(P_D))
    assert cmd.diag.tilt_sat and not cmd.diag.thrust_sat
    assert tilt_angle(cmd.q_d) == pytest.approx(tilt, abs=1e-9)


@pytest.mark.parametrize("cls", CONTROLLERS, ids=ids)
def test_rate_limit_bites_and_is_flagged(cls):
    ctl = cls(make_setup("rates", Limits(rate_max_rad_s=(0.1, 0.2, 0.3))))
    st = VehicleState.make(p=P_D, q=quat_from_euler(0.5, -0.4, 0.6))
    cmd = ctl.update(0.0, st, Reference.hover(P_D))
    free = cls(make_setup("rates", Limits())).update(0.0, st, Reference.hover(P_D))
    assert cmd.diag.rate_sat and not cmd.diag.torque_sat
    r, f = np.abs(cmd.rates), free.rates
    assert r[0] <= 0.1 + 1e-12 and r[1] <= 0.2 + 1e-12 and r[2] == pytest.approx(0.3)
    assert max(r[0] / 0.1, r[1] / 0.2) == pytest.approx(1.0)  # the binding axis is at its limit
    # roll and pitch are scaled together: the direction of the tilt demand is kept
    np.testing.assert_allclose(cmd.rates[:2] / np.linalg.norm(cmd.rates[:2]), f[:2] / np.linalg.norm(f[:2]))


@pytest.mark.parametrize("cls", CONTROLLERS, ids=ids)
def test_torque_limit_bites_and_is_flagged(cls):
    ctl = cls(make_setup("torque", Limits(torque_max_nm=(0.01, 0.02, 0.03))))
    st = VehicleState.make(p=P_D, q=quat_from_euler(0.5, -0.4, 0.6))
    cmd = ctl.update(0.0, st, Reference.hover(P_D))
    assert cmd.diag.torque_sat and not cmd.diag.rate_sat
    assert np.allclose(np.abs(cmd.torque), [0.01, 0.02, 0.03])


def _integral(ctl):
    return ctl.vel_integral if isinstance(ctl, PID) else ctl.integral


@pytest.mark.parametrize("cls", CONTROLLERS, ids=ids)
def test_integrator_frozen_while_saturated_and_clamped_otherwise(cls):
    # 1 m below the set-point (NED +z), thrust capped below hover: saturated, the integral must not wind up
    st = VehicleState.make(p=P_D + [0.0, 0.0, 1.0])
    ctl = cls(make_setup("torque", Limits(thrust_n=(0.0, 20.0))))
    for k in range(2000):
        cmd = ctl.update(k * DT, st, Reference.hover(P_D))
    assert cmd.diag.thrust_sat and np.all(_integral(ctl) == 0.0)
    # unsaturated, the same error integrates, but only up to the clamp
    ctl = cls(make_setup("torque"))
    for k in range(20000):
        ctl.update(k * DT, st, Reference.hover(P_D))
    i_z = _integral(ctl)[2]
    assert i_z != 0.0
    g = ctl.gains
    bound = {PID: lambda: g.vel_i_max, Backstepping: lambda: g.i_max / (g.c2 * g.lam),
             Geometric: lambda: g.i_max / g.k_i}[cls]()
    assert abs(i_z) == pytest.approx(bound)
    ctl.reset(st)
    assert np.all(_integral(ctl) == 0.0)


def test_pid_velocity_derivative_acts_on_measurement_not_on_error():
    gains = dataclasses.replace(PIDGains(), vel_d=(0.5, 0.5, 0.5))
    ctl = PID(make_setup("torque"), gains)
    st = VehicleState.make(p=P_D)
    F0 = ctl.update(0.0, st, Reference.hover(P_D)).diag.F.copy()
    ref = Reference.hover(P_D)
    ref.v = np.array([1.0, 0.0, 0.0])  # a set-point step: no derivative kick, only the P path
    F1 = ctl.update(DT, st, ref).diag.F
    assert F1[0] - F0[0] == pytest.approx(-M_NOM * gains.vel_p[0], rel=1e-9)
    st2 = VehicleState.make(p=P_D, v=(0.0, 0.0, 1e-3))  # a measured velocity change does feed the D term
    F2 = ctl.update(2 * DT, st2, Reference.hover(P_D)).diag.F
    assert F2[2] > F0[2] + M_NOM * gains.vel_p[2] * 1e-3 + 1e-6


# ----------------------------------------------------------------------- the torque law inverts the model
@pytest.mark.parametrize("cls", CONTROLLERS, ids=ids)
def test_torque_law_gives_the_designed_rate_error_dynamics(cls):
    """With the exact (anisotropic) inertia and a fast spin, one tiny closed-loop step must follow the design:
    backstepping z4_dot = -k_q q~ - c4 z4; geometric J e_Omega_dot = -k_R e_R - k_Omega e_Omega;
    PID (rate_i = rate_d = 0) Omega_dot = -rate_p X.  Catches a missing gyroscopic term (~100 rad/s^2 here)
    and errors in the Omega_d / Omega_d_dot feed-forward terms (Omega_d ~ 4 rad/s here)."""
    inertia = (0.02, 0.05, 0.1)
    h = 1e-5
    setup = ControllerSetup(output="torque", rate_hz=1.0 / h, nominal_mass_kg=M_NOM, nominal_inertia_kg_m2=inertia,
                            gravity_m_s2=G, mass_bounds_kg=(2.0, 5.0), inertia_bounds_kg_m2=(0.01, 0.2))
    gains = {PID: dataclasses.replace(PIDGains(), rate_i=(0.0,) * 3, rate_d=(0.0,) * 3), Backstepping: None,
             Geometric: None}[cls]
    ctl = cls(setup, gains)
    pl = IdealPlant(m=M_NOM, inertia=inertia, g=G, p0=P_D + [0.3, -0.2, 0.1], v0=(0.5, 0.2, -0.3),
                    q0=quat_from_euler(0.3, -0.2, 0.5), w0=(6.0, -5.0, 8.0))

    def ref(t):  # the paper's reference plus a fast yaw, so that Omega_d is large too
        r = paper_ref(t)
        r.yaw, r.yaw_rate, r.yaw_acc = 0.2 + 4.0 * t + t * t, 4.0 + 2.0 * t, 2.0
        return r

    c0 = ctl.update(0.0, pl.state(), ref(0.0))
    w0 = pl.state().w
    pl.step(c0, h)
    c1 = ctl.update(h, pl.state(), ref(h))
    X0, X1 = c0.diag.X, c1.diag.X
    qv, eta = c0.diag.q_err[:3], c0.diag.q_err[3]
    g = ctl.gains
    if cls is Backstepping:
        measured = (X1 - X0) / h
        predicted = -g.k_q * qv - g.c4 * X0
    elif cls is Geometric:
        measured = np.asarray(inertia) * (X1 - X0) / h
        predicted = -g.k_R * 2.0 * eta * qv - g.k_Omega * X0
    else:
        measured = (pl.state().w - w0) / h
        predicted = -np.asarray(g.rate_p) * X0
    scale = np.abs(predicted).max()
    assert np.abs(measured - predicted).max() < 2e-3 * scale + 1e-6, (measured, predicted)

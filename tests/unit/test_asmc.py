"""The ASMC in closed loop with the paper's ideal plant: Lyapunov decrease, adaptation, no unwinding, limits."""

import math
import re

import numpy as np
import pytest

from offboard.control.asmc import ASMC, P_KQ, ASMCGains, SMC
from offboard.control.base import ControllerSetup, Limits
from offboard.math.rotations import quat_from_axis_angle, quat_from_yaw
from offboard.state import Reference, VehicleState
from offboard.trajectory.paper import PaperTrajectory
from sitl_mock.params import VehicleParams
from sitl_mock.plant import Plant

TRUE = VehicleParams(name="table1", mass_kg=3.5, inertia_kg_m2=(0.045, 0.045, 0.045), gravity_m_s2=9.8)
TABLE1 = ASMCGains(c=0.2, k_s=10, k_omega=15, k_q=15, k_beta=10, gamma=2, alpha=4, gamma_d=0, gamma_drag=0)
P0 = VehicleState.make(p=(1, 3, 2))


def setup(rate_hz=1000.0, output="torque", limits=Limits(), mass=3.0, inertia=0.039):
    return ControllerSetup(output=output, rate_hz=rate_hz, nominal_mass_kg=mass,
                           nominal_inertia_kg_m2=(inertia,) * 3, gravity_m_s2=9.8, mass_bounds_kg=(2.0, 5.0),
                           inertia_bounds_kg_m2=(0.02, 0.08), limits=limits)


def lyapunov(d, gains, m=3.5, inertia=0.045, force=(0.0, 0.0, 0.0), drag=(0.0, 0.0, 0.0)):
    """V of docs/theory.md (L1) with the true mass, inertia, force disturbance [N] and drag [N s/m]."""
    qe = d.q_err
    V = (0.5 * m * d.S @ d.S + (d.m_hat - m) ** 2 / (2 * gains.gamma)
         + 0.5 * inertia * d.X @ d.X + np.sum((d.I_hat - inertia) ** 2) / (2 * gains.alpha)
         + gains.k_q * (qe[:3] @ qe[:3] + (1 - qe[3]) ** 2))
    if gains.gamma_d > 0:
        V += np.sum((d.d_hat - np.asarray(force)) ** 2) / (2 * gains.gamma_d)
    if gains.gamma_drag > 0:
        V += np.sum((d.drag_hat - np.asarray(drag)) ** 2) / (2 * gains.gamma_drag)
    return V


def fly(ctl, ref_fn, duration, initial=P0, every=None):
    """Ideal plant in torque mode; returns the list of (cmd, state) pairs (every k-th step)."""
    plant = Plant(TRUE, initial)
    dt = ctl.setup.dt
    out = []
    for k in range(int(round(duration / dt))):
        t = k * dt
        st = plant.state
        cmd = ctl.update(t, st, ref_fn(t))
        plant.step(dt, thrust_n=cmd.thrust_n, torque_nm=cmd.torque)
        if every is None or k % every == 0:
            out.append((cmd, st))
    return out


def test_lyapunov_function_is_non_increasing():
    """Table 1 gains, the printed mission, no disturbance, no saturation, 1 kHz: V never grows (NOTES.md)."""
    traj = PaperTrajectory()
    ctl = ASMC(setup(), TABLE1)
    hist = fly(ctl, traj.sample, 8.0)
    V = np.array([lyapunov(c.diag, TABLE1) for c, _ in hist])
    assert not any(c.diag.thrust_sat or c.diag.tilt_sat or c.diag.torque_sat for c, _ in hist)
    dV = np.diff(V)
    assert dV.max() <= 1e-6 * V[0], f"V increased by {dV.max():.3g} (V0 = {V[0]:.3g})"
    assert V[-1] < 0.05 * V[0]


def test_the_lyapunov_check_can_fail():
    """The check above detects a wrong law: with k_q's sign flipped (it enters beta's coupling term as 1/k_q
    and the torque law as -k_q q~) the sampled V grows (and the flight diverges)."""
    traj = PaperTrajectory()
    ctl = ASMC(setup(), TABLE1)
    ctl._par[P_KQ] = -15.0
    hist = fly(ctl, traj.sample, 3.0)
    V = np.array([lyapunov(c.diag, TABLE1) for c, _ in hist])
    dV = np.diff(V)
    assert not np.all(dV <= 1e-6 * V[0])  # NaN (divergence) also fails the comparison


def test_mass_estimate_converges_to_true_mass_on_paper_mission():
    traj = PaperTrajectory()
    ctl = ASMC(setup(), TABLE1)
    fly(ctl, traj.sample, 20.0, every=1000)
    assert ctl.m_hat == pytest.approx(3.5, abs=0.02)
    assert np.all(ctl.I_hat >= 0.02) and np.all(ctl.I_hat <= 0.08)


def test_fixed_parameter_smc_keeps_nominal_estimates():
    ctl = SMC(setup(), ASMCGains(c=0.2, k_s=10, k_omega=15, k_q=15, k_beta=10, adapt=False))
    fly(ctl, PaperTrajectory().sample, 2.0, every=100)
    assert ctl.m_hat == 3.0 and np.all(ctl.I_hat == 0.039)


def _derivative_errors(rate_hz, duration=1.5):
    g = ASMCGains(c=2.0, k_s=20, k_omega=15, k_q=15, k_beta=20, gamma=0.0, alpha=0.0, gamma_d=0.0, gamma_drag=0.0)
    ctl = ASMC(setup(rate_hz=rate_hz, mass=3.5, inertia=0.045), g)
    traj = PaperTrajectory()
    plant = Plant(TRUE, P0)
    dt = ctl.setup.dt
    n = int(round(duration / dt))
    rec = []
    for k in range(n):
        t = k * dt
        cmd = ctl.update(t, plant.state, traj.sample(t))
        rec.append(ctl.internals)
        plant.step(dt, thrust_n=cmd.thrust_n, torque_nm=cmd.torque)
    ew, eb = 0.0, 0.0
    for k in range(int(0.2 / dt), n - 2, max(1, n // 40)):
        for name, fd_of in (("omega_d_dot", "omega_d"), ("beta_dot", "beta")):
            fd = (rec[k + 1][fd_of] - rec[k - 1][fd_of]) / (2 * dt)
            err = np.abs(fd - rec[k][name]).max() / (1.0 + np.abs(rec[k][name]).max())
            if name == "omega_d_dot":
                ew = max(ew, err)
            else:
                eb = max(eb, err)
    return ew, eb


def test_derivatives_match_finite_differences_in_closed_loop():
    """With the true mass (gamma = 0) and no disturbance the model behind Omega_d_dot and beta_dot is exact:
    finite differences of the controller's own Omega_d and beta along a flight agree with them.  The residual
    is first order in the step (the plant holds thrust and torque over each step, the model assumes them
    continuous), so it shrinks 4x when the rate goes from 1 to 4 kHz; a wrong term would not shrink."""
    ew1, eb1 = _derivative_errors(1000.0)
    ew4, eb4 = _derivative_errors(4000.0)
    assert ew4 < 2e-3 and eb4 < 5e-3, (ew4, eb4)
    assert ew4 < ew1 / 3 and eb4 < eb1 / 3, (ew1, ew4, eb1, eb4)


def _hover_from(q0, duration=4.0):
    ctl = ASMC(setup(), ASMCGains(c=2.0, k_s=20, k_omega=15, k_q=15, k_beta=10))
    init = VehicleState.make(p=(0, 0, -5), q=q0)
    hist = fly(ctl, lambda t: Reference.hover((0, 0, -5)), duration, initial=init)
    return ctl, hist


def test_no_unwinding_antipodal_quaternion_gives_the_same_command():
    q = quat_from_axis_angle(np.array([1.0, 0.5, 0.0]), 0.7)
    st = VehicleState.make(p=(0.3, -0.2, -5), v=(0.1, 0, 0), q=q, w=(0.2, -0.1, 0.05))
    ref = Reference.hover((0, 0, -5))
    a = ASMC(setup(), TABLE1).update(0.0, st, ref)
    st.q = -q
    b = ASMC(setup(), TABLE1).update(0.0, st, ref)
    np.testing.assert_allclose(a.torque, b.torque, atol=1e-12)
    np.testing.assert_allclose(a.q_d, b.q_d, atol=1e-12)
    assert a.diag.q_err[3] >= 0 and b.diag.q_err[3] >= 0


@pytest.mark.parametrize("yaw_deg", [170.0, 190.0])
def test_no_unwinding_recovers_the_shorter_way(yaw_deg):
    """Start yawed 170 deg or 190 deg (= -170 deg) from the reference: the vehicle turns ~170 deg, not 190."""
    q0 = quat_from_yaw(math.radians(yaw_deg))
    ctl, hist = _hover_from(q0, duration=6.0)
    dt = ctl.setup.dt
    yaw_rates = np.array([st.w[2] for _, st in hist])
    turned = np.sum(yaw_rates) * dt  # signed yaw travelled [rad]
    assert abs(math.degrees(turned)) == pytest.approx(170.0, abs=3.0)
    assert np.sign(turned) == (-1 if yaw_deg < 180 else 1)
    assert hist[-1][0].diag.q_err[3] > 0.999


def test_adaptation_freezes_while_saturated():
    lim = Limits(thrust_n=(0.0, 20.0))  # less than the weight: thrust saturates from the first step
    ctl = ASMC(setup(limits=lim), TABLE1)
    hist = fly(ctl, PaperTrajectory().sample, 0.5, every=10)
    assert all(c.diag.thrust_sat for c, _ in hist)
    assert ctl.m_hat == 3.0 and np.all(ctl.I_hat == 0.039)
    assert all(c.thrust_n <= 20.0 for c, _ in hist)


def test_body_rate_output_is_the_rate_that_zeroes_x():
    """Rates mode returns Omega_c = R(Q~)^T Omega_d + beta: feeding it back as the body rate makes X = 0."""
    ctl_r = ASMC(setup(output="rates"), TABLE1)
    ctl_t = ASMC(setup(output="torque"), TABLE1)
    st = VehicleState.make(p=(0.5, 0.2, -4.8), v=(1, 0, 0), q=quat_from_axis_angle(np.array([0, 1.0, 0]), 0.2))
    ref = PaperTrajectory().sample(1.0)
    rc = ctl_r.update(1.0, st, ref)
    assert rc.torque is None and rc.rates is not None
    st.w = rc.rates.copy()
    tc = ctl_t.update(1.0, st, ref)
    np.testing.assert_allclose(tc.diag.X, 0.0, atol=1e-9)


def test_rate_limit_clamps_and_freezes():
    lim = Limits(rate_max_rad_s=(0.5, 0.5, 0.5))
    ctl = ASMC(setup(output="rates", limits=lim), TABLE1)
    cmd = ctl.update(0.0, P0, PaperTrajectory().sample(0.0))
    assert cmd.diag.rate_sat and np.all(np.abs(cmd.rates) <= 0.5)
    assert ctl.m_hat == 3.0


def test_nan_free_from_a_far_start_with_bounds():
    """Metres of error with S and the coupling term bounded: finite, bounded commands from the first step."""
    g = ASMCGains(c=2.0, k_s=20, k_omega=15, k_q=15, k_beta=10, s_max=3.0, coupling_max=2.0)
    lim = Limits(thrust_n=(1.0, 90.0), tilt_max_rad=math.radians(60), rate_max_rad_s=(6, 6, 3))
    ctl = ASMC(setup(output="rates", limits=lim), g)
    st = VehicleState.make(p=(30, -40, 10), v=(5, 5, -5))
    cmd = ctl.update(0.0, st, PaperTrajectory().sample(0.0))
    assert np.all(np.isfinite(cmd.rates)) and 1.0 <= cmd.thrust_n <= 90.0
    assert np.linalg.norm(ctl.internals["beta"] + 10 * cmd.diag.q_err[:3]) <= 2.0 + 1e-9


def test_per_axis_attitude_gains_parse_and_act_per_axis():
    """k_beta and k_omega take a scalar or [roll, pitch, yaw]; a list of equal values is the scalar law bit for
    bit, and a per-axis value changes only its axis of beta (A9) and of the torque's -k_Omega X (A10)."""
    from offboard.config import ConfigError, Section
    sec = Section({"k_beta": [20, 20, 5], "k_omega": 12}, "t.yaml", "controller.gains.asmc")
    g = ASMCGains.from_section(sec)
    assert g.k_beta == (20.0, 20.0, 5.0) and g.k_omega == 12.0
    for bad, field in (({"k_beta": [1, 2]}, "k_beta"), ({"k_omega": [1, -2, 3]}, "k_omega[1]"),
                       ({"k_beta": -1}, "k_beta")):
        with pytest.raises(ConfigError, match=re.escape(f"controller.gains.asmc.{field}")):
            ASMCGains.from_section(Section(bad, "t.yaml", "controller.gains.asmc"))
    st = VehicleState.make(p=(0.5, 0.2, -4.8), v=(1, 0, 0), q=quat_from_axis_angle(np.array([1.0, 1.0, 0.3]), 0.3),
                           w=(0.3, -0.2, 0.1))
    ref = PaperTrajectory().sample(1.0)
    base = dict(c=2.0, k_s=20, k_q=15, gamma=2, alpha=4)
    a = ASMC(setup(), ASMCGains(k_beta=10, k_omega=15, **base))
    b = ASMC(setup(), ASMCGains(k_beta=(10, 10, 10), k_omega=(15, 15, 15), **base))
    ca, cb = a.update(1.0, st, ref), b.update(1.0, st, ref)
    assert np.array_equal(ca.rec, cb.rec, equal_nan=True) and np.array_equal(a._est, b._est)
    c = ASMC(setup(), ASMCGains(k_beta=(10, 10, 3), k_omega=(15, 15, 4), **base))
    cc = c.update(1.0, st, ref)
    qv = ca.diag.q_err[:3]
    dbeta = c.internals["beta"] - a.internals["beta"]
    np.testing.assert_allclose(dbeta, [0, 0, 7 * qv[2]], atol=1e-12)  # -k_beta q~ on yaw only
    # torque: yaw row differs by -(k_om X) and the I beta_dot change; roll/pitch rows equal
    np.testing.assert_allclose(cc.torque[:2], ca.torque[:2], atol=1e-12)
    assert abs(cc.torque[2] - ca.torque[2]) > 1e-6


def test_torque_attitude_term_is_minus_k_q_times_the_attitude_error():
    """(A10) ... - k_Omega X - k_q q~: on the reference (S = 0, S_dot = 0) with a pure heading error, k_q enters
    the torque through that one term only (the coupling (T/k_q) Pi^T S and its derivative vanish), so changing
    k_q from 10 to 20 changes the torque by exactly -10 q~.  Kills the flipped-sign mutant of tools/mutants.py,
    which the closed-loop tests cannot see with these gains (k_Omega k_beta >> k_q keeps that loop stable)."""
    st = VehicleState.make(p=(0.0, 0.0, -2.0), q=quat_from_yaw(0.5))
    ref = Reference.hover((0.0, 0.0, -2.0), yaw=0.0)
    torques, q_errs = [], []
    for k_q in (10.0, 20.0):
        gains = ASMCGains(c=2.0, k_s=10, k_omega=15, k_q=k_q, k_beta=10, gamma=0, alpha=0, gamma_d=0, gamma_drag=0)
        cmd = ASMC(setup(), gains).update(0.0, st, ref)
        assert not cmd.diag.torque_sat
        torques.append(cmd.torque)
        q_errs.append(cmd.diag.q_err[:3])
    assert np.allclose(q_errs[0], q_errs[1]) and abs(q_errs[0][2]) > 0.2  # the heading error, 0.5 rad
    np.testing.assert_allclose(torques[1] - torques[0], -10.0 * q_errs[0], atol=1e-9)


def test_logged_attitude_terms_add_up_to_the_rate_command():
    """The record's feed-forward R(Q~)^T Omega_d (A7) and coupling term (A9) are the ones the command was made
    of: rates = omega_d - k_beta (.) q~ + coupling (A12), per axis (k_beta per axis), with a coupling that is
    not zero (a position error) and omega_d the controller's Omega_d turned into the body frame."""
    from offboard.math.rotations import rot_bi

    kb = (9.0, 8.0, 3.0)
    ctl = ASMC(setup(rate_hz=250.0, output="rates"), ASMCGains(c=1.3, k_s=3.3, k_q=9.4, k_beta=kb, gamma=0.16))
    ref = PaperTrajectory().sample(1.0)
    rng = np.random.default_rng(5)
    for _ in range(10):
        q = np.array([*rng.normal(0, 0.08, 3), 1.0])
        st = VehicleState.make(p=ref.p + rng.normal(0, 0.1, 3), v=ref.v + rng.normal(0, 0.2, 3),
                               q=q / np.linalg.norm(q), w=rng.normal(0, 0.3, 3))
        cmd = ctl.update(1.0, st, ref)
        d = cmd.diag
        assert not d.saturated and np.linalg.norm(d.coupling) > 1e-3
        np.testing.assert_allclose(cmd.rates, d.omega_d - np.array(kb) * d.q_err[:3] + d.coupling, atol=1e-12)
        np.testing.assert_allclose(d.omega_d, rot_bi(d.q_err).T @ ctl.internals["omega_d"], atol=1e-12)


def test_a_kernels_record_length_literal_is_checked_against_the_layout():
    """The kernels write the record length as a literal (numba caches per file and would keep an imported
    REC_LEN from before a change): a literal that no longer matches fails the import, naming the module."""
    from offboard.control.base import REC_LEN, checked_record_length

    assert checked_record_length(REC_LEN, "offboard.control.pid") == REC_LEN
    with pytest.raises(ImportError, match=r"offboard\.control\.pid: .* REC_LEN = "):
        checked_record_length(REC_LEN - 9, "offboard.control.pid")

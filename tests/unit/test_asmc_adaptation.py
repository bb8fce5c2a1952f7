"""Each adaptation law of the ASMC converges its estimate to the truth on an exciting trajectory, and the full
Lyapunov function of docs/theory.md (L2) never grows with every law on.  These are the tests that fail when a
law is zeroed, its sign flipped or its gain scaled (tools/mutants.py runs them against such mutants).

Plant: the ideal rigid body of sitl_mock.plant (torque output, so that the inertia law runs), true m = 3.5 kg,
I = diag(0.045, 0.05, 0.06) kg m^2; reference: tests/unit/_exciting.py (3-D Lissajous + yaw oscillation).
"""

import numpy as np
import pytest

from offboard.control.asmc import ASMC, ASMCGains
from offboard.control.base import ControllerSetup
from offboard.state import VehicleState
from sitl_mock.params import VehicleParams
from sitl_mock.plant import Plant, SinusoidalDisturbance

from _exciting import exciting, start_state

M_TRUE, I_TRUE = 3.5, np.array([0.045, 0.05, 0.06])
FORCE = np.array([0.6, -0.8, 0.4])  # [N] NED, constant
DRAG = 0.5  # [N s/m], isotropic (so the plant's body-axis drag is the controller's world-axis model)
BASE = dict(c=2.0, k_s=20, k_omega=15, k_q=15, k_beta=10)
OFF = dict(gamma=0.0, alpha=0.0, gamma_d=0.0, gamma_drag=0.0)


def setup(mass=M_TRUE, inertia=tuple(I_TRUE), rate_hz=500.0):
    return ControllerSetup(output="torque", rate_hz=rate_hz, nominal_mass_kg=mass, nominal_inertia_kg_m2=inertia,
                           gravity_m_s2=9.8, mass_bounds_kg=(2.0, 5.0), inertia_bounds_kg_m2=(0.02, 0.08))


def fly(ctl, duration, *, force=None, drag=0.0, initial=None, record=False):
    """Fly the exciting reference; returns the records (one per step) if ``record``."""
    true = VehicleParams(name="true", mass_kg=M_TRUE, inertia_kg_m2=tuple(I_TRUE), gravity_m_s2=9.8,
                         drag_n_s_m=(drag,) * 3)
    dist = SinusoidalDisturbance.constant(force) if force is not None else None
    plant = Plant(true, initial if initial is not None else start_state(), disturbance=dist)
    dt = ctl.setup.dt
    recs = []
    for k in range(int(round(duration / dt))):
        t = k * dt
        cmd = ctl.update(t, plant.state, exciting(t))
        assert not cmd.diag.saturated
        plant.step(dt, thrust_n=cmd.thrust_n, torque_nm=cmd.torque)
        if record:
            recs.append(cmd.rec.copy())
    return recs


def test_mass_law_converges_to_the_true_mass():
    """(A4) alone (nominal 3.0 kg, true 3.5 kg, gamma = 2): |m_hat - m| < 0.01 kg after 10 s."""
    ctl = ASMC(setup(mass=3.0), ASMCGains(**BASE, **{**OFF, "gamma": 2.0}))
    fly(ctl, 10.0)
    assert ctl.m_hat == pytest.approx(M_TRUE, abs=0.01)


def test_inertia_law_converges_in_torque_output():
    """(A11) alone, torque output (where it runs): every axis of I_hat within 2 % of the truth after 20 s from a
    nominal 0.039 kg m^2 (13-35 % wrong)."""
    ctl = ASMC(setup(inertia=(0.039,) * 3), ASMCGains(**BASE, **{**OFF, "alpha": 20.0}))
    fly(ctl, 20.0)
    np.testing.assert_allclose(ctl.I_hat, I_TRUE, rtol=0.02)


def test_force_disturbance_law_converges_to_the_constant_force():
    """(A14) alone: a constant world force [0.6, -0.8, 0.4] N is estimated within 0.02 N per axis after 10 s."""
    ctl = ASMC(setup(), ASMCGains(**BASE, **{**OFF, "gamma_d": 20.0}))
    fly(ctl, 10.0, force=FORCE)
    np.testing.assert_allclose(ctl.d_hat, FORCE, atol=0.02)
    assert np.all(ctl.drag_hat == 0.0)


def test_drag_law_converges_to_the_linear_drag():
    """(A15) alone: an isotropic linear drag of 0.5 N/(m/s) is estimated within 0.01 N s/m per axis after 20 s."""
    ctl = ASMC(setup(), ASMCGains(**BASE, **{**OFF, "gamma_drag": 10.0}))
    fly(ctl, 20.0, drag=DRAG)
    np.testing.assert_allclose(ctl.drag_hat, DRAG, atol=0.01)
    assert np.all(ctl.d_hat == 0.0)


def lyapunov(rec_diag, g: ASMCGains, setup_: ControllerSetup):
    """(L2): V = 1/2 m S'S + m~^2/2gamma + 1/2 X'IX + sum I~^2/2alpha + k_q[q~'q~ + (1-eta~)^2]
    + |d~|^2/2gamma_d + |D~|^2/2gamma_drag, with the true m, I, d, D."""
    d = rec_diag
    qe = d.q_err
    return (0.5 * M_TRUE * d.S @ d.S + (d.m_hat - M_TRUE) ** 2 / (2 * g.gamma)
            + 0.5 * d.X @ (I_TRUE * d.X) + np.sum((d.I_hat - I_TRUE) ** 2) / (2 * g.alpha)
            + g.k_q * (qe[:3] @ qe[:3] + (1 - qe[3]) ** 2)
            + np.sum((d.d_hat - FORCE) ** 2) / (2 * g.gamma_d) + np.sum((d.drag_hat - DRAG) ** 2) / (2 * g.gamma_drag))


GAINS_ALL = ASMCGains(**BASE, gamma=2.0, alpha=4.0, gamma_d=20.0, gamma_drag=5.0)


def _V_all(gains_in_controller, duration=6.0):
    from offboard.control.base import Diagnostics
    ctl = ASMC(setup(mass=3.0, inertia=(0.039,) * 3, rate_hz=1000.0), gains_in_controller)
    r0 = exciting(0.0)
    init = VehicleState.make(p=r0.p + np.array([0.3, -0.2, 0.2]), v=r0.v)
    recs = fly(ctl, duration, force=FORCE, drag=DRAG, initial=init, record=True)
    return np.array([lyapunov(Diagnostics(r), GAINS_ALL, ctl.setup) for r in recs])


def test_full_lyapunov_function_is_non_increasing_with_every_law_on():
    """Mass, inertia, force and drag laws together, on a plant with the constant force and the drag: the V of
    (L2) never grows by more than 1e-6 V(0) per step (the residual of the model's certainty equivalence)."""
    V = _V_all(GAINS_ALL)
    dV = np.diff(V)
    assert dV.max() <= 1e-6 * V[0], f"V increased by {dV.max():.3g} (V0 = {V[0]:.3g})"
    assert V[-1] < 0.5 * V[0]


def _derivative_errors(rate_hz, duration=1.5):
    """Max relative mismatch between the analytic Omega_d_dot, beta_dot and finite differences of Omega_d, beta
    along a flight with the force and the drag, the controller KNOWING them (nominal d_hat, D_hat = truth,
    no adaptation): the model behind the derivatives (A13 in the acceleration and jerk) is then exact."""
    st = ControllerSetup(output="torque", rate_hz=rate_hz, nominal_mass_kg=M_TRUE, nominal_inertia_kg_m2=tuple(I_TRUE),
                         gravity_m_s2=9.8, mass_bounds_kg=(2.0, 5.0), inertia_bounds_kg_m2=(0.02, 0.08),
                         nominal_force_n=tuple(FORCE), nominal_drag_n_s_m=(DRAG,) * 3)
    ctl = ASMC(st, ASMCGains(**BASE, **OFF))
    true = VehicleParams(name="true", mass_kg=M_TRUE, inertia_kg_m2=tuple(I_TRUE), gravity_m_s2=9.8,
                         drag_n_s_m=(DRAG,) * 3)
    r0 = exciting(0.0)
    plant = Plant(true, VehicleState.make(p=r0.p + np.array([0.3, -0.2, 0.2]), v=r0.v),
                  disturbance=SinusoidalDisturbance.constant(FORCE))
    dt = st.dt
    n = int(round(duration / dt))
    rec = []
    for k in range(n):
        t = k * dt
        cmd = ctl.update(t, plant.state, exciting(t))
        rec.append(ctl.internals)
        plant.step(dt, thrust_n=cmd.thrust_n, torque_nm=cmd.torque)
    err = 0.0
    for k in range(int(0.2 / dt), n - 2, max(1, n // 40)):
        for name, of in (("omega_d_dot", "omega_d"), ("beta_dot", "beta")):
            fd = (rec[k + 1][of] - rec[k - 1][of]) / (2 * dt)
            err = max(err, np.abs(fd - rec[k][name]).max() / (1.0 + np.abs(rec[k][name]).max()))
    return err


def test_derivatives_include_the_force_and_drag_model():
    """With d_hat = d and D_hat = D the analytic derivatives match finite differences to first order in the
    step (4x smaller at 4 kHz than at 1 kHz); leaving d_hat - D_hat v out of the acceleration/jerk (the
    mutant 'model without force terms') leaves an error that does not shrink."""
    e1, e4 = _derivative_errors(1000.0), _derivative_errors(4000.0)
    assert e4 < 5e-3 and e4 < e1 / 3, (e1, e4)


def test_force_and_drag_estimates_hold_while_S_is_bounded_and_stay_in_their_bounds():
    """Far from the surface (|S| > s_max) d_hat and D_hat hold (a transient is not a force); near it they adapt
    but never leave their projection bounds: a 5 N force against a 1 N bound gives d_hat = 1 N on that axis."""
    st = ControllerSetup(output="torque", rate_hz=500.0, nominal_mass_kg=M_TRUE, nominal_inertia_kg_m2=tuple(I_TRUE),
                         gravity_m_s2=9.8, mass_bounds_kg=(2.0, 5.0), inertia_bounds_kg_m2=(0.02, 0.08),
                         force_bound_n=(1.0, 1.0, 1.0), drag_bounds_n_s_m=(0.1, 0.3),
                         nominal_drag_n_s_m=(0.2, 0.2, 0.2))
    g = ASMCGains(**BASE, **{**OFF, "gamma_d": 20.0, "gamma_drag": 10.0}, s_max=1.0)
    ctl = ASMC(st, g)
    r0 = exciting(0.0)
    far = VehicleState.make(p=r0.p + np.array([2.0, 0.0, 0.0]), v=r0.v)  # |S| = c |e| = 4 m/s > s_max
    cmd = ctl.update(0.0, far, r0)
    assert not cmd.diag.saturated and np.linalg.norm(cmd.diag.S) > 1.0
    assert np.all(ctl.d_hat == 0.0) and np.all(ctl.drag_hat == 0.2)
    ctl2 = ASMC(st, g)
    fly(ctl2, 6.0, force=np.array([5.0, 0.0, 0.0]), drag=DRAG)
    assert ctl2.d_hat[0] == 1.0  # pinned at the bound
    assert np.all(ctl2.drag_hat >= 0.1) and np.all(ctl2.drag_hat <= 0.3) and ctl2.drag_hat.max() == 0.3


def test_each_adaptation_step_is_dt_times_the_law_computed_independently():
    """The exact laws, one step at a time, recomputed here from the state, the reference and the controller's
    own record (its S, X, q~, Omega_d, Omega_d_dot, beta_dot): dm_hat = dt gamma S'h (A4),
    dI_hat = -dt alpha [diag(Omega) S(Omega)'X - diag(X) S(Omega~) R(Q~)'Omega_d + diag(X) R(Q~)'Omega_d_dot
    + diag(X) beta_dot] (A11), dd_hat = dt gamma_d S (A14), dD_hat = -dt gamma_drag S (.) v (A15).  A zeroed law,
    a flipped sign or a scaled gain fails this at once (where the convergence tests only see the limit)."""
    from offboard.math.rotations import rot_bi
    from offboard.state import VehicleState as VS

    # small gains so that one step from the nominal values never reaches a bound (the laws are linear in them)
    g = ASMCGains(**BASE, gamma=0.1, alpha=0.01, gamma_d=1.0, gamma_drag=0.5)
    st0 = ControllerSetup(output="torque", rate_hz=500.0, nominal_mass_kg=3.0, nominal_inertia_kg_m2=(0.039,) * 3,
                          gravity_m_s2=9.8, mass_bounds_kg=(2.0, 5.0), inertia_bounds_kg_m2=(0.02, 0.08),
                          nominal_drag_n_s_m=(0.5, 0.5, 0.5), drag_bounds_n_s_m=(0.0, 2.0))
    ctl = ASMC(st0, g)
    dt = ctl.setup.dt
    rng = np.random.default_rng(3)
    checked = 0
    for k in range(20):
        t = 0.37 * k
        ref = exciting(t)
        st = VS.make(p=ref.p + rng.normal(0, 0.05, 3), v=ref.v + rng.normal(0, 0.1, 3),
                     q=np.array([*rng.normal(0, 0.05, 3), 1.0]) / np.linalg.norm([*rng.normal(0, 0.05, 3), 1.0]),
                     w=rng.normal(0, 0.3, 3))
        st.q = st.q / np.linalg.norm(st.q)
        ctl.reset(None)  # from the nominal values, inside every bound
        m0, I0, d0, D0 = ctl.m_hat, ctl.I_hat, ctl.d_hat, ctl.drag_hat
        cmd = ctl.update(t, st, ref)
        dg = cmd.diag
        if dg.saturated or np.linalg.norm(dg.S) > 1.0:  # saturated: frozen; a large |S|: skipped (keeps it local)
            continue
        it = ctl.internals
        S, X = dg.S, dg.X
        h = g.c * (st.v - ref.v) + 9.8 * np.array([0, 0, 1.0]) - ref.a
        np.testing.assert_allclose(ctl.m_hat - m0, dt * g.gamma * S @ h, rtol=1e-9, atol=1e-15)
        Re = rot_bi(dg.q_err)
        wd_b, dwd_b = Re.T @ it["omega_d"], Re.T @ it["omega_d_dot"]
        we = st.w - wd_b
        a_t = np.cross(we, wd_b)
        w = st.w
        bracket = w * np.cross(X, w) - X * a_t + X * dwd_b + X * it["beta_dot"]
        np.testing.assert_allclose(ctl.I_hat - I0, -dt * g.alpha * bracket, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(ctl.d_hat - d0, dt * g.gamma_d * S, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(ctl.drag_hat - D0, -dt * g.gamma_drag * S * st.v, rtol=1e-9, atol=1e-15)
        checked += 1
    assert checked >= 15, checked

"""Open-loop replay: run a controller on a recorded state stream and set what it commands beside what was
commanded in the flight.

Two ways to step the controller:

* **As the flight did** (a log of ``offboard fly`` with its run folder): one step per row of controller.csv --
  the state it used (found in the log by its vehicle time), the reference it was given (stored per step),
  the same latency prediction, the same resets at each new plan and the same safety clamp. The same
  controller and config then reproduce the logged SET_ATTITUDE_TARGET to float32 precision; another gain
  shows what that gain would have done.
* **From the log alone** (anyone's log): one step per logged state, at the log's state rate (the
  controller's dt is set to it: the estimates integrate in the log's time), against a reference from
  ``--mission``, else the vehicle's POSITION_TARGET_LOCAL_NED, else the logged path itself (resampled at
  10 Hz and interpolated smoothly, so its derivatives are usable up to snap).

The output log has the keys of ``offboard sim``'s log (so ``offboard report`` draws it) plus ``rates_logged``
[rad/s] and ``thrust_logged_n`` [N] (the logged normalized thrust through the scenario's thrust model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from offboard.config import ConfigError
from offboard.control.base import REC_FIELDS, REC_LEN
from offboard.control.registry import make_controller
from offboard.mission.csv_traj import SampledTrajectory
from offboard.replay.record import FlightRecord
from offboard.runtime.loop import predict_state, safe_command
from offboard.runtime.safety import SafetyLimits, command_limits
from offboard.state import Reference, VehicleState
from offboard.trajectory import Shifted, Trajectory

PATH_RESAMPLE_HZ = 10.0
REC_COLUMNS = REC_FIELDS  # the record's named columns (offboard/control/base.py)


@dataclass
class ReplayResult:
    """``log``: per-step arrays (see the module docstring); ``summary``: what ``--json`` prints; ``reference``:
    the trajectory a from-the-log replay followed, sampled at (vehicle time - ``ref_t0``) (None as flown:
    the run folder holds the reference of every step)."""

    log: dict
    summary: dict
    record: FlightRecord
    reference: Trajectory | None = None
    ref_t0: float = 0.0


def safety_limits(sc, stale_s: float = 0.2) -> SafetyLimits:
    """The clamp ``offboard fly`` applies to every command (offboard/runtime/app.py)."""
    return command_limits(sc.setup.limits, sc.thrust_model, stale_s=stale_s)


class _Stepper:
    """One controller, stepped like ControlLoop._fly_step (prediction, update, then
    :func:`~offboard.runtime.loop.safe_command`), recording every step."""

    def __init__(self, sc, n: int):
        self.sc = sc
        self.ctl = make_controller(sc.controller, sc.setup, sc.gains.get(sc.controller))
        self.limits = safety_limits(sc)
        self.m_hat = getattr(self.ctl, "m_hat", sc.setup.nominal_mass_kg)
        self.rec = np.full((n, REC_LEN), np.nan)
        self.rates = np.full((n, 3), np.nan)
        self.thrust = np.full(n, np.nan)
        self.k = 0

    def reset(self, state) -> None:
        self.ctl.reset(state)

    def step(self, t: float, state: VehicleState, ref: Reference, predict_s: float = 0.0) -> None:
        if predict_s > 0.0:
            state = predict_state(state, predict_s)
            t += predict_s
        cmd = self.ctl.update(t, state, ref)
        r, thrust, self.m_hat, _, _ = safe_command(cmd, self.m_hat, self.sc.setup.gravity_m_s2, self.limits)
        self.rec[self.k] = cmd.rec[:REC_LEN]
        self.rates[self.k] = r
        self.thrust[self.k] = thrust
        self.k += 1


def _state_log(states: list[VehicleState]) -> dict:
    return {"p": np.array([s.p for s in states]).reshape(-1, 3), "v": np.array([s.v for s in states]).reshape(-1, 3),
            "q": np.array([s.q for s in states]).reshape(-1, 4), "w": np.array([s.w for s in states]).reshape(-1, 3)}


def _assemble(t, states, p_ref, yaw_ref, stepper: _Stepper, rates_logged, thrust_logged_n) -> dict:
    log = {"t": np.asarray(t, float)}
    log.update(_state_log(states))
    log["p_ref"] = np.asarray(p_ref, float).reshape(-1, 3)
    log["yaw_ref"] = np.asarray(yaw_ref, float)
    log["e"] = log["p"] - log["p_ref"]
    for name, sl in REC_COLUMNS.items():
        log[name] = stepper.rec[:, sl]
    log["rates_cmd"] = stepper.rates  # after the safety clamp, as sent
    log["thrust_n"] = stepper.thrust
    log["rates_logged"] = rates_logged
    log["thrust_logged_n"] = thrust_logged_n
    return log


# ------------------------------------------------------------------------------------------------------------
# as the flight did: offboard fly's run folder
# ------------------------------------------------------------------------------------------------------------
def replay_as_flown(rec: FlightRecord, run_log: dict, sc, *, predict_s: float = 0.0) -> ReplayResult:
    """Replay our own flight step for step (see the module docstring); ``run_log`` is its controller.csv."""
    for key in ("t_state", "ref_used", "tx_seq", "plan"):
        if key not in run_log:
            raise ConfigError(f"{rec.source}: the run folder's controller.csv has no {key!r} column (written by an "
                              "older offboard): replay it from the log alone with --mission or the logged path")
    times = rec.state_times()
    order = np.argsort(times, kind="stable")
    sorted_t = times[order]
    n = len(run_log["t"])
    st = _Stepper(sc, n)
    states, missing = [], 0
    plan_prev = None
    ref_p, ref_yaw = np.empty((n, 3)), np.empty(n)
    for k in range(n):
        ts = float(run_log["t_state"][k])
        j = int(np.searchsorted(sorted_t, ts))
        cand = [i for i in (j - 1, j) if 0 <= i < len(sorted_t)]
        i = min(cand, key=lambda c: abs(sorted_t[c] - ts)) if cand else None
        if i is None or abs(sorted_t[i] - ts) > 5e-6:
            missing += 1
            state = VehicleState(ts, run_log["p"][k], run_log["v"][k], run_log["q"][k], run_log["w"][k])
        else:
            state = rec.states[int(order[i])]
        plan = run_log["plan"][k]
        if plan != plan_prev:
            st.reset(state)
            plan_prev = plan
        ru = run_log["ref_used"][k]
        ref = Reference.from_array(ru[:15].reshape(5, 3), ru[15], ru[16], ru[17])
        # the step's own horizon when the run logged it (--predict-ms auto varies it per step)
        st.step(float(run_log["t"][k]), state, ref, float(run_log["predict"][k]) if "predict" in run_log else predict_s)
        states.append(state)
        ref_p[k], ref_yaw[k] = ref.p, ref.yaw
    rates_l = np.full((n, 3), np.nan)
    thrust_l = np.full(n, np.nan)
    cmds = rec.commands
    if cmds is not None and cmds.source.startswith("SET_ATTITUDE_TARGET"):
        seq = run_log["tx_seq"].astype(int)
        ok = (seq >= 0) & (seq < len(cmds.t))
        rates_l[ok] = cmds.rates[seq[ok]]
        thrust_l[ok] = [sc.thrust_model.to_newtons(u) for u in cmds.thrust[seq[ok]]]
    log = _assemble(run_log["t"], states, ref_p, ref_yaw, st, rates_l, thrust_l)
    log["t_plan"] = run_log.get("t_plan", log["t"])
    notes = list(rec.notes)
    if missing:
        notes.append(f"{missing} of {n} steps used a state not found in the log (taken from controller.csv)")
    return ReplayResult(log, _summary(rec, sc, log, "as flown: the run folder's steps, states from the log, "
                                      "the stored reference", notes, predict_s), rec)


# ------------------------------------------------------------------------------------------------------------
# from the log alone
# ------------------------------------------------------------------------------------------------------------
def path_reference(rec: FlightRecord, hz: float = PATH_RESAMPLE_HZ) -> Trajectory:
    """The logged path as a smooth reference: positions and velocities resampled at ``hz``, accelerations from
    the velocity, yaw from the attitude; time 0 = the first state."""
    from offboard.math.rotations import quat_to_euler

    t = rec.state_times()
    p, v = rec.positions(), rec.velocities()
    yaw = np.unwrap([float(quat_to_euler(s.q)[2]) for s in rec.states])
    grid = np.arange(t[0], t[-1], 1.0 / hz)
    if len(grid) < 3:
        raise ConfigError(f"{rec.source}: the log holds {t[-1] - t[0]:.2f} s of state: too short for a path")
    P = np.column_stack([np.interp(grid, t, p[:, i]) for i in range(3)])
    V = np.column_stack([np.interp(grid, t, v[:, i]) for i in range(3)])
    A = np.gradient(V, grid, axis=0)
    Y = np.interp(grid, t, yaw)
    return SampledTrajectory(grid, P, V, A, Y)


def logged_reference(rec: FlightRecord) -> Trajectory:
    """The vehicle's logged setpoint stream as a smooth reference (missing v / a from differences); time 0 =
    its first sample."""
    r = rec.reference
    keep = np.all(np.isfinite(r.p), axis=1)
    t = r.t[keep]
    if len(t) < 3:
        raise ConfigError(f"{rec.source}: {r.source} has fewer than 3 position setpoints")
    t, idx = np.unique(t, return_index=True)
    p = r.p[keep][idx]
    v = r.v[keep][idx]
    v = np.where(np.isfinite(v), v, np.gradient(p, t, axis=0))
    a = r.a[keep][idx]
    a = np.where(np.isfinite(a), a, np.gradient(v, t, axis=0))
    yaw = r.yaw[keep][idx]
    if not np.isfinite(yaw).any():  # no yaw setpoint at all (PX4 often leaves it NaN): hold the first heading
        from offboard.math.rotations import quat_to_euler

        yaw = np.full(len(yaw), float(quat_to_euler(rec.states[0].q)[2]))
    else:  # a NaN yaw means "keep the heading": hold the last one given (the first one before it)
        good = np.flatnonzero(np.isfinite(yaw))
        yaw = yaw[good[np.maximum(np.searchsorted(good, np.arange(len(yaw)), side="right") - 1, 0)]]
    yaw = np.unwrap(yaw)
    return SampledTrajectory(t, p, v, a, yaw)


def one_per_instant(times: np.ndarray, tol_s: float = 1e-6) -> np.ndarray:
    """Indices of the states to step on, increasing: the last of each group logged at the same instant (a state
    is assembled at each half of an attitude + position pair) and none that goes back in time."""
    keep: list[int] = []
    for i, t in enumerate(times):
        if keep and t <= times[keep[-1]] + tol_s:
            if t >= times[keep[-1]] - tol_s:
                keep[-1] = i  # the same instant: the later state, completed by this message
            continue
        keep.append(i)
    return np.asarray(keep, dtype=int)


def replay_from_log(rec: FlightRecord, sc, *, mission=None) -> ReplayResult:
    """Replay anyone's log (see the module docstring); ``mission``: a loaded MissionFile, flown from the first
    logged state (a ``frame: home`` mission about the first logged position)."""
    times = rec.state_times()
    t0 = float(times[0])
    notes = list(rec.notes)
    if mission is not None:
        traj, _ = mission.flown()
        if mission.frame == "home":
            traj = Shifted(traj, rec.states[0].p)
        ref_src, ref_t0 = f"mission {mission.source}", t0
    elif rec.reference is not None:
        traj = logged_reference(rec)
        ref_src, ref_t0 = rec.reference.source, float(rec.reference.t[np.isfinite(rec.reference.p[:, 0])][0])
    else:
        traj = path_reference(rec)
        ref_src, ref_t0 = f"the logged path (resampled at {PATH_RESAMPLE_HZ:g} Hz)", t0
        notes.append("no reference in the log (POSITION_TARGET_LOCAL_NED / trajectory_setpoint) and no "
                     "--mission: the reference is the logged path itself")
    keep = one_per_instant(times)
    if len(keep) < len(times):
        notes.append(f"{len(times) - len(keep)} of {len(times)} logged states share their instant with the next one "
                     "(two half-messages of one sample, e.g. attitude and position) or go back in time: one step "
                     "per instant")
    states = [rec.states[i] for i in keep]
    times = times[keep]
    dts = np.diff(times)
    if not len(dts):
        raise ConfigError(f"{rec.source}: fewer than two states with distinct times: nothing to replay")
    rate = float(1.0 / np.median(dts))
    sc = replace(sc, setup=replace(sc.setup, rate_hz=rate))
    n = len(states)
    st = _Stepper(sc, n)
    st.reset(states[0])
    ref_p, ref_yaw = np.empty((n, 3)), np.empty(n)
    for k, s in enumerate(states):
        ref = traj.sample(s.t - ref_t0)
        st.step(s.t, s, ref)
        ref_p[k], ref_yaw[k] = ref.p, ref.yaw
    rates_l = np.full((n, 3), np.nan)
    thrust_l = np.full(n, np.nan)
    cmds = rec.commands
    if cmds is not None and len(cmds.t):
        # the command in force at each step: the newest one logged at or before its state (within 0.1 s)
        idx = np.where(cmds.state_index >= 0, np.searchsorted(keep, np.maximum(cmds.state_index, 0)), -1)
        j = np.searchsorted(idx, np.arange(n), side="right") - 1
        ok = j >= 0
        jj = np.maximum(j, 0)
        ok &= np.abs(times - np.where(np.isfinite(cmds.t[jj]), cmds.t[jj], np.inf)) <= 0.1
        rates_l[ok] = cmds.rates[jj[ok]]
        thrust_l[ok] = [sc.thrust_model.to_newtons(u) if math.isfinite(u) else math.nan for u in cmds.thrust[jj[ok]]]
    log = _assemble(times - t0, states, ref_p, ref_yaw, st, rates_l, thrust_l)
    how = f"from the log alone: one step per state at {rate:.1f} Hz, reference {ref_src}"
    res = ReplayResult(log, _summary(rec, sc, log, how, notes, 0.0), rec, traj, ref_t0 - t0)
    res.summary["streams_used"]["reference"] = ref_src
    return res


# ------------------------------------------------------------------------------------------------------------
def _summary(rec: FlightRecord, sc, log: dict, how: str, notes: list, predict_s: float) -> dict:
    dr = log["rates_cmd"] - log["rates_logged"]
    dt = log["thrust_n"] - log["thrust_logged_n"]
    ok = np.all(np.isfinite(dr), axis=1) & np.isfinite(dt)
    cmp = None
    if ok.any():
        cmp = {"steps_compared": int(ok.sum()),
               "rates_rms_diff_rad_s": [float(x) for x in np.sqrt(np.mean(dr[ok] ** 2, axis=0))],
               "rates_max_abs_diff_rad_s": [float(x) for x in np.max(np.abs(dr[ok]), axis=0)],
               "thrust_rms_diff_n": float(np.sqrt(np.mean(dt[ok] ** 2))),
               "thrust_max_abs_diff_n": float(np.max(np.abs(dt[ok])))}
    err = np.linalg.norm(log["e"], axis=1)
    n = len(log["t"])
    return {
        "log": rec.source,
        "kind": rec.kind,
        "vehicle": rec.vehicle,
        "replay": how,
        "controller": sc.controller,
        "scenario": sc.name,
        "config": sc.source,
        "rate_hz": sc.setup.rate_hz,
        "predict_ms": predict_s * 1e3,
        "steps": n,
        "duration_s": float(log["t"][-1] - log["t"][0]) if n else 0.0,
        "streams_used": {"state": rec.state_source, "commands": rec.commands.source if rec.commands else None,
                         "reference": None},
        "streams_in_log": rec.streams,
        "notes": notes + (["state samples rejected: " + ", ".join(f"{k} {v}" for k, v in rec.rejected.items())]
                          if rec.rejected else []),
        "modes": [{"t": float(t), "mode": m} for t, m in rec.modes],
        "compare": cmp,
        "mass_estimate": float(log["m_hat"][-1]) if n else None,
        "inertia_estimate": [float(x) for x in log["I_hat"][-1]] if n else None,
        "force_estimate_n": [float(x) for x in log["d_hat"][-1]] if n else None,
        "drag_estimate_n_s_m": [float(x) for x in log["drag_hat"][-1]] if n else None,
        "max_error_m": float(np.max(err)) if n else None,
    }


__all__ = ["replay_as_flown", "replay_from_log", "one_per_instant", "path_reference", "logged_reference", "ReplayResult",
           "safety_limits"]

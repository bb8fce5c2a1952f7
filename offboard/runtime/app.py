"""``offboard fly``: the companion-computer app -- connect, take control, fly the mission, hand back.

One function, :func:`fly`, wires the pieces and writes the run folder::

    vehicle backend (offboard/link/vehicle.py)  <- UDP/TCP/serial ->  autopilot (or the bundled mock)
      ControlLoop (runtime/loop.py)      owns the controller, 250 Hz or lockstep, safety clamps
      FlightSequence (runtime/sequence.py)  connect -> ... -> hand back
      progress on the terminal, SIGINT/SIGTERM -> controlled hand-back

Run folder (``runs/<timestamp>/`` unless given): ``flight.tlog`` (every frame both ways, readable by
``mavlogdump.py``), ``controller.csv`` (every control step: state, reference, e, S, X, q~, F, m_hat, I_hat,
thrust, Q_d, commanded rates, normalized thrust, state age, latency), ``metrics.json`` (the same metrics as
``offboard sim --json`` over the mission segment, plus the flight's outcome, loop timing and link counters),
``events.log`` and the plots (``*.png``).
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import os
import shutil
import signal
import sys
import threading
import time
from dataclasses import dataclass, field, replace
from datetime import datetime
from pathlib import Path

import numpy as np

from offboard.config import ConfigError
from offboard.control.base import REC_FIELDS
from offboard.control.registry import make_controller
from offboard.link.profiles import PROFILES
from offboard.link.vehicle import MavlinkVehicle, rtt_summary
from offboard.control.autopilot_position import BASELINES, make_baseline
from offboard.metrics import CLAIM_BANDS_M, band_key, heading_error_p95, tracking_metrics, verdict
from offboard.report.meta import setup_meta
from offboard.runtime import loop as L
from offboard.runtime.loop import ControlLoop
from offboard.runtime.plan import build_plan
from offboard.runtime.safety import command_limits
from offboard.runtime.sequence import FlightSequence, SequenceOptions
from offboard.scenario import load_scenario
from offboard.state import Reference, VehicleState
from offboard.mission import load_mission as read_mission_file, mission_from_scenario
from offboard.trajectory import Shifted, Trajectory

log = logging.getLogger("offboard.fly")

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_CONFIG = "configs/paper_realistic.yaml"
DEFAULT_MISSION = "configs/missions/first_flight.yaml"


@dataclass
class FlyOptions:
    """Everything ``offboard fly`` takes (see ``offboard fly --help``)."""

    config: str = DEFAULT_CONFIG
    mission: str | None = DEFAULT_MISSION  # None: the scenario's own mission
    controller: str | None = None
    rate_hz: float | None = None
    lockstep: bool = False
    connect: str | None = None
    backend: str = "pymavlink"  # or "mavsdk" (PX4, real time)
    personality: str = "px4"
    duration_s: float | None = None
    end: str = "land"
    on_fault: str = "land"
    run_dir: str | None = None
    plots: bool = True
    progress: bool = True
    set_guid_options: bool = False
    guided_nogps: bool = False
    return_home: bool = True
    spin_ms: float = 0.0
    # latency compensation: control the state predicted this far ahead [ms]; "auto": by the link's delay,
    # estimated online from TIMESYNC round trips and the state stamps (offboard/link/delay.py); 0: off
    predict_ms: float | str = "auto"
    # the event loop thread's priority in real time (offboard/runtime/priority.py): "auto" SCHED_FIFO 10 where
    # permitted, else nice -10, else normal (said in events.log); N > 0: SCHED_FIFO N; 0: leave it
    rt_priority: int | str = "auto"
    trigger: str = "state"  # real time: "state" (a step on each new state, runtime/loop.py) or "timer" (fixed)
    stale_ms: float = 200.0
    fence_radius_m: float = 60.0
    ceiling_m: float = 40.0
    seed: int = 0
    mock_airborne: bool = False  # bundled mock: start in the air at the scenario's initial state
    mock_kw: dict = field(default_factory=dict)  # bundled mock: more ServerConfig fields (faults, params)
    mock_in_thread: bool | None = None  # None: thread in lockstep, subprocess in real time
    from_vehicle: bool = False  # set the scenario up from the autopilot's parameters (offboard/setup), not config
    mass_kg: float | None = None  # the mass guess for from_vehicle [kg] (None: assumed, wide bounds)
    t_start: float | None = None  # time.monotonic() when the command started (fly.startup_s); None: fly() entry


# =================================================================================================
# scenario and mission
# =================================================================================================
@dataclass
class Mission:
    """What ``offboard fly`` flies: the flown part of a mission file (offboard/mission), its frame ("local",
    or "home": NED relative to the take-off point), how long, and how it ends (``end`` "land" / "rtl": the
    mission's own landing, handed to the autopilot where its final descent begins)."""

    name: str
    source: str
    traj: Trajectory
    frame: str
    duration_s: float
    start: np.ndarray | None  # where the mission begins (local frame), None: the trajectory's start
    join_spec: object = None
    end: str | None = None
    skipped: list = field(default_factory=list)
    warnings: list = field(default_factory=list)

    def trajectory(self, home) -> Trajectory:
        return Shifted(self.traj, home) if self.frame == "home" else self.traj

    def join(self, traj: Trajectory):
        """The join spec: the mission's own, or None (a mission that starts moving gets a run-up, plan.py)."""
        return self.join_spec


def load_mission(path: str | None, sc, duration_s: float | None) -> Mission:
    """The scenario's own mission (path None) or any mission file offboard.mission reads: our YAML (or a
    scenario, whose mission is taken), a QGroundControl .plan, a QGC WPL 110 file, a MAVSDK-style CSV.
    Waypoint paths are planned within the scenario's ``mission.max_speed_m_s`` / ``max_acc_m_s2``."""
    if path is None:
        mf = mission_from_scenario(sc)
    else:
        mf = read_mission_file(_resolve(path), max_speed_m_s=sc.mission_limits[0], max_acc_m_s2=sc.mission_limits[1])
    traj, dur = mf.flown()
    if duration_s is None:
        duration_s = dur if dur is not None else sc.duration_s
    return Mission(mf.name, mf.source, traj, mf.frame, float(duration_s), mf.start, mf.join, mf.end,
                   list(mf.skipped), list(mf.warnings))


def _resolve(path: str) -> Path:
    p = Path(path)
    if p.is_file() or p.is_absolute():
        return p
    q = REPO_ROOT / p
    return q if q.is_file() else p


def check_from_vehicle(opts: FlyOptions) -> None:
    """The options a set-up-from-the-vehicle flight needs (ConfigError naming the option otherwise)."""
    if opts.mass_kg is not None and not opts.from_vehicle:
        raise ConfigError("--mass-kg is the mass guess for setting up from the vehicle (--connect without "
                          "--config); with a --config the scenario's controller.nominal.mass_kg is used")
    if not opts.from_vehicle:
        return
    if opts.connect is None:
        raise ConfigError("setting up from the vehicle needs --connect URL (the bundled mock flies a --config)")
    if opts.backend != "pymavlink":
        raise ConfigError("setting up from the vehicle reads its parameters over the pymavlink backend; with "
                          "--backend mavsdk give a --config (e.g. one written by `offboard setup`)")
    if opts.mass_kg is not None and not (math.isfinite(opts.mass_kg) and opts.mass_kg > 0):
        raise ConfigError(f"--mass-kg must be > 0, got {opts.mass_kg}")


async def setup_scenario(vehicle, opts: FlyOptions, run_dir: Path, say):
    """The scenario set up from the vehicle's parameters (offboard/setup), written to ``run_dir/setup.yaml``
    (what ``offboard replay`` and ``fly --config`` reuse); what was read and assumed is said."""
    from offboard.setup import design, summary_lines, write_design
    from offboard.setup.read import SetupError, params_from_vehicle

    say(f"setting up from the vehicle: reading its parameters on {vehicle.url}")
    try:
        autopilot, params = await params_from_vehicle(vehicle)
        d = design(autopilot, params, mass_kg=opts.mass_kg)
    except (SetupError, ValueError) as exc:
        raise ConfigError(f"cannot set up from the vehicle: {exc}") from None
    path = write_design(d, run_dir / "setup.yaml", source=vehicle.url)
    for line in summary_lines(d):
        say(line)
    say(f"scenario written to {path} (fly it again with --config {path})")
    return load_fly_scenario(replace(opts, config=str(path)))


def load_fly_scenario(opts: FlyOptions):
    if opts.backend not in ("pymavlink", "mavsdk"):
        raise ConfigError(f"--backend must be pymavlink or mavsdk, got {opts.backend!r}")
    if opts.backend == "mavsdk" and (opts.lockstep or (opts.connect is None and opts.personality != "px4")):
        raise ConfigError("the MAVSDK backend flies PX4 in real time only (no --lockstep, no ArduPilot)")
    check_from_vehicle(opts)
    _predict_s(opts.predict_ms)  # a bad --predict-ms fails before anything starts
    sc = load_scenario(_resolve(opts.config))
    if opts.controller in BASELINES:  # the autopilot's own position controller (autopilot_position.py)
        if opts.backend == "mavsdk":
            raise ConfigError(f"--controller {opts.controller}: the MAVSDK backend sends no position targets here")
    elif opts.controller is not None:
        sc = sc.with_overrides(controller=opts.controller)
    if opts.rate_hz is not None:
        if not 10.0 <= opts.rate_hz <= 2000.0:
            raise ConfigError(f"--rate must be in 10..2000 Hz, got {opts.rate_hz:g}")
        sc = replace(sc, setup=replace(sc.setup, rate_hz=float(opts.rate_hz)))
    if sc.setup.output != "rates":
        raise ConfigError(f"{sc.source}: controller.output is {sc.setup.output!r}: over MAVLink the controller must "
                          "output body rates (output: rates)")
    if sc.thrust_model is None:
        raise ConfigError(f"{sc.source}: thrust_model: missing (needed to send normalized thrust)")
    return sc


# =================================================================================================
# the flight
# =================================================================================================
@dataclass
class FlightResult:
    metrics: dict
    run_dir: Path
    log: dict
    sequence: FlightSequence
    loop: ControlLoop
    mock: object = None

    @property
    def ok(self) -> bool:
        return bool(self.metrics.get("ok"))


class Progress:
    """One status line on the terminal: phase, time, tracking error, m_hat."""

    def __init__(self, stream, enabled: bool):
        self.stream = stream
        self.enabled = enabled
        self.tty = enabled and hasattr(stream, "isatty") and stream.isatty()
        self._last_line = 0.0
        self._open = False

    def message(self, text: str) -> None:
        if not self.enabled:
            return
        self._clear()
        print(f"  {text}", file=self.stream, flush=True)

    def status(self, text: str) -> None:
        if not self.enabled:
            return
        if self.tty:
            self.stream.write("\r\x1b[2K  " + text)
            self.stream.flush()
            self._open = True
        elif time.monotonic() - self._last_line >= 1.0:
            self._last_line = time.monotonic()
            print(f"  {text}", file=self.stream, flush=True)

    def _clear(self) -> None:
        if self._open:
            self.stream.write("\r\x1b[2K")
            self._open = False

    def close(self) -> None:
        if self._open:
            self.stream.write("\n")
            self.stream.flush()
            self._open = False


_WAITING = {
    "connect": "waiting for the autopilot's HEARTBEAT",
    "configure": "waiting for the vehicle state",
    "preflight": "waiting for the autopilot's home and landed state",
    "prestream": "streaming setpoints before taking control",
    "mode": "waiting for the mode change (HEARTBEAT)",
    "arm": "waiting for the arming (HEARTBEAT)",
    "handback": "waiting for the autopilot to take over",
    "landing": "the autopilot is landing: waiting for touchdown and disarm",
    "done": "done",
}


def _status_line(seq: FlightSequence, loop: ControlLoop, vehicle) -> str:
    """The live line: while the controller flies, its plan time, |e| and m_hat; otherwise what we wait for and
    the vehicle's own height above home [m] and speed [m/s] -- never a frozen or NaN value."""
    mode = vehicle.mode or "no mode yet"
    arm = "armed" if vehicle.armed else "disarmed"
    phase = seq.phase
    e, t = loop.last_error_m, loop.last_t_plan
    if loop.mode == L.FLY and math.isfinite(e) and math.isfinite(t):
        what = loop.segment if phase == "fly" else f"{phase}:{loop.segment}"
        return f"{what:<16} t {t:6.1f} s  |e| {e:6.3f} m  m_hat {loop.m_hat:5.2f} kg  {mode} {arm}"
    st = vehicle.state
    wait = _WAITING.get(phase, phase)
    if phase == "connect":
        wait += f" on {vehicle.url}"
    if st is None:
        return f"{phase:<16} {wait}"
    home = seq.home if seq.home is not None else (vehicle.home if getattr(vehicle, "home", None) is not None
                                                  else None)
    z0 = float(home[2]) if home is not None else 0.0
    h = z0 - float(st.p[2])
    return (f"{phase:<16} {wait}  (height {h:5.2f} m, speed {float(np.linalg.norm(st.v)):4.2f} m/s, "
            f"{mode} {arm})")


def warm_up_controller(ctl) -> None:
    """One throwaway update so that numba compiles the controller's kernel now, not at the first control step
    of a flight (a first-run compile takes seconds: on a vehicle that would be seconds without setpoints)."""
    st = VehicleState.make(p=(0.0, 0.0, -1.0))
    ctl.update(0.0, st, Reference.hover((0.0, 0.0, -1.0)))
    ctl.reset(st)


class StartupInterrupted(KeyboardInterrupt):
    """SIGINT / SIGTERM before the flight sequence runs: nothing was flown, nothing to hand back."""


class _Signals:
    """SIGINT / SIGTERM at every moment of ``offboard fly``.

    Before the flight sequence runs (loading, starting the mock, warming up: blocking work the event loop cannot
    interrupt) a signal raises :class:`StartupInterrupted` at once; from then on it asks the sequence for the
    controlled hand-back (``FlightSequence.request_abort``; a second one: hand back without waiting).  Python
    handlers run in the main thread only: elsewhere (a test calling fly() from a thread) nothing is installed."""

    def __init__(self):
        self.aio = None
        self.seq = None
        self.received: str | None = None
        self._old: dict = {}
        self._unraisable = None  # the unraisable hook install() replaced

    def install(self) -> None:
        if threading.current_thread() is not threading.main_thread():
            return
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[sig] = signal.signal(sig, self._on)
            except (ValueError, OSError):
                pass
        # The exception can land in a C callback of the JIT compiler (llvmlite's object-cache notify), which
        # cannot raise: Python reports it as "unraisable" with a traceback and the compile goes on.  The signal
        # is remembered (``received``) and acted on by check() after each warm-up; only that report is silenced.
        self._unraisable = sys.unraisablehook
        sys.unraisablehook = self._quiet_start_signal

    def _quiet_start_signal(self, unraisable) -> None:
        if not isinstance(unraisable.exc_value, StartupInterrupted):
            self._unraisable(unraisable)

    def check(self) -> None:
        """Raise StartupInterrupted for a start-up signal whose exception was swallowed (see install); called
        before the flight only."""
        if self.received is not None:
            raise StartupInterrupted(self.received)

    def flying(self, seq, aio) -> None:
        self.seq, self.aio = seq, aio

    def _on(self, signum, frame) -> None:
        name = signal.Signals(signum).name
        if self.seq is not None and self.aio is not None:
            self.aio.call_soon_threadsafe(self.seq.request_abort, name)
            return
        self.received = name
        raise StartupInterrupted(name)

    def restore(self) -> None:
        for sig, h in self._old.items():
            try:
                signal.signal(sig, h)
            except (ValueError, OSError):
                pass
        self._old.clear()
        if self._unraisable is not None:
            sys.unraisablehook = self._unraisable
            self._unraisable = None


def _process_start() -> float:
    """time.monotonic() at which this process started (Linux: /proc, 10 ms resolution), else now."""
    try:
        with open("/proc/self/stat") as f:
            start_ticks = float(f.read().rsplit(")", 1)[1].split()[19])
        with open("/proc/uptime") as f:
            uptime = float(f.read().split()[0])
        age = uptime - start_ticks / os.sysconf("SC_CLK_TCK")
        if 0.0 <= age < 3600.0:
            return time.monotonic() - age
    except (OSError, ValueError, IndexError):
        pass
    return time.monotonic()


def _make_run_dir(run_dir: Path) -> bool:
    """Create the run folder; True if this run created it (then a failed start removes it again)."""
    existed = run_dir.exists()
    run_dir.mkdir(parents=True, exist_ok=True)
    return not existed


_RUN_FILES = ("events.log", "flight.tlog", "mock.log", "controller.csv", "metrics.json")


def _remove_run_dir(run_dir: Path, created: bool) -> None:
    """Remove what a run that flew nothing wrote: the folder if it made it, else only its own files."""
    if created:
        shutil.rmtree(run_dir, ignore_errors=True)
        return
    for name in _RUN_FILES:
        try:
            (run_dir / name).unlink()
        except OSError:
            pass


def _failed_start(own_mock, tlog, events_f, run_dir: Path, created: bool) -> None:
    """Clean up after a start that did not reach the flight: stop the mock we started, leave no run folder."""
    try:
        if own_mock is not None:
            own_mock.stop()
    finally:
        if tlog is not None:
            tlog.close()
        events_f.close()
        _remove_run_dir(run_dir, created)


def _watch_first_setpoint(vehicle, out: list) -> None:
    """Record time.monotonic() of the first setpoint the link accepted into ``out`` (fly.startup_s): the
    backend's send_setpoint is wrapped for that one call, then the plain method is back on the hot path."""
    plain = vehicle.send_setpoint

    def first(*a, **kw):
        ok = plain(*a, **kw)
        if ok and not out:
            out.append(time.monotonic())
            try:
                del vehicle.send_setpoint
            except AttributeError:
                pass
        return ok

    vehicle.send_setpoint = first


def _controller_sources(name: str) -> set[str]:
    """The kernel source files (repo-relative) that flying controller ``name`` compiles."""
    from offboard.control.registry import CONTROLLERS

    mod = CONTROLLERS[name][0].replace(".", "/") + ".py"
    return {mod, "offboard/control/record.py", "offboard/control/saturation.py", "offboard/control/thrust_attitude.py",
            "offboard/math/rotations.py", "offboard/math/small.py", "offboard/math/projection.py"}


def _numba_allowed() -> bool:
    return os.environ.get("OFFBOARD_JIT", "auto") != "off"


async def fly_async(opts: FlyOptions, *, out=sys.stdout, mock=None) -> FlightResult:
    t_start = opts.t_start if opts.t_start is not None else time.monotonic()
    signals = _Signals()
    signals.install()
    try:
        return await _fly(opts, out, mock, t_start, signals)
    except BaseException as exc:
        # the start-up signal's exception can make the code it interrupted fail in its own clean-up (numba
        # stopped mid-compile), and that error replaces it: the signal still decides what happened
        if signals.received is None or isinstance(exc, StartupInterrupted):
            raise
        raise StartupInterrupted(signals.received) from exc
    finally:
        signals.restore()


async def _fly(opts: FlyOptions, out, mock, t_start: float, signals: _Signals) -> FlightResult:
    check_from_vehicle(opts)
    sc = None if opts.from_vehicle else load_fly_scenario(opts)
    if sc is not None:
        load_mission(opts.mission, sc, opts.duration_s)  # a broken mission fails before anything is created
    run_dir = Path(opts.run_dir) if opts.run_dir else Path("runs") / datetime.now().strftime("%Y%m%d-%H%M%S")
    created = _make_run_dir(run_dir)
    events_f = open(run_dir / "events.log", "w")
    prog = Progress(out, opts.progress)

    def say(text):
        events_f.write(f"{time.strftime('%H:%M:%S')} {text}\n")
        events_f.flush()
        prog.message(text)

    def statustext(st):
        say(f"autopilot {st}")

    from offboard import jit
    from flightdata.tlog import TlogWriter

    kernels = jit.active()
    own_mock = None
    tlog = None
    vehicle = None
    try:
        tlog = TlogWriter(run_dir / "flight.tlog")
        if opts.from_vehicle:  # set up from the vehicle: the link opens first, the scenario follows from its parameters
            vehicle = MavlinkVehicle(opts.connect, tlog=tlog, on_statustext=statustext)
            await vehicle.open()
            try:
                sc = await setup_scenario(vehicle, opts, run_dir, say)
            except BaseException:
                await vehicle.close()
                raise
        mission = load_mission(opts.mission, sc, opts.duration_s)
        rate = sc.setup.rate_hz
        if opts.controller in BASELINES:
            ctl = make_baseline(opts.controller, sc.setup)
        else:
            ctl = make_controller(sc.controller, sc.setup, sc.gains.get(sc.controller))
        compiling = kernels == "numba" and not jit.caches_present(("offboard",), only=_controller_sources(sc.controller))
        say(f"numeric kernels: {'numba' if kernels == 'numba' else 'plain Python/numpy'}"
            + (" (compiled once now, cached next to the sources)" if compiling else "")
            + (" -- `offboard compile` once makes later runs use the compiled kernels"
               if kernels != "numba" and _numba_allowed() else ""))

        def warm_controller():
            t0 = time.monotonic()
            if compiling:
                say("compiling the controller's kernels with numba (once; not counted against any start-up "
                    "timeout)")
            warm_up_controller(ctl)
            if compiling:
                say(f"controller kernels compiled in {time.monotonic() - t0:.1f} s")

        url = opts.connect
        warmed = False
        if url is None:
            own_mock = mock
            if own_mock is None:
                say(f"starting the bundled mock ({opts.personality}, {'lockstep' if opts.lockstep else 'real time'})")
                own_mock = start_bundled_mock(opts, sc, rate, run_dir, say=say, meanwhile=warm_controller)
                warmed = own_mock.proc is not None  # a child process: compiled while it started
            url = own_mock.url
        if not warmed:
            warm_controller()
        signals.check()
    except BaseException:
        _failed_start(own_mock if mock is None else None, tlog, events_f, run_dir, created)
        raise
    tm = sc.thrust_model
    limits = command_limits(sc.setup.limits, tm, stale_s=opts.stale_ms * 1e-3, fence_radius_m=opts.fence_radius_m,
                            ceiling_m=opts.ceiling_m)
    profile = PROFILES[opts.personality] if url is not None and opts.connect is None else None

    try:
        if vehicle is not None:
            pass  # opened above to read its parameters
        elif opts.backend == "mavsdk":
            from offboard.link.mavsdk_backend import MavsdkVehicle

            vehicle = MavsdkVehicle(url, on_statustext=statustext)
            say("MAVSDK backend: MAVSDK owns the link, flight.tlog stays empty")
        else:
            vehicle = MavlinkVehicle(url, tlog=tlog, profile=profile, on_statustext=statustext)
    except BaseException:
        _failed_start(own_mock if mock is None else None, tlog, events_f, run_dir, created)
        raise
    loop = ControlLoop(vehicle, ctl, tm, limits, rate_hz=rate, lockstep=opts.lockstep, spin_s=opts.spin_ms * 1e-3,
                       predict_s=_predict_s(opts.predict_ms), trigger=opts.trigger)
    if loop.predict_auto and loop.delay is None:
        say(f"latency compensation off: the {vehicle.backend} backend gives no TIMESYNC round trips (--predict-ms N "
            "sets a fixed horizon)")
    vehicle.on_state_batch = loop.on_state_batch
    if opts.lockstep and hasattr(vehicle, "status_clock"):
        vehicle.status_clock = loop.now  # the estimate's hold time in vehicle seconds, not host seconds
    first_setpoint: list = []
    _watch_first_setpoint(vehicle, first_setpoint)

    def make_plan(p_now, yaw, on_ground, home):
        traj = mission.trajectory(home)
        start = mission.start
        return build_plan(traj, mission.duration_s, p_now, yaw, on_ground=on_ground, start=start,
                          join=mission.join(traj), home=home,
                          return_alt_m=2.5 if opts.return_home and mission.end is None else None)

    set_guid = opts.set_guid_options or (opts.connect is None and opts.personality == "ardupilot")
    seq = FlightSequence(vehicle, loop, make_plan, limits,
                         SequenceOptions(end=opts.end, on_fault=opts.on_fault, lockstep=opts.lockstep,
                                         set_guid_options=set_guid, guided_nogps=opts.guided_nogps),
                         say=say)
    loop.on_fault = seq.on_fault
    aio = asyncio.get_running_loop()
    try:
        _warm_up(ctl, make_plan, sc)
        signals.check()
    except BaseException:
        _failed_start(own_mock if mock is None else None, tlog, events_f, run_dir, created)
        raise
    restore_priority = _priority(opts, say, url)
    stop = asyncio.Event()
    signals.flying(seq, aio)  # from here on a signal means: hand back (the sequence runs in this event loop)
    wall0 = time.perf_counter()
    say(f"offboard fly: {sc.name} / {_controller_name(sc, opts)} at {rate:g} Hz, mission {mission.name} ({mission.duration_s:g} s), "
        f"link {url}, run folder {run_dir}")
    for it in mission.skipped:
        say(f"mission {mission.name}: item {it.index} (MAV_CMD {it.command}) not flown: {it.reason}")
    for w in mission.warnings:
        say(f"mission {mission.name}: {w}")
    if mission.end is not None:
        say(f"mission {mission.name} ends with {'NAV_LAND' if mission.end == 'land' else 'NAV_RETURN_TO_LAUNCH'}: "
            f"offboard flies it to the start of the final descent ({mission.duration_s:.1f} s), the autopilot lands")
    tasks = []
    try:
        if not opts.from_vehicle:
            await vehicle.open()
        tasks = [asyncio.ensure_future(loop.run(stop)), asyncio.ensure_future(vehicle.run_services(stop))]

        async def progress():
            while not stop.is_set():
                prog.status(_status_line(seq, loop, vehicle))
                try:
                    await asyncio.wait_for(stop.wait(), 0.25)
                except asyncio.TimeoutError:
                    pass

        tasks.append(asyncio.ensure_future(progress()))
        await seq.run()
    finally:
        stop.set()
        for t in tasks:
            try:
                await asyncio.wait_for(t, 2.0)
            except (asyncio.TimeoutError, asyncio.CancelledError):
                t.cancel()
            except Exception:  # noqa: BLE001
                log.exception("task failed")
        prog.close()
        await vehicle.close()
        restore_priority()
        tlog.close()
        if own_mock is not None and mock is None:
            own_mock.stop()
    wall = time.perf_counter() - wall0
    flog = flight_log(loop, seq)
    startup_s = first_setpoint[0] - t_start if first_setpoint else None
    metrics = flight_metrics(sc, mission, seq, loop, vehicle, flog, wall, opts, run_dir)
    metrics["fly"]["startup_s"] = startup_s
    metrics["fly"]["kernels"] = kernels
    metrics["targets_met"], metrics["result"] = verdict(metrics)
    if not getattr(vehicle, "found", True):  # nothing answered: a failed start, not a flight -- keep no run folder
        events_f.close()
        _remove_run_dir(run_dir, created)
        metrics["fly"]["run_dir"] = None
        say_out = f"no autopilot answered: nothing was flown, run folder {run_dir} removed"
        prog.message(say_out)
        return FlightResult(metrics, run_dir, flog, seq, loop, own_mock)
    from offboard.runtime.csvlog import write_log_csv

    write_log_csv(run_dir / "controller.csv", flog)  # (a header only when the controller never flew)
    (run_dir / "metrics.json").write_text(json.dumps(metrics, indent=1, sort_keys=True, default=_json_default))
    if opts.plots and len(flog["t"]):
        try:
            from offboard.runtime.plots import flight_plots

            metrics["plots"] = flight_plots(flog, run_dir, metrics)
        except Exception as exc:  # noqa: BLE001 - a plot must not fail a flight
            say(f"plots failed: {exc}")
    events_f.close()
    return FlightResult(metrics, run_dir, flog, seq, loop, own_mock)


def _priority(opts: FlyOptions, say, url: str):
    """Raise the loop thread's priority in real time (nothing to gain in lockstep); returns the undo."""
    from offboard.runtime.priority import on_this_machine, raise_priority

    if opts.lockstep:
        return lambda: None
    if opts.rt_priority == "auto" and on_this_machine(url):
        say("normal priority: the vehicle is on this machine (loopback link), and SCHED_FIFO would take the CPU "
            "from its simulator (--rt-priority N forces it)")
        return lambda: None
    text, restore = raise_priority(opts.rt_priority)
    say(text)
    return restore


def _predict_s(predict_ms) -> float | str:
    """--predict-ms: "auto" or a number of milliseconds (0: off) -> the loop's predict_s."""
    if isinstance(predict_ms, str):
        if predict_ms.strip().lower() == "auto":
            return "auto"
        try:
            predict_ms = float(predict_ms)
        except ValueError:
            raise ConfigError(f"--predict-ms must be 'auto' or a number of ms, got {predict_ms!r}") from None
    if not (math.isfinite(predict_ms) and 0.0 <= predict_ms <= 1000.0):
        raise ConfigError(f"--predict-ms must be 'auto' or 0..1000 ms, got {predict_ms!r}")
    return predict_ms * 1e-3


def _warm_up(ctl, make_plan, sc) -> None:
    """Load every compiled kernel before the loop runs (a first call can take ~0.5 s): the controller, the
    trajectory and plan code."""
    from offboard.state import VehicleState

    st = VehicleState.make(p=sc.initial.p)
    ctl.update(0.0, st, Reference.hover(sc.initial.p))
    ctl.reset(st)
    try:
        make_plan(np.array(sc.initial.p) + [0.0, 0.0, 3.0], 0.0, True, np.array(sc.initial.p) + [0.0, 0.0, 3.0])
    except Exception:  # noqa: BLE001 - the real plan reports its own errors
        pass


def fly(opts: FlyOptions, **kw) -> FlightResult:
    return asyncio.run(fly_async(opts, **kw))


def start_bundled_mock(opts: FlyOptions, sc, rate: float, run_dir: Path, say=None, meanwhile=None):
    from offboard.runtime import mock as M

    in_thread = opts.mock_in_thread if opts.mock_in_thread is not None else opts.lockstep
    if opts.mock_airborne or opts.mock_kw:
        in_thread = True
    if in_thread:
        kw = dict(opts.mock_kw)
        if opts.mock_airborne:
            kw["initial_state"] = sc.initial
        return M.start_in_thread(sc.vehicle, personality=opts.personality, lockstep=opts.lockstep, rate_hz=rate,
                                 seed=opts.seed, log_path=run_dir / "mock.log", say=say, **kw)
    return M.start_subprocess(_resolve(opts.config), personality=opts.personality, lockstep=opts.lockstep,
                              rate_hz=rate, seed=opts.seed, log_path=run_dir / "mock.log", say=say,
                              meanwhile=meanwhile)


# =================================================================================================
# results
# =================================================================================================
def flight_log(loop: ControlLoop, seq: FlightSequence) -> dict:
    """The per-step log as named arrays (the layout of offboard/runtime/csvlog.py).

    ``t`` is flight time: seconds since the flight plan started (the same clock as ``t_plan`` of the flight
    plan, continued through any hold plan after it); ``t_clock`` is the loop's own clock at the step (the host's
    ``time.monotonic()`` in real time, vehicle time in lockstep), ``t_state`` the vehicle time of the state used."""
    a = loop.log_array()
    rec = a[:, L.COL_REC]
    t_clock = a[:, L.COL_T]
    t0 = seq.t_plan_start if seq.t_plan_start is not None else (float(t_clock[0]) if len(t_clock) else 0.0)
    out = {
        "t": t_clock - t0, "plan": a[:, L.COL_PLAN], "t_plan": a[:, L.COL_TPLAN], "segment": a[:, L.COL_SEG],
        "p": a[:, 3:6], "v": a[:, 6:9], "q": a[:, 9:13], "w": a[:, 13:16],
        "p_ref": a[:, L.COL_PREF], "yaw_ref": a[:, L.COL_YAWREF], "e": a[:, L.COL_ETRUE],
        **{name: rec[:, sl] for name, sl in REC_FIELDS.items()},  # offboard/control/base.py
        "u_thrust": a[:, L.COL_U], "state_age": a[:, L.COL_AGE], "latency": a[:, L.COL_LAT],
        "ref_used": a[:, L.COL_REFUSED], "t_state": a[:, L.COL_TSTATE], "tx_seq": a[:, L.COL_TXSEQ],
        "t_clock": t_clock,
        "predict": a[:, L.COL_PREDICT],
    }
    return out


def _seg_names(seq) -> list[str]:
    return [s.name for s in seq.plan.segments] if seq.plan is not None else []


def flight_metrics(sc, mission, seq: FlightSequence, loop: ControlLoop, vehicle, flog: dict, wall: float,
                   opts: FlyOptions, run_dir: Path) -> dict:
    names = _seg_names(seq)
    m_idx = names.index("mission") if "mission" in names else -1
    sel = (flog["segment"] == m_idx) & (flog["plan"] == (seq.plan_id if seq.plan_id is not None else -1))
    t = flog["t_plan"][sel]
    ok = seq.outcome == "completed"
    failure = seq.failure or (None if ok else (str(seq.fault) if seq.fault else seq.abort_reason))
    if len(t):
        seg = seq.plan.segments[m_idx]
        tm = t - seg.start
        err = np.linalg.norm(flog["e"][sel], axis=1)
        full = seg.duration
        flown = float(tm[-1]) + 1.0 / loop.rate_hz
        m = tracking_metrics(tm, err, flog["thrust_n"][sel], np.full((len(tm), 3), np.nan), min(full, flown))
        if flown < full - 2.0 / loop.rate_hz and not ok:  # cut short by a failure: no steady state to judge
            m["max_error_after_settle_m"] = None
            m["settling_time_by_band_s"] = dict.fromkeys(m["settling_time_by_band_s"])
        m_hat = float(flog["m_hat"][sel][-1])
        i_hat = [float(x) for x in flog["I_hat"][sel][-1]]
        flags = flog["flags"][sel]
        satfrac = {k: float(np.mean(flags[:, i] > 0.5)) for i, k in enumerate(("thrust", "tilt", "rate", "torque"))}
        max_e = float(np.max(err))
        m["heading_error_p95_rad"] = heading_error_p95(flog["q"][sel], flog["yaw_ref"][sel])
        m["rate_limit_active_fraction"] = satfrac["rate"]
    else:
        m = {"settling_time_s": None, "max_error_after_settle_m": None,
             "settling_time_by_band_s": {band_key(b): None for b in CLAIM_BANDS_M}, "rmse_last_half_m": None,
             "error_at_s": {"5": None, "10": None, "20": None}, "thrust_n": None, "torque_nm": None}
        m_hat, i_hat, satfrac, max_e, flown = None, None, None, None, 0.0
        m["heading_error_p95_rad"] = m["rate_limit_active_fraction"] = None
    all_err = np.linalg.norm(flog["e"], axis=1) if len(flog["t"]) else np.zeros(0)
    mock = opts.connect is None
    st = vehicle.stats
    metrics = {
        "ok": ok,
        "failure": failure,
        "scenario": sc.name,
        "config": str(sc.source),  # for `offboard replay` of this run
        "mission": mission.name,
        "controller": _controller_name(sc, opts),
        "output": "position_target" if opts.controller in BASELINES else sc.setup.output,
        "disturbance": sc.disturbance,
        **m,
        "mass_estimate": m_hat,
        "inertia_estimate": i_hat,
        "true_mass_kg": sc.vehicle.mass_kg if mock else None,
        "true_inertia_kg_m2": list(sc.vehicle.inertia_kg_m2) if mock else None,
        "saturation_fraction": satfrac,
        "sim_time_s": flown,
        "wall_time_s": wall,
        "realtime_factor": (seq.loop.now() - (seq.t_plan_start or 0.0)) / wall if opts.lockstep and wall else None,
        "setup": setup_meta(sc.setup),  # nominal, bounds, limits: what `offboard report` draws the run against
        "fly": {
            "outcome": seq.outcome,
            "autopilot": vehicle.profile.name if vehicle.profile else None,
            "backend": vehicle.backend,
            "link": vehicle.url,
            "bundled_mock": mock,
            "lockstep": opts.lockstep,
            # the horizon flown [ms]: the median over the controller's steps with "auto" (the per-step value is
            # the CSV's predict column); predict_mode "auto" or "fixed"; delay_estimate: the link delay estimator
            "predict_ms": (float(np.median(flog["predict"])) * 1e3 if len(flog["predict"]) else 0.0)
            if loop.predict_auto else loop.predict_s * 1e3,
            "predict_mode": "auto" if loop.predict_auto else ("off" if loop.predict_s == 0.0 else "fixed"),
            "delay_estimate": loop.delay.summary() if loop.delay is not None else None,
            "state_rate_hz": seq.state_rate_hz,  # measured before take-off (vehicle time)
            "final_mode": seq.final_mode,
            "final_armed": seq.final_armed,
            "handed_back_to": seq.handed_back_to,
            "fault": None if seq.fault is None else {"kind": seq.fault.kind, "detail": seq.fault.detail},
            "faults": [{"kind": x.kind, "detail": x.detail} for x in seq.faults],
            "aborted_by": seq.abort_reason,
            "plan": [{"segment": s.name, "start_s": s.start, "duration_s": s.duration}
                     for s in (seq.plan.segments if seq.plan else [])],
            "max_error_whole_flight_m": float(np.max(all_err)) if len(all_err) else None,
            "max_error_mission_m": max_e,
            "events": [f"t={e['t']:.3f} [{e['phase']}] {e['text']}" for e in seq.events],
            "statustext": [str(s) for s in vehicle.statustexts],
            "loop": loop.stats.summary(),
            "link_stats": {"rx_messages": st.rx_messages, "rx_bad": st.rx_bad, "tx_messages": st.tx_messages,
                           "tx_errors": st.tx_errors, "states": vehicle.states,
                           "state_rejected": dict(vehicle.assembler.rejected)},
            "timesync": rtt_summary(vehicle.timesync),
            "run_dir": str(run_dir),
        },
    }
    return metrics


def _controller_name(sc, opts: FlyOptions) -> str:
    return opts.controller if opts.controller in BASELINES else sc.controller


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def _fmt(x, unit="", nd=3) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(_fmt(v, "", nd) for v in x) + "]" + (f" {unit}" if unit else "")
    return f"{x:.{nd}f}{(' ' + unit) if unit else ''}"


def print_summary(m: dict, out=sys.stdout) -> None:
    """The end-of-flight table: tracking metrics over the mission (as `offboard sim`), then the flight."""
    f = m["fly"]
    lp = f["loop"]

    def q(d, unit, nd=3):
        if d["p50"] is None:
            return "n/a"
        return f"p50 {d['p50']:.{nd}f} / p99 {d['p99']:.{nd}f} / max {d['max']:.{nd}f} {unit}"

    true_m = f" ({m['true_mass_kg']} kg)" if m.get("true_mass_kg") is not None else ""
    thr = m.get("thrust_n") or {}
    sat = m.get("saturation_fraction")
    rows = [
        ("result", m.get("result") or ("ok" if m["ok"] else f"FAILED: {m['failure']}")),
        ("scenario / mission / controller", f"{m['scenario']} / {m['mission']} / {m['controller']}"),
        ("autopilot / link", f"{f['autopilot']} / {f['link']}{' (bundled mock)' if f['bundled_mock'] else ''}"),
        ("flight", f"{f['outcome']}; handed back to {f['handed_back_to']}; ended in {f['final_mode']} "
                   f"({'armed' if f['final_armed'] else 'disarmed'})"),
        ("settling time (|e| <= 0.05 m)", _fmt(m["settling_time_s"], "s", 2) if m["settling_time_s"] is not None
         else "never"),
        ("max |e| after settling", _fmt(m["max_error_after_settle_m"], "m", 4)),
        ("RMS |e|, last half", _fmt(m["rmse_last_half_m"], "m", 4)),
        ("heading error p95", _fmt(m.get("heading_error_p95_rad"), "rad", 3)),
        ("max |e| mission / whole flight", f"{_fmt(f['max_error_mission_m'], '', 4)} / "
                                           f"{_fmt(f['max_error_whole_flight_m'], 'm', 4)}"),
        ("mass estimate (true)", f"{_fmt(m['mass_estimate'], 'kg')}{true_m}"),
        ("thrust max / min / RMS last 10 s", f"{_fmt(thr.get('max'), '', 1)} / {_fmt(thr.get('min'), '', 1)} / "
                                             f"{_fmt(thr.get('rms_last_10s'), '', 1)} N"),
        ("time saturated (thrust/tilt/rate)",
         " / ".join(f"{100 * sat[k]:.1f}%" for k in ("thrust", "tilt", "rate")) if sat else "n/a"),
        ("loop", f"{lp['mode']}, {lp['steps']} steps at {lp['rate_hz']:g} Hz"
                 + (f" (achieved {lp['achieved_rate_hz']:.1f} Hz)" if lp.get("achieved_rate_hz") else "")
                 + f", {lp['overruns']} overruns, {lp['skipped_ticks']} skipped"),
    ]
    if "period_jitter_ms" in lp:
        rows.append(("period jitter", q(lp["period_jitter_ms"], "ms")))
    rows += [("state age at the step", q(lp["state_age_ms"], "ms")),
             ("state-to-setpoint latency", q(lp["state_to_setpoint_latency_ms"], "ms")),
             ("CPU per step", q(lp["cpu_per_step_us"], "us", 0)),
             ("flight time / wall time", f"{m['sim_time_s']:.1f} s mission / {m['wall_time_s']:.1f} s wall"
                                         + (f" ({m['realtime_factor']:.1f}x real time)" if m.get("realtime_factor")
                                            else "")),
             ("start-up (command -> first setpoint)", _fmt(f.get("startup_s"), "s", 1)
              + (f", controller kernels {f['kernels']}" if f.get("kernels") else "")),
             ("run folder", f["run_dir"] or "none kept (nothing was flown)")]
    w = max(len(r[0]) for r in rows)
    for k, v in rows:
        print(f"  {k:<{w}}  {v}", file=out)


__all__ = ["FlyOptions", "FlightResult", "StartupInterrupted", "fly", "fly_async", "load_mission", "load_fly_scenario", "print_summary",
           "DEFAULT_CONFIG", "DEFAULT_MISSION"]

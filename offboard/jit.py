"""Which implementation the numeric kernels run as: numba-compiled, or the same source as plain Python/numpy.

Every kernel (``@njit(cache=True)`` in offboard/math, offboard/control, sitl_mock) is ordinary Python that numba
can compile.  Compiling costs ~15 s on an idle 2-core machine and one to two minutes on a loaded one, once: numba
caches the machine code next to the sources (``__pycache__/*.nbi``, ``*.nbc``).  Measured on this machine
class (``python tools/bench/jit.py``):

                                   idle (load 0.3)          loaded (load 11, shared 2 cores)
    ASMC update, one call          numba 6 us / Python 290  numba 45 us / Python 1280   (budget at 250 Hz: 4000)
    mock physics step (1 kHz)      numba 1 us / Python 200  numba 4 us / Python 780     (budget: 1000 us)
    compile from an empty cache    controller 16 s, mock 13 s   controller 98 s, mock 71 s

So one 250 Hz controller does not need numba, while campaigns (millions of steps) do.  The real-time mock
does: in plain Python it cannot keep real time on a loaded machine (stale-state failsafe at load 5).
Measured from fresh clones: at load ~5 the first `offboard fly` starts in 28 s with the plain-Python
controller; at load ~10 it starts in 53 s that way and in 145 s when it compiles the controller too (and at
that load real-time flights failed in both modes: the machine, not the controller's implementation).
The policy, chosen per process before any kernel module is imported (``configure``):

* ``auto`` (``offboard fly``, ``replay``, ``report``, the Python API): numba when its cache is known to be
  complete (the stamp written by :func:`compile_all`), plain Python otherwise -- a first flight never waits
  for the controller's compiler.
* ``on`` (``offboard sim``, ``campaign``): numba; the kernels are compiled first if the cache is not complete,
  announced with progress (:func:`ensure_compiled`, which writes the stamp so that it happens once).
  ``OFFBOARD_JIT=on offboard fly`` compiles what it flies, announced, while the bundled mock's child compiles
  its own (in parallel; neither counts against a start-up timeout).
* ``off``: plain Python everywhere (``OFFBOARD_JIT=off offboard fly`` flies it so).

The bundled mock in real time is the exception (offboard/runtime/mock.py): its 1 kHz physics, rate loop and
telemetry in plain Python fall behind real time on a loaded machine (measured: a stale-state failsafe), so
its process always runs numba (``OFFBOARD_JIT=off`` aside) -- except the kernels only its navigator calls
from Python (offboard.control's PID path, 250 Hz in AUTO modes), which stay plain Python there: that halves
its first compile (measured at load 11: 63 s instead of 109 s).  The compile is announced and not counted
against the mock's start-up timeout.  In lockstep it runs in our process, in our mode (timing does not matter there).

``OFFBOARD_JIT=auto|on|off`` (or ``offboard --jit``) overrides the command's default; ``NUMBA_DISABLE_JIT=1``
set by the user is respected.  The choice is exported in ``NUMBA_DISABLE_JIT`` so that child processes (the
bundled mock, campaign workers) run the same way.  ``offboard compile`` compiles everything ahead.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import time
from pathlib import Path

MODES = ("auto", "on", "off")
ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("offboard", "sitl_mock")
STAMP_NAME = "offboard-kernels.json"

_active: str | None = None  # "numba" or "python" once configured


def kernel_sources() -> list[Path]:
    """Every source file of the two packages that defines a numba kernel."""
    out = []
    for pkg in PACKAGES:
        for f in sorted((ROOT / pkg).rglob("*.py")):
            try:
                if any(line.lstrip().startswith("@njit") for line in f.read_text(encoding="utf-8").splitlines()):
                    out.append(f)
            except OSError:
                pass
    return out


def _stamp_path() -> Path:
    d = os.environ.get("NUMBA_CACHE_DIR")
    return Path(d) / STAMP_NAME if d else ROOT / "offboard" / "__pycache__" / STAMP_NAME


def _fingerprint() -> str:
    import numba  # the version is part of the cache key

    h = hashlib.sha256()
    h.update(f"{sys.version}|{numba.__version__}|{os.environ.get('NUMBA_CACHE_DIR', '')}".encode())
    for f in kernel_sources():
        st = f.stat()
        h.update(f"{f.relative_to(ROOT)}|{st.st_mtime_ns}|{st.st_size}".encode())
    return h.hexdigest()


def caches_present(packages: tuple[str, ...] = PACKAGES, only: set[str] | None = None) -> bool:
    """Each kernel module of ``packages`` has a numba cache index newer than its source (in ``__pycache__``
    next to it, or anywhere under NUMBA_CACHE_DIR).  A good guess of "no compile needed", not a guarantee."""
    user_dir = os.environ.get("NUMBA_CACHE_DIR")
    for f in kernel_sources():
        rel = f.relative_to(ROOT)
        if rel.parts[0] not in packages or (only is not None and rel.as_posix() not in only):
            continue
        src = f.stat().st_mtime
        where = Path(user_dir).rglob(f"{f.stem}.*.nbi") if user_dir else (f.parent / "__pycache__").glob(
            f"{f.stem}.*.nbi")
        if not any(i.stat().st_mtime >= src for i in where):
            return False
    return True


_caches_present = caches_present


def kernels_cached() -> bool:
    """True when compile_all() ran for exactly these sources, this numba and this Python, and the caches exist."""
    p = _stamp_path()
    try:
        stamp = json.loads(p.read_text())
    except (OSError, ValueError):
        return False
    try:
        return stamp.get("fingerprint") == _fingerprint() and _caches_present()
    except Exception:  # noqa: BLE001 - any doubt: not cached
        return False


def _set_disable(disable: bool) -> None:
    os.environ["NUMBA_DISABLE_JIT"] = "1" if disable else "0"
    if "numba.core.config" in sys.modules:
        sys.modules["numba.core.config"].DISABLE_JIT = disable


def active() -> str:
    """'numba' or 'python': how the kernels of this process actually run (their modules decide at import)."""
    mod = sys.modules.get("offboard.math.rotations")
    if mod is not None:
        return "python" if type(mod.quat_mul).__name__ == "function" else "numba"
    if _active is not None:
        return _active
    return "python" if os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0") else "numba"


def configure(default: str = "auto") -> str:
    """Choose numba or plain Python for this process (and its children); call before importing any kernel.

    ``default`` is the command's policy (auto / on / off), overridden by ``OFFBOARD_JIT``.  Returns the mode
    chosen ('numba' or 'python'); if a kernel module was already imported, its mode is kept and returned."""
    global _active
    mode = os.environ.get("OFFBOARD_JIT", default).strip().lower() or default
    if mode not in MODES:
        raise ValueError(f"OFFBOARD_JIT must be one of {', '.join(MODES)}, got {mode!r}")
    if "offboard.math.rotations" in sys.modules:
        _active = active()
        return _active
    if os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0") and "OFFBOARD_JIT" not in os.environ:
        _active = "python"  # the user's own NUMBA_DISABLE_JIT=1
    elif mode == "off":
        _active = "python"
    elif mode == "on":
        _active = "numba"
    else:
        _active = "numba" if kernels_cached() else "python"
    _set_disable(_active == "python")
    return _active


def compile_all(say=None) -> float:
    """Compile (or load from the cache) every kernel through the code paths the commands use, then write the
    stamp.  ``say(text)`` gets one line per step.  Returns the wall time [s].  Needs numba mode."""
    say = say or (lambda text: None)
    if active() != "numba":
        raise RuntimeError("compile_all needs numba: configure('on') before importing the kernels")
    t_all = time.perf_counter()
    steps = _steps()
    for i, (name, fn) in enumerate(steps, 1):
        t0 = time.perf_counter()
        say(f"[{i}/{len(steps)}] {name} ...")
        fn()
        say(f"[{i}/{len(steps)}] {name}: {time.perf_counter() - t0:.1f} s")
    p = _stamp_path()
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps({"fingerprint": _fingerprint(), "written": time.strftime("%Y-%m-%d %H:%M:%S")}))
    except OSError as exc:  # a read-only checkout: numba then caches elsewhere, and `auto` stays plain Python
        say(f"cannot write {p} ({exc}): `auto` will keep using plain Python")
    return time.perf_counter() - t_all


def ensure_compiled(say=None) -> float | None:
    """In numba mode: compile_all() unless the cache is complete (announced through ``say``).  Returns the
    compile time [s], or None when nothing had to be done (plain-Python mode or a complete cache)."""
    if active() != "numba" or kernels_cached():
        return None
    say = say or (lambda text: None)
    say("compiling the numeric kernels with numba (once; cached next to the sources; "
        "~15 s on an idle machine, a minute or more on a loaded one)")
    dt = compile_all(say)
    say(f"kernels compiled in {dt:.1f} s")
    return dt


def _steps():
    """The warm-ups: every controller in both output modes, the trajectories, the mock (ideal and with motors,
    both personalities), one short closed loop."""

    def controllers():
        import numpy as np

        from offboard.control.base import ControllerSetup
        from offboard.control.registry import CONTROLLERS, make_controller
        from offboard.state import Reference, VehicleState

        st = VehicleState.make(p=(0.0, 0.0, -1.0))
        ref = Reference.hover((0.0, 0.0, -1.0))
        for name in CONTROLLERS:
            for output in ("rates", "torque"):
                ctl = make_controller(name, ControllerSetup(output=output), None)
                ctl.update(0.0, st, ref)
                ctl.reset(st)
        from offboard.math import rotations  # noqa: F401 - the rest of the math kernels used by the link

        rotations.quat_from_axis_angle(np.array((0.0, 0.0, 1.0)), 0.1)

    def mock():
        from offboard.runtime.mock import warm_up_mock
        from offboard.scenario import load_scenario

        sc = load_scenario(ROOT / "configs/paper_realistic.yaml")  # the personalities need motors
        for personality in ("px4", "ardupilot"):
            warm_up_mock(sc.vehicle, personality)

    def sim():
        from dataclasses import replace

        from offboard.scenario import load_scenario
        from offboard.sim import simulate

        for cfg in ("configs/paper_realistic.yaml", "configs/paper.yaml"):
            sc = load_scenario(ROOT / cfg)
            simulate(replace(sc, duration_s=0.05))

    return [("controllers (asmc, smc, pid, backstepping, geometric)", controllers),
            ("bundled mock (vehicle, PX4 rate loop, mixer, autopilots)", mock),
            ("in-process simulation", sim)]


__all__ = ["configure", "active", "kernels_cached", "compile_all", "ensure_compiled", "MODES"]

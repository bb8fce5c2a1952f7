"""The bundled mock vehicle for ``offboard fly`` without ``--connect``: sitl_mock on a loopback UDP port.

Real time: the mock runs in a *subprocess* (its physics at 1 kHz would otherwise share the interpreter lock
with our 250 Hz loop and add milliseconds of jitter).  Lockstep: it runs in a thread of this process (the two
take turns anyway, and tests can look inside it).  Either way it listens on an ephemeral port of 127.0.0.1
(``udpin``, answering whoever talks) and we connect with ``udpout://127.0.0.1:PORT``.

    python -m offboard.runtime.mock SCENARIO.yaml --personality px4 [--lockstep --rate 250] [--seed N]

is the subprocess' entry point: it prints ``READY <port>`` once listening and stops when its stdin closes
(so it never outlives the app) or on SIGTERM.
"""

from __future__ import annotations

import argparse
import logging
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path



@dataclass
class BundledMock:
    url: str
    personality: str
    server: MockServer | None = None
    proc: subprocess.Popen | None = None
    log_file: object = None
    _handlers: list = field(default_factory=list)

    def stop(self) -> None:
        if self.server is not None:
            try:
                self.server.stop()
            finally:
                for lg, h in self._handlers:
                    lg.removeHandler(h)
                    h.close()
                self._handlers.clear()
        if self.proc is not None and self.proc.poll() is None:
            try:
                self.proc.stdin.close()
            except OSError:
                pass
            try:
                self.proc.wait(5.0)
            except subprocess.TimeoutExpired:
                self.proc.terminate()
                try:
                    self.proc.wait(5.0)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
        if self.log_file is not None:
            self.log_file.close()
            self.log_file = None


def server_config(vehicle, *, personality: str, lockstep: bool, rate_hz: float, seed: int = 0, **kw) -> ServerConfig:
    """The bundled mock's config: link 0 is the app's (an ephemeral loopback port); ``links`` in kw adds more
    after it (e.g. a GCS link a recorder listens on).

    The estimator: in real time the mock publishes what a real PX4 SIH's EKF2 does (125 Hz, noise, a short boot
    phase; sitl_mock/estimator.py); in lockstep -- the deterministic CI flight, one control step per state --
    the true state at every step (an estimator at its own rate would set the control rate instead)."""
    from sitl_mock.estimator import EstimatorModel
    from sitl_mock.server import ServerConfig

    links = ["udpin://127.0.0.1:0"] + list(kw.pop("links", []))
    if lockstep:
        kw.setdefault("estimator", EstimatorModel.ideal())
    return ServerConfig(vehicle=vehicle, personality=personality, links=links, lockstep=lockstep,
                        lockstep_period_s=1.0 / rate_hz, seed=seed, status_interval_s=0, **kw)


def _announce_compile(say, who: str) -> None:
    from offboard import jit

    if say is not None and jit.active() == "numba" and not jit.caches_present():
        say(f"{who}: compiling its numeric kernels with numba (once; not counted against any start-up timeout)")


def warm_up_mock(vehicle, personality: str = "px4") -> None:
    """Run the bundled mock's kernels once (numba compiles them if it has no cache): the one door through
    which offboard warms the mock (offboard/jit.py's `offboard compile` uses it)."""
    from sitl_mock.warmup import warm_up

    warm_up(vehicle, personality)


def start_in_thread(vehicle, *, personality: str = "px4", lockstep: bool = True, rate_hz: float = 250.0,
                    seed: int = 0, log_path: Path | None = None, say=None, timeout_s: float = 15.0,
                    **kw) -> BundledMock:
    """A MockServer in a thread of this process (kw: more ServerConfig fields, e.g. initial_state, params,
    link_faults, vehicle_faults).  Its kernels are warmed up (compiled, if numba has no cache) here first, so
    ``timeout_s`` [s] bounds only the opening of its links; ``say(text)`` announces a compile."""
    from sitl_mock.warmup import warm_up

    _announce_compile(say, "the bundled mock")
    warm_up(vehicle, personality)
    handlers = []
    if log_path is not None:
        lg = logging.getLogger("sitl_mock")
        h = logging.FileHandler(log_path)
        h.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
        lg.addHandler(h)
        lg.setLevel(logging.INFO)
        lg.propagate = False
        handlers.append((lg, h))
    from sitl_mock.server import MockServer

    cfg = server_config(vehicle, personality=personality, lockstep=lockstep, rate_hz=rate_hz, seed=seed, **kw)
    try:
        server = MockServer(cfg).start_in_thread(timeout=timeout_s)
    except BaseException:
        for lg, h in handlers:
            lg.removeHandler(h)
            h.close()
        raise
    return BundledMock(f"udpout://127.0.0.1:{server.local_port(0)}", personality, server=server,
                       _handlers=handlers)


def start_subprocess(scenario_path: str, *, personality: str = "px4", lockstep: bool = False,
                     rate_hz: float = 250.0, seed: int = 0, log_path: Path | None = None,
                     timeout_s: float = 60.0, say=None, meanwhile=None) -> BundledMock:
    """The mock in a child process (its own interpreter and core); returns once it listens.  ``meanwhile()``
    (optional) runs right after the child is spawned, while it starts (the app compiles its controller then).

    The child reports ``WARMUP <mode>`` before warming up its kernels and ``READY <port>`` once listening:
    ``timeout_s`` [s] bounds each of the two waits around the warm-up, not the warm-up itself (a first numba
    compile on a loaded machine takes a minute; its end is awaited as long as the child lives, and
    ``say(text)`` announces it).  An exception here (Ctrl-C included) kills the child."""
    cmd = [sys.executable, "-m", "offboard.runtime.mock", str(scenario_path), "--personality", personality,
           "--rate", str(rate_hz), "--seed", str(seed)]
    if lockstep:
        cmd.append("--lockstep")
    log_file = open(log_path, "w") if log_path is not None else subprocess.DEVNULL
    env = dict(os.environ)
    if env.get("OFFBOARD_JIT", "").strip().lower() != "off":
        env["NUMBA_DISABLE_JIT"] = "0"  # real-time physics needs the compiled kernels (offboard/jit.py)
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=log_file, text=True,
                            start_new_session=True, env=env)  # Ctrl-C reaches the app only: it hands back, then stops us
    lines: queue.Queue = queue.Queue()

    def read():
        for line in proc.stdout:
            lines.put(line.strip())
            if line.startswith("READY "):
                break
        lines.put(None)  # EOF or done

    threading.Thread(target=read, daemon=True).start()

    def fail(why: str):
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        if log_file is not subprocess.DEVNULL:
            log_file.close()
        tail = Path(log_path).read_text()[-2000:] if log_path is not None else ""
        return RuntimeError(f"the bundled mock {why}{': ' + tail if tail else ''}")

    t_warm = [None, 0.0]  # when the warm-up began, when progress was last said

    def next_line(limit: float | None):
        """The child's next line; None at EOF; raises queue.Empty after ``limit`` s (None: no limit)."""
        t_end = None if limit is None else time.monotonic() + limit
        while True:
            wait = 0.2 if t_end is None else min(0.2, t_end - time.monotonic())
            if wait <= 0:
                raise queue.Empty
            try:
                return lines.get(timeout=wait)
            except queue.Empty:
                now = time.monotonic()
                if t_warm[0] is not None and say is not None and now - t_warm[1] >= 10.0:
                    t_warm[1] = now
                    say(f"the bundled mock: still compiling ({now - t_warm[0]:.0f} s)")

    try:
        if meanwhile is not None:
            meanwhile()
        port = None
        warming = False
        while port is None:
            try:
                line = next_line(None if warming else timeout_s)
            except queue.Empty:
                raise fail(f"did not {'listen' if warming else 'start'} within {timeout_s:g} s") from None
            if line is None:
                raise fail(f"exited with code {proc.wait()} before it listened")
            if line.startswith("WARMUP"):
                warming = True
                if say is not None and line.split()[1:2] == ["compile"]:
                    t_warm[0] = t_warm[1] = time.monotonic()
                    say("the bundled mock: compiling its numeric kernels with numba (once; not counted against "
                        "the start-up timeout)")
            elif line.startswith("WARMED"):
                warming = False
                if t_warm[0] is not None and say is not None:
                    say(f"the bundled mock: compiled in {time.monotonic() - t_warm[0]:.1f} s (cached from now on)")
            elif line.startswith("READY "):
                port = int(line.split()[1])
    except BaseException as exc:
        if not isinstance(exc, RuntimeError):
            fail("was stopped")
        raise
    return BundledMock(f"udpout://127.0.0.1:{port}", personality, proc=proc,
                       log_file=log_file if log_file is not subprocess.DEVNULL else None)


NAVIGATOR_KERNEL_MODULES = ("offboard.control.record", "offboard.control.saturation",
                            "offboard.control.thrust_attitude", "offboard.control.pid")


def _navigator_kernels_in_python() -> None:
    """In the compiled mock process, leave the kernels that only its navigator calls from Python (the PID of
    AUTO modes at 250 Hz: ~0.3 ms a call as plain Python) uncompiled: about half of the mock's first-start
    compile.  The physics, rate loop, mixer and the rotations they call stay compiled.  Call before anything
    imports those modules (numba decides per function when its module is imported)."""
    if os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"):
        return  # everything plain Python anyway
    import numba.core.config as nconf

    import offboard.math.projection  # noqa: F401 - compiled: the plant's kernels call these
    import offboard.math.rotations  # noqa: F401
    import offboard.math.small  # noqa: F401
    if any(m in sys.modules for m in NAVIGATOR_KERNEL_MODULES):
        return
    nconf.DISABLE_JIT = True
    try:
        for m in NAVIGATOR_KERNEL_MODULES:
            __import__(m)
    finally:
        nconf.DISABLE_JIT = False


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m offboard.runtime.mock")
    ap.add_argument("scenario")
    ap.add_argument("--personality", choices=("px4", "ardupilot"), default="px4")
    ap.add_argument("--lockstep", action="store_true")
    ap.add_argument("--rate", type=float, default=250.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    done = threading.Event()
    serving = threading.Event()

    def on_term(*a):
        if not serving.is_set():
            raise SystemExit(143)  # still starting: nothing to shut down but ourselves
        done.set()

    signal.signal(signal.SIGTERM, on_term)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the app decides when we stop (after its hand-back)

    def watch_stdin():
        try:
            sys.stdin.read()
        finally:
            done.set()
            if not serving.is_set():
                os._exit(0)  # the app is gone while we were starting: never outlive it

    threading.Thread(target=watch_stdin, daemon=True).start()
    _navigator_kernels_in_python()
    from offboard import jit
    from sitl_mock.server import MockServer
    from offboard.scenario import load_scenario
    from sitl_mock.warmup import warm_up

    sc = load_scenario(args.scenario)
    compiling = jit.active() == "numba" and not jit.caches_present(("sitl_mock",))
    print(f"WARMUP {'compile' if compiling else 'cached' if jit.active() == 'numba' else 'python'}", flush=True)
    warm_up(sc.vehicle, args.personality)
    print("WARMED", flush=True)
    cfg = server_config(sc.vehicle, personality=args.personality, lockstep=args.lockstep, rate_hz=args.rate,
                        seed=args.seed)
    server = MockServer(cfg).start_in_thread()
    serving.set()
    print(f"READY {server.local_port(0)}", flush=True)
    done.wait()
    server.stop()
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())

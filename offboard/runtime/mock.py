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
import signal
import subprocess
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path

from sitl_mock.estimator import EstimatorModel
from sitl_mock.server import MockServer, ServerConfig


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
    links = ["udpin://127.0.0.1:0"] + list(kw.pop("links", []))
    if lockstep:
        kw.setdefault("estimator", EstimatorModel.ideal())
    return ServerConfig(vehicle=vehicle, personality=personality, links=links, lockstep=lockstep,
                        lockstep_period_s=1.0 / rate_hz, seed=seed, status_interval_s=0, **kw)


def start_in_thread(vehicle, *, personality: str = "px4", lockstep: bool = True, rate_hz: float = 250.0,
                    seed: int = 0, log_path: Path | None = None, **kw) -> BundledMock:
    """A MockServer in a thread of this process (kw: more ServerConfig fields, e.g. initial_state, params,
    link_faults, vehicle_faults)."""
    handlers = []
    if log_path is not None:
        lg = logging.getLogger("sitl_mock")
        h = logging.FileHandler(log_path)
        h.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
        lg.addHandler(h)
        lg.setLevel(logging.INFO)
        lg.propagate = False
        handlers.append((lg, h))
    cfg = server_config(vehicle, personality=personality, lockstep=lockstep, rate_hz=rate_hz, seed=seed, **kw)
    server = MockServer(cfg).start_in_thread()
    return BundledMock(f"udpout://127.0.0.1:{server.local_port(0)}", personality, server=server,
                       _handlers=handlers)


def start_subprocess(scenario_path: str, *, personality: str = "px4", lockstep: bool = False,
                     rate_hz: float = 250.0, seed: int = 0, log_path: Path | None = None,
                     timeout_s: float = 60.0) -> BundledMock:
    """The mock in a child process (its own interpreter and core); returns once it listens."""
    cmd = [sys.executable, "-m", "offboard.runtime.mock", str(scenario_path), "--personality", personality,
           "--rate", str(rate_hz), "--seed", str(seed)]
    if lockstep:
        cmd.append("--lockstep")
    log_file = open(log_path, "w") if log_path is not None else subprocess.DEVNULL
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=log_file, text=True,
                            start_new_session=True)  # Ctrl-C reaches the app only: it hands back, then stops us
    port = None
    result: list = []

    def read():
        for line in proc.stdout:
            if line.startswith("READY "):
                result.append(int(line.split()[1]))
                return

    th = threading.Thread(target=read, daemon=True)
    th.start()
    th.join(timeout_s)
    if result:
        port = result[0]
    if port is None:
        proc.kill()
        proc.wait()
        if log_file is not subprocess.DEVNULL:
            log_file.close()
        tail = Path(log_path).read_text()[-2000:] if log_path is not None else ""
        raise RuntimeError(f"the bundled mock did not start within {timeout_s:g} s{': ' + tail if tail else ''}")
    return BundledMock(f"udpout://127.0.0.1:{port}", personality, proc=proc,
                       log_file=log_file if log_file is not subprocess.DEVNULL else None)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m offboard.runtime.mock")
    ap.add_argument("scenario")
    ap.add_argument("--personality", choices=("px4", "ardupilot"), default="px4")
    ap.add_argument("--lockstep", action="store_true")
    ap.add_argument("--rate", type=float, default=250.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    from offboard.scenario import load_scenario

    sc = load_scenario(args.scenario)
    cfg = server_config(sc.vehicle, personality=args.personality, lockstep=args.lockstep, rate_hz=args.rate,
                        seed=args.seed)
    server = MockServer(cfg).start_in_thread()
    done = threading.Event()
    signal.signal(signal.SIGTERM, lambda *a: done.set())
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the app decides when we stop (after its hand-back)
    print(f"READY {server.local_port(0)}", flush=True)

    def watch_stdin():
        try:
            sys.stdin.read()
        finally:
            done.set()

    threading.Thread(target=watch_stdin, daemon=True).start()
    done.wait()
    server.stop()
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())

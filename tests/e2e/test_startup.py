"""Start-up: Ctrl-C / SIGTERM at every moment of `sitl-mock` and `offboard fly`, no run folder after a failed start,
`offboard --version`, and the numeric kernels' two implementations (offboard/jit.py) agreeing.

The signal tests make the start-up long on purpose: an empty numba cache (NUMBA_CACHE_DIR in tmp_path) makes the
mock compile its kernels for many seconds, and the signal is sent while it does.  What they assert holds on any
machine: the process ends before it ever finished starting (never "listening", never "connected"), with the
signal's exit code, leaving no child and no run folder.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from offboard.runtime.app import FlyOptions, fly

ROOT = Path(__file__).resolve().parents[2]
LIVENESS_S = 120.0  # only so that a broken build cannot hang the suite; not a timing claim


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Lines:
    """Collect a pipe's lines in a thread; wait for one containing a text."""

    def __init__(self, stream):
        self.lines: list[str] = []
        self._cv = threading.Condition()
        threading.Thread(target=self._read, args=(stream,), daemon=True).start()

    def _read(self, stream):
        for line in stream:
            with self._cv:
                self.lines.append(line)
                self._cv.notify_all()
        with self._cv:
            self.lines.append(None)
            self._cv.notify_all()

    def wait_for(self, text: str, limit_s: float = LIVENESS_S) -> bool:
        t_end = time.monotonic() + limit_s
        with self._cv:
            while True:
                if any(ln is not None and text in ln for ln in self.lines):
                    return True
                if self.lines and self.lines[-1] is None:
                    return False
                left = t_end - time.monotonic()
                if left <= 0:
                    return False
                self._cv.wait(left)

    def text(self) -> str:
        with self._cv:
            return "".join(ln for ln in self.lines if ln is not None)


def _cold_env(tmp_path) -> dict:
    env = dict(os.environ)
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "numba-cache")  # empty: the kernels compile for many seconds
    env["NUMBA_DISABLE_JIT"] = "0"
    env.pop("OFFBOARD_JIT", None)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out += [int(x) for x in (task / "children").read_text().split()]
        except OSError:
            pass
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_sitl_mock_stops_at_a_signal_while_it_starts(tmp_path, sig):
    port = _free_udp_port()
    proc = subprocess.Popen([sys.executable, "-m", "sitl_mock", "--link", f"udpin://127.0.0.1:{port}",
                             "--duration", "60"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=_cold_env(tmp_path), cwd=tmp_path)
    err = Lines(proc.stderr)
    try:
        # into the warm-up (compiling from an empty cache takes many seconds); not yet listening
        assert err.wait_for("starting: warming up"), err.text()[-2000:]
        time.sleep(1.0)
        if "listening" in err.text():
            pytest.skip("the mock finished starting before the signal (a warm numba cache?)")
        proc.send_signal(sig)
        rc = proc.wait(LIVENESS_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    err.wait_for("\0", 2.0)  # the rest of stderr
    assert rc == 128 + sig, (rc, err.text()[-2000:])
    assert "listening" not in err.text()  # stopped during start-up, not after it (the signal was not deferred)
    assert "Traceback" not in err.text()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", port))  # nothing holds the port


def _interrupted_then_failing():
    """What happened under load in CI: the start-up signal's exception was raised inside numba's compiler, whose
    clean-up then failed ("no compiled object yet"), and that error replaced the signal's."""
    try:
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(2.0)  # the handler raises here
    finally:
        raise RuntimeError("no compiled object yet for <Library '_rp_feasible'>")


def test_sitl_mock_start_up_signal_decides_the_exit_even_when_the_interrupted_code_then_fails():
    from sitl_mock.server import MockServer, ServerConfig

    srv = MockServer(ServerConfig(links=[f"udpin://127.0.0.1:{_free_udp_port()}"]))

    async def serve():
        _interrupted_then_failing()
    srv.serve = serve
    assert srv.run() == 128 + signal.SIGTERM


def test_offboard_fly_start_up_signal_decides_the_outcome_even_when_the_interrupted_code_then_fails(
        tmp_path, monkeypatch):
    from offboard.runtime import app

    monkeypatch.setattr(app, "check_from_vehicle", lambda opts: _interrupted_then_failing())
    with pytest.raises(app.StartupInterrupted, match="SIGTERM"):
        fly(FlyOptions(run_dir=str(tmp_path / "run"), plots=False, progress=False))
    assert not (tmp_path / "run").exists()


def _signal_swallowed_by_a_c_callback(sig):
    """The other thing that happened under load in CI: the start-up signal's exception was raised inside a C
    callback of the JIT compiler (llvmlite's object-cache notify), which cannot raise: Python reported it as
    "unraisable" (a traceback on stderr) and the compile went on."""
    import ctypes

    @ctypes.CFUNCTYPE(None)
    def callback():
        os.kill(os.getpid(), sig)
        time.sleep(2.0)  # the handler raises here, inside the callback

    callback()


def test_sitl_mock_start_up_signal_swallowed_by_the_compiler_still_stops_the_start_quietly(monkeypatch, capfd):
    from sitl_mock import warmup
    from sitl_mock.server import MockServer, ServerConfig

    monkeypatch.setattr(warmup, "warm_up", lambda *a, **k: _signal_swallowed_by_a_c_callback(signal.SIGINT))
    monkeypatch.setattr(sys, "unraisablehook", sys.__unraisablehook__)  # as in a plain process (not pytest's)
    srv = MockServer(ServerConfig(links=[f"udpin://127.0.0.1:{_free_udp_port()}"], duration_s=3.0))
    assert srv.run() == 128 + signal.SIGINT  # not 0 after serving its 3 s: the start stopped
    err = capfd.readouterr().err
    assert "Traceback" not in err and "Exception ignored" not in err, err


def test_offboard_fly_start_up_signal_swallowed_by_the_compiler_still_stops_before_the_flight(
        tmp_path, monkeypatch, capfd):
    from offboard.runtime import app

    monkeypatch.setattr(app, "warm_up_controller", lambda ctl: _signal_swallowed_by_a_c_callback(signal.SIGTERM))
    monkeypatch.setattr(sys, "unraisablehook", sys.__unraisablehook__)  # as in a plain process (not pytest's)
    with pytest.raises(app.StartupInterrupted, match="SIGTERM"):
        fly(FlyOptions(run_dir=str(tmp_path / "run"), plots=False, progress=False, lockstep=True))
    assert not (tmp_path / "run").exists()  # nothing flown
    err = capfd.readouterr().err
    assert "Traceback" not in err and "Exception ignored" not in err, err


@pytest.mark.slow
def test_sitl_mock_stops_at_a_signal_while_it_serves(tmp_path):
    port = _free_udp_port()
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "sitl_mock", "--link", f"udpin://127.0.0.1:{port}",
                             "--duration", "600"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=env, cwd=tmp_path)
    err = Lines(proc.stderr)
    try:
        assert err.wait_for("personality, sysid"), err.text()[-2000:]  # logged once serving
        proc.send_signal(signal.SIGTERM)
        rc = proc.wait(LIVENESS_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert rc == 0 and "stopped at t=" in (err.wait_for("stopped at") and err.text())


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_offboard_fly_stops_at_a_signal_while_it_compiles_and_leaves_nothing(tmp_path, sig):
    run = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "offboard.cli", "fly", "--json", "--no-plots", "--run-dir", str(run)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=_cold_env(tmp_path),
                            cwd=ROOT)
    err = Lines(proc.stderr)
    child = None
    try:
        if not err.wait_for("compiling"):  # the controller's kernels (the mock child compiles its own meanwhile)
            pytest.fail(f"no compile announcement: {err.text()[-2000:]}")
        kids = _children(proc.pid)
        assert kids, "the real-time mock runs in a child process"
        child = kids[0]
        proc.send_signal(sig)
        rc = proc.wait(LIVENESS_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    text = err.text()
    assert rc == 128 + sig, (rc, text[-2000:])
    assert "nothing was flown, no run folder kept" in text and "connected" not in text
    assert "Traceback" not in text
    assert not run.exists()  # a failed start leaves no run folder
    assert child is not None and not _alive(child)  # and no orphan mock


@pytest.fixture
def short_discovery(monkeypatch):
    """Give up on a silent link after 2 s instead of 15 (what is tested is what happens then)."""
    import functools

    from offboard.runtime import app
    from offboard.runtime.sequence import SequenceOptions

    monkeypatch.setattr(app, "SequenceOptions", functools.partial(SequenceOptions, discover_wall_s=2.0))


def test_a_start_that_finds_no_autopilot_keeps_no_run_folder(tmp_path, short_discovery):
    run = tmp_path / "nothing"
    res = fly(FlyOptions(connect=f"udpout://127.0.0.1:{_free_udp_port()}", run_dir=str(run), plots=False,
                         progress=False))
    assert not res.ok and res.metrics["fly"]["outcome"] == "refused"
    assert "no HEARTBEAT" in res.metrics["failure"]
    assert res.metrics["fly"]["run_dir"] is None and not run.exists()


def test_a_run_folder_given_by_the_user_keeps_its_other_files(tmp_path, short_discovery):
    run = tmp_path / "mine"
    run.mkdir()
    (run / "notes.txt").write_text("mine")
    res = fly(FlyOptions(connect=f"udpout://127.0.0.1:{_free_udp_port()}", run_dir=str(run), plots=False,
                         progress=False))
    assert not res.ok
    assert sorted(p.name for p in run.iterdir()) == ["notes.txt"]


def test_version():
    from offboard import __version__

    p = subprocess.run([sys.executable, "-m", "offboard.cli", "--version"], capture_output=True, text=True,
                       timeout=LIVENESS_S)
    assert p.returncode == 0 and p.stdout.startswith(f"offboard {__version__} ")


PY_UPDATES = """
import json, sys
import numpy as np
from offboard import jit
assert jit.configure("off") == "python"
from offboard import api
from offboard.control.base import REC_LEN
ctl = api.make_controller(json.loads(sys.argv[1]))
out = []
for k in range(40):
    t = k * 0.004
    st = api.State.make(t=t, p=(0.1 * np.sin(k), -0.05 * k, -1.0 + 0.01 * k), v=(0.2, -0.1, 0.05),
                        q=(0.02, -0.01, 0.1, np.sqrt(1 - 0.02**2 - 0.01**2 - 0.1**2)), w=(0.1, -0.2, 0.05))
    ref = api.Reference((0.0, 0.0, -1.0), (0.1, 0.0, 0.0), (0.0, 0.2, 0.0), yaw=0.1)
    out.append(list(ctl.update(t, st, ref).rec[:REC_LEN]))
print(json.dumps({"kernels": jit.active(), "rec": out}))
"""


@pytest.mark.parametrize("output", ["torque", "rates"])
def test_plain_python_kernels_compute_what_numba_computes(output):
    """The flight path may run the kernels as plain Python (offboard/jit.py): same numbers as compiled."""
    from offboard import api
    from offboard.control.base import REC_LEN
    from offboard import jit

    section = {"type": "asmc", "output": output, "rate_hz": 250,
               "nominal": {"mass_kg": 1.2, "inertia_kg_m2": [0.01, 0.012, 0.02]},
               "bounds": {"mass_kg": [0.5, 3.0], "inertia_kg_m2": [0.005, 0.05]},
               "limits": {"thrust_n": [0, 40], "rate_max_rad_s": [3, 3, 2]}}
    p = subprocess.run([sys.executable, "-c", PY_UPDATES, json.dumps(section)], capture_output=True, text=True,
                       timeout=LIVENESS_S, cwd=ROOT, env={k: v for k, v in os.environ.items() if k != "OFFBOARD_JIT"})
    assert p.returncode == 0, p.stderr[-2000:]
    got = json.loads(p.stdout)
    assert got["kernels"] == "python"
    assert jit.active() == "numba"  # this process: compiled
    ctl = api.make_controller(section)
    mine = []
    for k in range(40):
        t = k * 0.004
        st = api.State.make(t=t, p=(0.1 * np.sin(k), -0.05 * k, -1.0 + 0.01 * k), v=(0.2, -0.1, 0.05),
                            q=(0.02, -0.01, 0.1, np.sqrt(1 - 0.02**2 - 0.01**2 - 0.1**2)), w=(0.1, -0.2, 0.05))
        ref = api.Reference((0.0, 0.0, -1.0), (0.1, 0.0, 0.0), (0.0, 0.2, 0.0), yaw=0.1)
        mine.append(ctl.update(t, st, ref).rec[:REC_LEN])
    a, b = np.array(got["rec"]), np.array(mine)
    assert np.allclose(a, b, rtol=1e-9, atol=1e-9, equal_nan=True), np.max(np.abs(a - b))

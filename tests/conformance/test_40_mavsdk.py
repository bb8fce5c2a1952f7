"""A stock MAVSDK-Python offboard example (position then velocity setpoints; examples/mavsdk_*) runs
unchanged on the PX4 targets: it connects, waits for health, arms, sets ONE setpoint, offboard.start(), flies,
lands and waits for the disarm, exiting 0.

Two MAVSDK-Python generations, both stock:
- the 4.x native binding the project pins (mavsdk==4.1.0, this environment), example
  ``examples/mavsdk_offboard_position_velocity.py``;
- the gRPC API of MAVSDK-Python 2.x (its wheel bundles mavsdk_server), example
  ``examples/mavsdk_grpc_offboard_position_velocity.py``.  Both packages are imported as ``mavsdk``, so they
  cannot share an environment: the test builds a venv with ``mavsdk==2.8.4`` from PyPI (or the local
  index/cache pip is configured with) once, in ``$OFFBOARD_MAVSDK2_VENV`` (default
  ``~/.cache/offboard/mavsdk-2.8.4``), and skips with pip's reason when that is impossible (offline).

On the mock the test starts its own PX4 mock (a link sending to the example's port) and samples the true
height while the example flies: the example's ``set_position_ned(0, 0, -5)`` must fly 5 m above the ground.
On real PX4 the conformance link steps aside for the example (PX4 sends its offboard link to one port).
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from _link import connect

ROOT = Path(__file__).resolve().parents[2]
EX4 = ROOT / "examples" / "mavsdk_offboard_position_velocity.py"
EX2 = ROOT / "examples" / "mavsdk_grpc_offboard_position_velocity.py"
MAVSDK2 = "mavsdk==2.8.4"
RUN_TIMEOUT_S = 150.0


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _mavsdk2_python() -> str:
    """The python of a venv holding MAVSDK-Python 2.x (built once); pytest.skip with pip's reason if not."""
    venv = Path(os.environ.get("OFFBOARD_MAVSDK2_VENV", Path.home() / ".cache" / "offboard" / "mavsdk-2.8.4"))
    py = venv / "bin" / "python"
    if py.exists() and subprocess.run([str(py), "-c", "import mavsdk, mavsdk.offboard"],
                                      capture_output=True).returncode == 0:
        return str(py)
    tmp = venv.with_name(venv.name + ".tmp")
    try:
        subprocess.run([sys.executable, "-m", "venv", "--clear", str(tmp)], check=True, capture_output=True,
                       timeout=120)
        out = subprocess.run([str(tmp / "bin" / "pip"), "install", "-q", MAVSDK2], capture_output=True,
                             text=True, timeout=600)
    except (subprocess.SubprocessError, OSError) as e:
        pytest.skip(f"cannot build a venv with {MAVSDK2}: {e}")
    if out.returncode != 0:
        pytest.skip(f"cannot install {MAVSDK2} (offline?): {out.stderr.strip()[-300:]}")
    if venv.exists():
        import shutil
        shutil.rmtree(venv, ignore_errors=True)
    tmp.rename(venv)  # venv scripts hold absolute paths: run python -m pip, never bin/pip, afterwards
    return str(py)


def _run_example(python: str, example: Path, url: str, sample=None) -> tuple[subprocess.CompletedProcess, list]:
    proc = subprocess.Popen([python, str(example), url], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
    samples = []
    deadline = time.monotonic() + RUN_TIMEOUT_S
    try:
        while proc.poll() is None and time.monotonic() < deadline:
            if sample is not None:
                samples.append(sample())
            time.sleep(0.25)
        if proc.poll() is None:
            proc.kill()
        out, _ = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, ""), samples


def _fly(target, python: str, example: Path, scheme: str):
    if not target.px4:
        pytest.skip("the stock MAVSDK offboard example is a PX4 one")
    if target.kind == "mock":
        from sitl_mock.server import MockServer, ServerConfig
        port = _free_udp_port()
        cfg = ServerConfig(personality="px4", links=[f"udpout://127.0.0.1:{port}"], status_interval_s=0)
        with MockServer(cfg).start_in_thread(timeout=180.0) as srv:
            ground = srv.call(lambda: float(srv.vehicle.true_state().p[2]))
            res, zs = _run_example(python, example, f"{scheme}://127.0.0.1:{port}",
                                   sample=lambda: srv.call(lambda: float(srv.vehicle.true_state().p[2])))
        heights = [ground - z for z in zs]
    else:
        target.wait_ready()
        url = target.link.url
        port = int(url.rsplit(":", 1)[1])
        target.link.close()  # PX4's offboard link sends to one port: the example's while it runs
        try:
            res, _ = _run_example(python, example, f"{scheme}://127.0.0.1:{port}")
        finally:
            target.link = connect(url)
            target.link.heartbeat(10.0)
        heights = None
    assert res.returncode == 0 and "landed and disarmed" in res.stdout, res.stdout[-3000:]
    if heights is not None:
        top = max(heights)
        assert 4.3 < top < 5.8, f"set_position_ned(0, 0, -5) flew to {top:.2f} m above the ground"
        assert heights[-1] < 0.2
    return res


def test_mavsdk4_stock_offboard_example(boot):
    pytest.importorskip("mavsdk")
    _fly(boot, sys.executable, EX4, "udpin")


def test_mavsdk2_grpc_stock_offboard_example(boot):
    if not boot.px4:
        pytest.skip("the stock MAVSDK offboard example is a PX4 one")
    _fly(boot, _mavsdk2_python(), EX2, "udp")

#!/usr/bin/env python3
"""Start and stop the real, unmodified autopilots of ``../shared/sitl`` (PX4 v1.15 SIH, ArduCopter SITL).

    python tools/real_sitl.py px4 [--instance N] [--run-dir DIR]          # foreground; Ctrl-C stops it
    python tools/real_sitl.py arducopter [--instance N] [--run-dir DIR]

As a module (the real-autopilot test tier and the conformance suite use it)::

    from real_sitl import RealSITL, skip_reason
    with RealSITL("px4", instance=1) as ap:       # started; stopped (and waited for) on exit
        url = ap.url                              # udpin://127.0.0.1:14541

Where the binaries are: ``$OFFBOARD_SITL_DIR`` if set, else ``<repo>/../shared/sitl``.  ``skip_reason()``
returns why they cannot be used (None when they can), for ``pytest.skip``.

Two things the prebuilt tree needs before PX4 boots (measured here; see docs/real_autopilots.md):
- PX4's ``bin/px4-<module>`` entries are symlinks to ``px4`` upstream; the shared copy holds them as 3-byte
  files reading "px4", without exec bits, and the rcS start script then fails on every ``px4-param`` call
  ("Permission denied", "no autostart file found").  The tree is copied once into a cache folder and those
  stubs are made symlinks again.
- ``shared/`` is read-only: the run folders live in a temporary directory.

Ports (loopback only: ``bind_loopback.so`` is preloaded by the run scripts):
- PX4 instance N: sends the offboard link to UDP 14540+N (``udpin://127.0.0.1:14540+N``), listens on 14580+N;
  GCS link to 14550, listening on 18570+N.  MAV_SYS_ID = N+1.
- ArduCopter instance N: ``tcp://127.0.0.1:5760+10N`` (SITL waits for that client before it runs).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KINDS = ("px4", "arducopter")


def sitl_dir() -> Path:
    """Where the prebuilt autopilots are: $OFFBOARD_SITL_DIR, else ../shared/sitl beside the repository."""
    env = os.environ.get("OFFBOARD_SITL_DIR")
    return Path(env).expanduser().resolve() if env else (ROOT.parent / "shared" / "sitl").resolve()


def _required(kind: str) -> list[str]:
    return {"px4": ["px4/run.sh", "px4/bin/px4", "px4/etc/init.d-posix/rcS", "bind_loopback.so"],
            "arducopter": ["arducopter/run.sh", "arducopter/arducopter", "arducopter/copter.parm",
                           "bind_loopback.so"]}[kind]


def skip_reason(kind: str) -> str | None:
    """None if the real autopilot ``kind`` can be started here, else the reason (for pytest.skip)."""
    if kind not in KINDS:
        raise ValueError(f"unknown autopilot {kind!r}: one of {', '.join(KINDS)}")
    d = sitl_dir()
    missing = [r for r in _required(kind) if not (d / r).exists()]
    if missing:
        src = "OFFBOARD_SITL_DIR" if os.environ.get("OFFBOARD_SITL_DIR") else "../shared/sitl"
        return f"real {kind} SITL not found: {', '.join(str(d / m) for m in missing)} missing (set {src})"
    if sys.platform != "linux":
        return f"real {kind} SITL is an x86-64 Linux build; this is {sys.platform}"
    return None


def _prepared_tree() -> Path:
    """A writable copy of the SITL tree with PX4's module symlinks restored (made once per source tree)."""
    src = sitl_dir()
    stamp = hashlib.sha1(f"{src}:{(src / 'px4' / 'bin' / 'px4').stat().st_mtime_ns}".encode()).hexdigest()[:12]
    dest = Path(tempfile.gettempdir()) / f"offboard-sitl-{stamp}"
    if (dest / ".ready").exists():
        return dest
    tmp = Path(tempfile.mkdtemp(prefix="offboard-sitl-", dir=tempfile.gettempdir()))
    for name in ("px4", "arducopter", "bind_loopback.so"):
        s = src / name
        if s.is_dir():
            shutil.copytree(s, tmp / name, symlinks=True)
        elif s.exists():
            shutil.copy2(s, tmp / name)
    for p in tmp.rglob("*"):
        if not p.is_symlink():
            p.chmod(p.stat().st_mode | 0o200)
    bindir = tmp / "px4" / "bin"
    for stub in bindir.glob("px4-*"):
        if stub.is_file() and not stub.is_symlink() and stub.stat().st_size <= 8 and stub.read_text().strip() == "px4":
            stub.unlink()
            stub.symlink_to("px4")
    (tmp / ".ready").write_text("ok\n")
    try:
        tmp.rename(dest)
    except OSError:  # another process prepared it first
        shutil.rmtree(tmp, ignore_errors=True)
    return dest


class RealSITL:
    """One real autopilot process.  ``instance`` shifts its ports (see the module docstring); ``speed`` is its
    simulation speed factor (1 = real time, the only sensible value for a real-time app); ``env`` adds
    environment variables (PX4_HOME_LAT, ARDUCOPTER_HOME, ...).  The run folder is a fresh temporary one
    unless ``run_dir`` is given; each start wipes its parameters, so every flight starts from stock."""

    def __init__(self, kind: str, *, instance: int = 0, run_dir: str | Path | None = None, speed: float = 1.0,
                 env: dict | None = None):
        why = skip_reason(kind)
        if why:
            raise RuntimeError(why)
        self.kind = kind
        self.instance = int(instance)
        self.speed = speed
        self.env = dict(env or {})
        self._own_dir = run_dir is None
        self.run_dir = Path(run_dir) if run_dir else Path(tempfile.mkdtemp(prefix=f"{kind}-run-"))
        self.pid: int | None = None
        self.started_at: float | None = None
        #: a client has talked to this boot (its state is no longer a fresh boot's); see restart()
        self.used = False

    @property
    def url(self) -> str:
        """The connection URL for ``offboard fly --connect``."""
        if self.kind == "px4":
            return f"udpin://127.0.0.1:{14540 + self.instance}"
        return f"tcp://127.0.0.1:{5760 + 10 * self.instance}"

    @property
    def log_path(self) -> Path:
        return self.run_dir / ("px4.log" if self.kind == "px4" else "sitl.log")

    def start(self) -> "RealSITL":
        tree = _prepared_tree()
        script = tree / self.kind / "run.sh"
        flag = "-i" if self.kind == "px4" else "-I"
        cmd = ["bash", str(script), "-b", flag, str(self.instance), "-s", f"{self.speed:g}", str(self.run_dir)]
        env = {**os.environ, **self.env}
        out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=30, check=True)
        self.pid = int(out.stdout.strip().splitlines()[-1])
        self.started_at = time.monotonic()
        return self

    def restart(self) -> RealSITL:
        """Stop and start again from stock parameters, in a fresh run folder when it owns its folder: a fresh
        boot for a test that must start right after the autopilot does (the estimate not yet valid)."""
        self.stop()
        if self._own_dir:
            self.run_dir = Path(tempfile.mkdtemp(prefix=f"{self.kind}-run-"))
        self.used = False
        return self.start()

    def alive(self) -> bool:
        if self.pid is None:
            return False
        try:
            pid, _ = os.waitpid(self.pid, os.WNOHANG)
            if pid == self.pid:
                return False
        except ChildProcessError:
            pass
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return False
        try:  # a zombie that is not our child still answers kill 0
            with open(f"/proc/{self.pid}/stat") as f:
                return f.read().split(") ")[-1][:1] != "Z"
        except OSError:
            return False

    def stop(self, timeout_s: float = 15.0) -> None:
        """Stop the autopilot (PX4: SIGINT, its own shutdown; ArduCopter: SIGTERM), SIGKILL after timeout_s."""
        if self.pid is None:
            return
        sig = signal.SIGINT if self.kind == "px4" else signal.SIGTERM
        try:
            os.kill(self.pid, sig)
        except ProcessLookupError:
            pass
        end = time.monotonic() + timeout_s
        while self.alive() and time.monotonic() < end:
            time.sleep(0.1)
        if self.alive():
            try:
                os.kill(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            time.sleep(0.2)
        self.pid = None
        if self._own_dir:
            shutil.rmtree(self.run_dir, ignore_errors=True)

    def log_tail(self, n: int = 40) -> str:
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-n:])
        except OSError:
            return ""

    def __enter__(self) -> "RealSITL":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("kind", choices=KINDS)
    ap.add_argument("--instance", type=int, default=0, help="port set (PX4 -i N / ArduCopter -I N)")
    ap.add_argument("--run-dir", default=None, help="run folder (default: a temporary one, removed at the end)")
    ap.add_argument("--speed", type=float, default=1.0)
    a = ap.parse_args(argv)
    why = skip_reason(a.kind)
    if why:
        print(why, file=sys.stderr)
        return 2
    sitl = RealSITL(a.kind, instance=a.instance, run_dir=a.run_dir, speed=a.speed).start()
    print(f"{a.kind} started, pid {sitl.pid}, connect {sitl.url}, log {sitl.log_path}; Ctrl-C stops it",
          flush=True)
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    try:
        while sitl.alive() and not stop:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        sitl.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

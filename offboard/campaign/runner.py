"""Running a campaign's tasks: the same pure ``run_one(task) -> record`` on a local process pool (default, all
cores) or on a Dask distributed cluster (``scheduler="tcp://HOST:PORT"``).

Both executors are driven through the ``concurrent.futures.Executor`` interface (Dask's
``Client.get_executor()`` implements it), so the submission, the collection, the store and the interrupt
handling are one code path.  A record holds the run's metrics (deterministic: the same on any executor for the
same task) and, apart, its wall time and the worker that ran it.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import socket
import time
from dataclasses import replace
from pathlib import Path

_WARM: set = set()  # controllers whose kernels this process has compiled / loaded from numba's cache
NONDETERMINISTIC = ("wall_time_s", "realtime_factor")


def scenario_of(task: dict):
    """The Scenario a task flies (what ``offboard sim --config <its YAML> [--mission M --duration D]`` flies)."""
    from offboard.config import Section
    from offboard.scenario import scenario_from_section

    src = task["source"]
    sc = scenario_from_section(Section(task["scenario"], src), Path(src).resolve().parent)
    if task.get("mission"):
        from offboard.sim import with_mission

        sc = with_mission(sc, task["mission"], task.get("duration_s"))
    return sc


def run_one(task: dict) -> dict:
    """Fly one task; its record.  Pure: the metrics depend on the task only.  The first run of a controller in
    a process first flies a few steps to compile the kernels, so that the wall time measured is the run's."""
    from offboard.sim import simulate

    sc = scenario_of(task)
    if sc.controller not in _WARM:
        simulate(replace(sc, duration_s=5 * sc.setup.dt))
        _WARM.add(sc.controller)
    metrics = dict(simulate(sc).metrics)
    wall = metrics.pop("wall_time_s")
    for k in NONDETERMINISTIC:
        metrics.pop(k, None)
    return {"id": task["id"], "index": task["index"], "controller": task["controller"], "draw": task["draw"],
            "metrics": metrics, "wall_time_s": wall, "worker": f"{socket.gethostname()}:{os.getpid()}"}


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class LocalPool:
    """A process pool of ``workers`` processes (spawned: nothing inherited but the task)."""

    def __init__(self, workers: int | None = None):
        self.workers = workers or default_workers()
        self.executor = cf.ProcessPoolExecutor(max_workers=self.workers,
                                               mp_context=multiprocessing.get_context("spawn"))
        self.description = f"local pool, {self.workers} processes"

    def close(self) -> None:
        self.executor.shutdown(wait=True, cancel_futures=True)


class DaskCluster:
    """A Dask distributed scheduler at ``address`` (tcp://HOST:PORT); its workers need this package installed
    (and the mission files, if any, at the same paths)."""

    def __init__(self, address: str):
        from offboard.config import ConfigError

        try:
            from distributed import Client
        except ImportError:
            raise ConfigError("--scheduler needs Dask distributed: pip install 'offboard[cluster]'") from None
        try:
            self.client = Client(address, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise ConfigError(f"--scheduler {address}: cannot connect: {exc}") from None
        self.executor = self.client.get_executor(pure=False)
        n = len(self.client.scheduler_info().get("workers", {}))
        self.workers = n
        self.description = f"Dask scheduler {address}, {n} workers"

    def close(self) -> None:
        self.executor.shutdown(wait=False)
        self.client.close()


def open_executor(scheduler: str | None = None, workers: int | None = None):
    return DaskCluster(scheduler) if scheduler else LocalPool(workers)


def execute(tasks: list[dict], executor: cf.Executor, on_record, progress=None) -> int:
    """Run ``tasks`` on ``executor``; ``on_record(record)`` for each as it finishes.  Returns how many finished.

    On an interrupt (Ctrl-C, or an exception from ``on_record`` / ``progress``), the runs not yet started are
    cancelled, the ones already running are waited for and recorded (a second Ctrl-C stops waiting), and the
    exception goes on: every finished run is in the store, none is lost or redone.
    """
    futs = {executor.submit(run_one, t): t for t in tasks}
    handled = set()
    n = 0
    try:
        for f in cf.as_completed(futs):
            handled.add(f)
            on_record(f.result())
            n += 1
            if progress is not None:
                progress(n, len(tasks))
    except BaseException:
        for f in futs:
            if f not in handled:
                f.cancel()
        for f in futs:
            if f in handled or f.cancelled():
                continue
            try:
                rec = f.result()
            except Exception:
                continue
            on_record(rec)
            n += 1
        raise
    return n


class Progress:
    """A one-line progress bar on a terminal (a line per 10 % otherwise): runs, rate, ETA."""

    def __init__(self, out, total: int, already: int = 0, t0: float | None = None):
        self.out = out
        self.total = total
        self.already = already
        self.t0 = time.monotonic() if t0 is None else t0  # time.monotonic() when the runs were submitted
        self.tty = hasattr(out, "isatty") and out.isatty()
        self._last_decile = -1

    def __call__(self, done: int, todo: int) -> None:
        el = time.monotonic() - self.t0
        rate = done / el if el > 0 else 0.0
        eta = (todo - done) / rate if rate > 0 else float("nan")
        have = self.already + done
        frac = have / self.total if self.total else 1.0
        line = (f"[{'#' * int(30 * frac):<30}] {have}/{self.total} runs  {60 * rate:.0f} runs/min  "
                f"ETA {eta // 60:.0f}:{eta % 60:02.0f}" if eta == eta else f"{have}/{self.total} runs")
        if self.tty:
            print("\r" + line, end="" if done < todo else "\n", file=self.out, flush=True)
        elif int(10 * done / max(todo, 1)) != self._last_decile:
            self._last_decile = int(10 * done / max(todo, 1))
            print(line, file=self.out, flush=True)


__all__ = ["run_one", "scenario_of", "execute", "open_executor", "LocalPool", "DaskCluster", "default_workers",
           "Progress", "NONDETERMINISTIC"]

"""Operating-system priority for the control loop's thread: SCHED_FIFO where allowed, else a lower nice value,
else nothing -- always with a message saying which, and always undone at the end of the flight.

On Linux ``sched_setscheduler(0, ...)`` and ``setpriority(PRIO_PROCESS, 0, ...)`` act on the *calling thread*
(the event loop's, which runs the control steps and the link's receive callbacks): a bundled mock in another
thread or process keeps its own priority.  SCHED_FIFO needs CAP_SYS_NICE (or root, or an RLIMIT_RTPRIO
above 0); the kernel's RT throttling (``sched_rt_runtime_us``, 95 % by default) still leaves the CPU to
others if the loop ever spun.  A nice value below 0 needs the same right; what an unprivileged user gets
is the normal priority, and the message says so.

``auto`` leaves the priority alone when the vehicle is on this machine (a loopback link: the bundled mock or a
SITL): measured on a loaded 2-core machine, a SCHED_FIFO loop took the CPU from the mock's real-time
simulation, whose setpoints then took effect tens of ms late in its time, and three of three first-flight
circles diverged (tracking fault at 3 m), against none of two at normal priority.  On a companion computer
(serial or a remote address) the autopilot has its own CPU and ``auto`` raises the priority.
"""

from __future__ import annotations

import os

AUTO_FIFO_PRIORITY = 10  # above every normal (CFS) task, below the kernel's threaded IRQ handlers (50)
AUTO_NICE = -10


def raise_priority(rt_priority: int | str = "auto") -> tuple[str, object]:
    """Raise the calling thread's priority.  rt_priority: "auto" (SCHED_FIFO 10, else nice -10, else
    normal), N > 0 (SCHED_FIFO N, else normal), 0 (leave it).  Returns (message, restore) where restore()
    puts back what was there."""
    if rt_priority == 0 or rt_priority == "off":
        return "normal priority (--rt-priority 0)", _noop
    auto = rt_priority == "auto"
    prio = AUTO_FIFO_PRIORITY if auto else int(rt_priority)
    if not hasattr(os, "sched_setscheduler"):
        return "normal priority (this OS has no SCHED_FIFO)", _noop
    try:
        old_policy = os.sched_getscheduler(0)
        old_param = os.sched_getparam(0)
        old_nice = os.getpriority(os.PRIO_PROCESS, 0)
    except OSError as exc:
        return f"normal priority (cannot read the scheduling policy: {exc.strerror})", _noop
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))

        def restore_fifo():
            try:
                os.sched_setscheduler(0, old_policy, old_param)
            except OSError:
                pass
        return f"real-time scheduling: SCHED_FIFO priority {prio}", restore_fifo
    except (OSError, ValueError) as exc:
        why = getattr(exc, "strerror", None) or str(exc)
        if not auto:
            return f"warning: cannot use SCHED_FIFO priority {prio} ({why}); running at normal priority", _noop
    try:
        os.setpriority(os.PRIO_PROCESS, 0, AUTO_NICE)

        def restore_nice():
            try:
                os.setpriority(os.PRIO_PROCESS, 0, old_nice)
            except OSError:
                pass
        return f"SCHED_FIFO not permitted ({why}): running at nice {AUTO_NICE}", restore_nice
    except OSError as exc2:
        return (f"normal priority: neither SCHED_FIFO ({why}) nor a negative nice value ({exc2.strerror}) is "
                "permitted (needs CAP_SYS_NICE; `setcap cap_sys_nice+ep` on the interpreter, or RLIMIT_RTPRIO)"), _noop


def on_this_machine(url: str) -> bool:
    """Whether a link URL reaches a vehicle on this machine (a loopback address: a simulator sharing our CPUs)."""
    from offboard.link.urls import parse_link_url

    try:
        a = parse_link_url(url)
    except Exception:  # noqa: BLE001
        return False
    if a.scheme == "serial":
        return False
    host = (a.host or "").lower()  # (udpin://0.0.0.0 listens for anyone: a vehicle on the network, not local)
    return host in ("localhost", "::1") or host.startswith("127.")


def _noop() -> None:
    pass


__all__ = ["raise_priority", "on_this_machine", "AUTO_FIFO_PRIORITY", "AUTO_NICE"]

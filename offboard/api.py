"""The Python API: our controllers in anyone's loop (docs/api.md).

    from offboard import api

    ctl = api.make_controller({                       # a controller section: a dict, or a YAML file
        "type": "asmc", "output": "torque", "rate_hz": 500,
        "nominal": {"mass_kg": 1.0, "inertia_kg_m2": [0.01, 0.01, 0.02]},
        "bounds": {"mass_kg": [0.5, 2.0], "inertia_kg_m2": [0.002, 0.05]},
        "limits": {"thrust_n": [0.0, 30.0], "tilt_max_deg": 35},
        "gains": {"asmc": {"c": 2.0, "k_s": 6.0}},
    })
    cmd = ctl.update(t, api.State.make(t=t, p=p, v=v, q=q, w=w), api.Reference(p_d, v_d, a_d))
    cmd.thrust_n, cmd.torque (or cmd.rates), cmd.q_d, cmd.diag.m_hat, ctl.m_hat, ctl.I_hat

Only the controller section is needed: no vehicle, thrust model or mission.  Frames and units everywhere:
SI, world NED, body FRD, quaternions scalar-last ``[x, y, z, w]`` rotating body FRD -> NED.  ``t`` [s] is
your simulation's time; the controller has no clock and integrates its estimates over ``1 / rate_hz`` per
update, so call ``update`` at ``rate_hz``.  Everything a Command returns is an owned copy.

Importing this module chooses how the numeric kernels run (offboard/jit.py, policy ``auto``): numba when
``offboard compile`` has filled its cache, plain Python otherwise (~0.3 ms per update instead of ~6 us, no
compile wait); ``OFFBOARD_JIT=on`` before the import compiles on first use instead.
"""

from __future__ import annotations

from pathlib import Path

from offboard import jit as _jit

_jit.configure("auto")

from offboard.config import ConfigError, Section, load_yaml  # noqa: E402
from offboard.control.base import Command, Controller, ControllerSetup, Diagnostics, setup_from_section  # noqa: E402
from offboard.control.registry import CONTROLLERS  # noqa: E402
from offboard.control.registry import make_controller as _make  # noqa: E402
from offboard.state import Reference, VehicleState  # noqa: E402

State = VehicleState  # the name the docs use


def controller_section(source) -> Section:
    """The ``controller:`` section from a dict, a YAML file (its top level, or a scenario's ``controller:``),
    or a Section -- with error messages that name the file (or "<dict>") and the field."""
    if isinstance(source, Section):
        return source
    if isinstance(source, (str, Path)):
        top = load_yaml(Path(source))
        return top.section("controller") if top.has("controller") else top
    if isinstance(source, dict):
        return Section(source, "<dict>")
    raise ConfigError(f"a controller section must be a dict, a YAML path or a Section, got {type(source).__name__}")


def make_controller(section, name: str | None = None) -> Controller:
    """A controller from its section alone: ``type`` (or ``name``: asmc, smc, pid, backstepping, geometric),
    ``output`` (torque or rates), ``rate_hz``, ``nominal``, ``bounds``, ``limits`` and ``gains.<type>``
    (missing gains: the defaults).  A bad value raises ConfigError naming the field."""
    sec = controller_section(section)
    setup = setup_from_section(sec)
    ctype = name or sec.string("type", "asmc", choices=tuple(CONTROLLERS))
    if ctype not in CONTROLLERS:
        raise ConfigError(f"unknown controller {ctype!r} (choose from: {', '.join(CONTROLLERS)})")
    gsec = sec.section("gains", {})
    for k in gsec.keys():
        if k not in CONTROLLERS:
            raise gsec.error(str(k), f"unknown controller (choose from: {', '.join(CONTROLLERS)})")
    gains = gsec.section(ctype, {}) if gsec.has(ctype) else None
    return _make(ctype, setup, gains)


__all__ = ["make_controller", "controller_section", "State", "VehicleState", "Reference", "Command", "Diagnostics",
           "Controller", "ControllerSetup", "ConfigError", "CONTROLLERS"]

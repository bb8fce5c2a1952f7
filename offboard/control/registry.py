"""Controller names -> classes, and the factory that builds one from a scenario's controller section."""

from __future__ import annotations

import importlib

from offboard.config import ConfigError, Section
from offboard.control.base import Controller, ControllerSetup

CONTROLLERS = {
    "asmc": ("offboard.control.asmc", "ASMC"),
    "smc": ("offboard.control.asmc", "SMC"),
    "pid": ("offboard.control.pid", "PID"),
    "backstepping": ("offboard.control.backstepping", "Backstepping"),
    "geometric": ("offboard.control.geometric", "Geometric"),
}


def controller_class(name: str) -> type[Controller]:
    if name not in CONTROLLERS:
        raise ConfigError(f"unknown controller {name!r} (choose from: {', '.join(CONTROLLERS)})")
    mod, cls = CONTROLLERS[name]
    return getattr(importlib.import_module(mod), cls)


def make_controller(name: str, setup: ControllerSetup, gains: Section | None) -> Controller:
    """Build controller `name`; `gains` is the section ``controller.gains.<name>`` (None: defaults)."""
    return controller_class(name)(setup, gains)

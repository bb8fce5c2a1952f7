"""Set up from the vehicle: read what the autopilot says about itself, derive the scenario by written rules.

    params (dict) --design()--> Design (scenario mapping, read, assumed, derived) --render()--> commented YAML

:mod:`offboard.setup.params` lists what is read, :mod:`offboard.setup.rules` holds the rules (pure),
:mod:`offboard.setup.render` writes the YAML, :mod:`offboard.setup.read` reads the parameters over an open
link.  ``offboard setup --connect URL --out FILE`` and ``offboard fly --connect URL`` (no --config) use it;
docs/setup.md gives every rule with its units.
"""

from __future__ import annotations

from pathlib import Path

from offboard.setup.rules import Design, design
from offboard.setup.render import render

CONFIGS_DIR = Path(__file__).resolve().parents[2] / "configs"


def write_design(d: Design, path: str | Path, *, source: str = "") -> Path:
    """Write the commented YAML of ``d`` to ``path`` and return the path."""
    p = Path(path)
    if p.parent and not p.parent.exists():
        p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(render(d, source=source))
    return p


def summary_lines(d: Design) -> list[str]:
    """What ``fly`` and ``setup`` print: what was read, what was assumed, the key derived numbers."""
    ap = "PX4" if d.autopilot == "px4" else "ArduPilot"
    read = ", ".join(f"{k} {v:g}" for k, v in d.read.items())
    lines = [f"set up from the vehicle ({ap}): read {len(d.read)} parameters: {read}"]
    lines += [f"assumed: {a}" for a in d.assumed]
    keep = ("thrust_model.max_thrust_n", "controller.limits.thrust_n", "controller.limits.rate_max_rad_s",
            "inner.attitude_bandwidth_rad_s", "controller.gains.asmc.k_beta", "controller.gains.asmc.c",
            "controller.gains.asmc.k_s", "controller.bounds.mass_kg")
    for k, v, rule in d.derived:
        if k in keep:
            lines.append(f"derived: {k} = {v} ({rule})")
    return lines


__all__ = ["Design", "design", "render", "write_design", "summary_lines", "CONFIGS_DIR"]

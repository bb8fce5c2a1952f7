"""A :class:`~offboard.setup.rules.Design` as a commented scenario YAML the user can read, edit and fly
(``offboard fly --config FILE``): a header with what was read and assumed, and after each derived number the
rule that produced it.  Pure (text out)."""

from __future__ import annotations

import math

import yaml

from offboard.setup.rules import Design
from offboard.setup.params import specs

_WIDTH = 56  # column of the inline comments


def _scalar(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isinf(v):
            return "inf"
        return f"{v:.6g}"
    if isinstance(v, int):
        return str(v)
    if v is None:
        return "null"
    return yaml.safe_dump(v, default_flow_style=True, width=10_000).strip().removesuffix("...").strip()


def _flow(v) -> str:
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_flow(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_flow(x)}" for k, x in v.items()) + "}"
    return _scalar(v)


def _emit(data: dict, comments: dict, prefix: str, indent: int, out: list, flow_keys=()) -> None:
    pad = "  " * indent
    for k, v in data.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        note = comments.get(key)
        if isinstance(v, dict) and key not in flow_keys:
            line = f"{pad}{k}:"
            out.append(line if note is None else f"{line:<{_WIDTH}} # {note}")
            _emit(v, comments, key, indent + 1, out, flow_keys)
        else:
            line = f"{pad}{k}: {_flow(v)}"
            out.append(line if note is None else f"{line:<{_WIDTH}} # {note}")


def render(d: Design, *, source: str = "") -> str:
    """The YAML text of the design's scenario (it loads back to the same mapping)."""
    comments = {k: rule for k, _, rule in d.derived}
    comments.update({
        "vehicle": ("the airframe assumed (for the bundled mock only: `fly --config` without --connect)"
                    if isinstance(d.scenario.get("vehicle"), dict) else
                    "the vehicle the bundled mock flies (`fly --config` without --connect)"),
        "thrust_model.max_thrust_n": comments.get("thrust_model.max_thrust_n"),
        "thrust_model.curve_factor": "the autopilot linearizes its motors (see the header)",
        "controller.nominal.mass_kg": "the mass guess" if not any("mass not given" in a for a in d.assumed)
        else "assumed: no --mass-kg (see the header)",
        "controller.nominal.inertia_kg_m2": "size prior from the mass (docs/setup.md rule 1)",
        "controller.gains.asmc.k_omega": "torque output only (unused with output: rates)",
        "controller.gains.asmc.alpha": "inertia adaptation: torque output only",
        "controller.gains.asmc.s_max": "[m/s] bound on |S| off the path",
        "controller.gains.asmc.coupling_max": "[rad/s] bound on the coupling term",
        "mission": "the first flight in the local frame; `fly --mission configs/missions/first_flight.yaml` "
                   "flies it relative to the take-off point",
    })
    comments = {k: v for k, v in comments.items() if v}
    ap = "PX4" if d.autopilot == "px4" else "ArduPilot"
    head = [f"# Scenario set up from the vehicle by `offboard setup` ({ap}){': ' + source if source else ''}.",
            "# Rules and units: docs/setup.md.  Fly it: offboard fly --connect URL --config THIS_FILE",
            "#",
            "# Read from the autopilot:"]
    by_name = {s.name: s for s in specs(d.autopilot)}
    line = "#  "
    for name, val in d.read.items():
        item = f" {name} {val:g}{(' ' + by_name[name].unit) if by_name[name].unit else ''};"
        if len(line) + len(item) > 110:
            head.append(line.rstrip(";"))
            line = "#  "
        line += item
    head.append(line.rstrip(";"))
    head.append("# Assumed:")
    for a in d.assumed:
        head.append(f"#  - {a}")
    out: list = []
    flow = {"controller.nominal", "initial_state", "sim", "mission.trajectory"}
    _emit(d.scenario, comments, "", 0, out, flow_keys=flow)
    return "\n".join(head) + "\n" + "\n".join(out) + "\n"


__all__ = ["render"]

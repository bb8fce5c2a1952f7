"""What a campaign varies and how: the ``--vary`` grammar, the variables (names with units) and the YAML file.

    --vary NAME=LO..HI        uniform in [LO, HI]                          mass_kg=2.1..4.9
    --vary NAME=A,B,C         one of the values, uniformly                 rate_hz=100,250,500
    --vary NAME=V             fixed at V                                   disturbance_scale=2
    a value with % is relative to the scenario's own value: V% means value * (1 + V/100)
                                                                           mass_kg=-40%..+40%

Both bounds of a range are of the same kind (both relative or both absolute).  The names, their units and
where they act are in :data:`VARIABLES` (and docs/campaign.md).  A campaign file (YAML) says the same::

    scenario: ../paper_realistic.yaml        # relative to the campaign file
    runs: 500
    seed: 0
    controllers: [asmc, smc, geometric]
    disturbance: paper                       # optional: override the scenario's
    duration_s: 20                           # optional
    px4_tune: fixed                          # (default) or airframe (see VARIABLES['inertia_kg_m2'])
    worst: 3                                 # worst runs per controller saved as scenario files
    missions: [../missions/first_flight.yaml]   # optional: each run flies one of them (drawn)
    vary:
      mass_kg: -40%..+40%
      inertia_kg_m2: -40%..+40%
      rate_hz: [100, 250, 500]               # a list: one of the values

Every problem is a ConfigError naming the option or the file and the field.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace
from pathlib import Path

from offboard.config import ConfigError, load_yaml


@dataclass(frozen=True)
class Var:
    """A variable a campaign can draw: what it is (with its unit), where it lives in the scenario, its domain."""

    doc: str
    path: tuple[str, ...]  # in the scenario mapping; a relative value is about the scenario's value there
    lo: float | None = 0.0  # domain of the drawn value (None: unbounded)
    hi: float | None = None
    lo_open: bool = False
    per: int = 1  # independent draws per run (one per motor, one per axis)
    default: float | None = None  # the scenario's value when it gives none (None: a relative value is refused)


VARIABLES: dict[str, Var] = {
    "mass_kg": Var("true mass [kg]", ("vehicle", "mass_kg"), lo_open=True),
    "inertia_kg_m2": Var("true inertia [kg m^2], the three axes scaled by one factor (an absolute value sets all "
                         "three); with px4_tune: fixed (the default) the emulated PX4 rate loop keeps the tune of "
                         "the scenario's (nominal) airframe, as a real PX4 does unless re-tuned; with airframe it "
                         "is re-tuned to every drawn inertia (which then changes nothing the rate loop does)",
                         ("vehicle", "inertia_kg_m2"), lo_open=True),
    "cog_offset_m": Var("horizontal distance of the centre of gravity from the rotors' centre [m], in a uniformly "
                        "drawn direction", ("vehicle", "cog_offset_m"), default=0.0),
    "motor_time_constant_s": Var("motor thrust lag, first order [s]", ("vehicle", "motors", "time_constant_s")),
    "motor_efficiency": Var("thrust efficiency of each motor, drawn independently per motor [1]",
                            ("vehicle", "motors", "efficiency"), hi=1.0, per=4, default=1.0),
    "wind_speed_m_s": Var("mean horizontal wind speed [m/s], in a uniformly drawn direction",
                          ("sim", "wind", "mean_m_s"), default=0.0),
    "wind_gust_std_m_s": Var("gust standard deviation, the same on the three axes [m/s]",
                             ("sim", "wind", "gust_std_m_s"), default=0.0),
    "wind_gust_time_constant_s": Var("gust correlation time [s]", ("sim", "wind", "gust_time_constant_s"),
                                     lo_open=True, default=2.0),
    "disturbance_scale": Var("factor on the paper's disturbance d(t) [1] (needs disturbance: paper)",
                             ("sim", "disturbance_scale"), default=1.0),
    "position_noise_std_m": Var("position measurement noise, per axis [m]",
                                ("sim", "sensor_noise", "position_std_m"), default=0.0),
    "velocity_noise_std_m_s": Var("velocity measurement noise, per axis [m/s]",
                                  ("sim", "sensor_noise", "velocity_std_m_s"), default=0.0),
    "attitude_noise_std_rad": Var("attitude measurement noise, per body axis [rad]",
                                  ("sim", "sensor_noise", "attitude_std_rad"), default=0.0),
    "gyro_noise_std_rad_s": Var("gyro noise (the controller's state and PX4's rate loop) [rad/s]",
                                ("sim", "sensor_noise", "gyro_std_rad_s"), default=0.0),
    "gyro_bias_rad_s": Var("constant gyro bias, drawn independently per axis [rad/s]",
                           ("sim", "sensor_noise", "gyro_bias_rad_s"), lo=None, per=3, default=0.0),
    "payload_drop_time_s": Var("time the payload leaves [s] (with payload_drop_mass_kg)",
                               ("sim", "payload_drop", "time_s")),
    "payload_drop_mass_kg": Var("mass of the dropped payload [kg] (with payload_drop_time_s)",
                                ("sim", "payload_drop", "mass_kg"), lo_open=True),
    "rate_hz": Var("controller rate [Hz]", ("controller", "rate_hz"), lo=10.0, hi=10000.0, default=250.0),
}

PX4_TUNES = ("airframe", "fixed")
KINDS = ("range", "choice", "fixed")
_NUM = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
_VALUE = re.compile(rf"^\s*({_NUM})\s*(%?)\s*$")


@dataclass(frozen=True)
class Variation:
    """One varied quantity: uniform in a range, one of a list, or fixed; relative values are fractions."""

    name: str
    kind: str  # range | choice | fixed
    values: tuple[float, ...]  # (lo, hi) | choices | (value,); relative: fractions (-0.4 for -40 %)
    relative: bool = False
    text: str = ""

    @property
    def var(self) -> Var:
        return VARIABLES[self.name]


@dataclass(frozen=True)
class CampaignSpec:
    scenario: str  # path of the base scenario YAML
    runs: int = 100
    seed: int = 0
    controllers: tuple[str, ...] = ()  # empty: the scenario's own
    variations: tuple[Variation, ...] = ()
    missions: tuple[str, ...] = ()  # mission files, one drawn per run (empty: the scenario's mission)
    disturbance: str | None = None
    duration_s: float | None = None
    px4_tune: str = "fixed"
    worst: int = 3

    def with_variation(self, v: Variation) -> "CampaignSpec":
        """This spec with ``v`` added (replacing a variation of the same name)."""
        rest = tuple(x for x in self.variations if x.name != v.name)
        return replace(self, variations=rest + (v,))


def names_help() -> str:
    return ", ".join(VARIABLES)


def _value(text: str, where: str) -> tuple[float, bool]:
    m = _VALUE.match(text)
    if m is None:
        raise ConfigError(f"{where}: {text.strip()!r} is not a number or a percentage (e.g. 2.5, -40%)")
    x = float(m.group(1))
    if not math.isfinite(x):
        raise ConfigError(f"{where}: {text.strip()!r} is not finite")
    return (x / 100.0, True) if m.group(2) else (x, False)


def parse_value_spec(name: str, text, where: str) -> Variation:
    """The right-hand side of NAME=... (a string in the grammar above, a number, or a list of numbers)."""
    if name not in VARIABLES:
        raise ConfigError(f"{where}: unknown name {name!r} (choose from: {names_help()})")
    if isinstance(text, bool):
        raise ConfigError(f"{where}: expected a value, range or list, got {text!r}")
    if isinstance(text, (int, float)):
        text = repr(float(text))
    if isinstance(text, (list, tuple)):
        if len(text) < 1 or any(isinstance(x, bool) or not isinstance(x, (int, float, str)) for x in text):
            raise ConfigError(f"{where}: expected a list of numbers, got {text!r}")
        text = ",".join(str(x) for x in text)
    if not isinstance(text, str) or not text.strip():
        raise ConfigError(f"{where}: expected a value, range LO..HI or list A,B,C, got {text!r}")
    s = text.strip()
    if ".." in s:
        parts = s.split("..")
        if len(parts) != 2:
            raise ConfigError(f"{where}: a range is LO..HI, got {s!r}")
        (lo, rlo), (hi, rhi) = _value(parts[0], where), _value(parts[1], where)
        if rlo != rhi:
            raise ConfigError(f"{where}: both bounds must be relative (%) or both absolute, got {s!r}")
        if lo > hi:
            raise ConfigError(f"{where}: the lower bound {parts[0].strip()} is above the upper bound "
                              f"{parts[1].strip()}")
        kind, vals, rel = "range", (lo, hi), rlo
    elif "," in s:
        items = [_value(p, where) for p in s.split(",")]
        if len({r for _, r in items}) != 1:
            raise ConfigError(f"{where}: the values must be all relative (%) or all absolute, got {s!r}")
        kind, vals, rel = "choice", tuple(x for x, _ in items), items[0][1]
    else:
        x, rel = _value(s, where)
        kind, vals = "fixed", (x,)
    return Variation(name, kind, tuple(vals), rel, f"{name}={s}")


def parse_vary(text: str) -> Variation:
    """``NAME=SPEC`` from the command line (see the module docstring)."""
    if "=" not in text:
        raise ConfigError(f"--vary {text!r}: expected NAME=LO..HI, NAME=A,B,C or NAME=V (names: {names_help()})")
    name, rhs = text.split("=", 1)
    name = name.strip()
    return parse_value_spec(name, rhs, f"--vary {name}")


def _resolve(base_dir: Path, p: str) -> str:
    q = Path(p)
    return str(q if q.is_absolute() else (base_dir / q).resolve())


def load_campaign_file(path: str | Path) -> CampaignSpec:
    """A campaign YAML (see the module docstring); paths in it are relative to the file."""
    from offboard.control.registry import CONTROLLERS
    from offboard.scenario import DISTURBANCES

    p = Path(path)
    top = load_yaml(p)
    top.check_keys({"scenario", "runs", "seed", "controllers", "disturbance", "duration_s", "px4_tune", "worst",
                    "missions", "vary", "description", "name"})
    base_dir = p.resolve().parent
    ctl = top.raw("controllers", [])
    if isinstance(ctl, str):
        ctl = [c.strip() for c in ctl.split(",")]
    if not isinstance(ctl, list):
        raise top.error("controllers", f"expected a list of names, got {ctl!r}")
    for i, c in enumerate(ctl):
        if c not in CONTROLLERS:
            raise top.error(f"controllers[{i}]", f"unknown controller {c!r} (choose from: {', '.join(CONTROLLERS)})")
    missions = top.raw("missions", [])
    if not isinstance(missions, list) or not all(isinstance(m, str) for m in missions):
        raise top.error("missions", f"expected a list of file paths, got {missions!r}")
    vsec = top.section("vary", {})
    variations = tuple(parse_value_spec(str(k), vsec.raw(k), vsec.where(str(k))) for k in vsec.keys())
    spec = CampaignSpec(
        scenario=_resolve(base_dir, top.string("scenario")),
        runs=int(top.number("runs", 100, lo=1)),
        seed=int(top.number("seed", 0, lo=0)),
        controllers=tuple(ctl),
        variations=variations,
        missions=tuple(_resolve(base_dir, m) for m in missions),
        disturbance=top.string("disturbance", None, choices=DISTURBANCES),
        duration_s=top.positive("duration_s") if top.has("duration_s") else None,
        px4_tune=top.string("px4_tune", "fixed", choices=PX4_TUNES),
        worst=int(top.number("worst", 3, lo=0)),
    )
    return spec


def check_domain(v: Variation, base_values: list[float] | None, where: str) -> None:
    """Refuse a variation that can draw a value outside its variable's domain (e.g. a negative mass)."""
    var = v.var
    if v.relative:
        if not base_values or all(b == 0.0 for b in base_values):
            raise ConfigError(f"{where}: a relative value needs the scenario's own {v.name} (it has "
                              f"{'none' if not base_values else 'zero'}); give absolute values")
        reach = [b * (1.0 + f) for b in base_values for f in v.values]
    else:
        reach = list(v.values)
    for x in reach:
        if var.lo is not None and (x <= var.lo if var.lo_open else x < var.lo):
            raise ConfigError(f"{where}: reaches {x:g}, must be {'>' if var.lo_open else '>='} {var.lo:g}")
        if var.hi is not None and x > var.hi:
            raise ConfigError(f"{where}: reaches {x:g}, must be <= {var.hi:g}")


__all__ = ["Var", "VARIABLES", "Variation", "CampaignSpec", "parse_vary", "parse_value_spec",
           "load_campaign_file", "check_domain", "PX4_TUNES", "names_help"]

"""A campaign's runs as self-contained tasks: the base scenario as a plain mapping (its vehicle file inlined),
one draw applied to it, the controller and the run's seed set.  A task carries everything a worker needs (no
file of the campaign is read on the worker, except mission files), is identified by a hash of its content, and
its mapping, written as YAML, is a scenario that ``offboard sim --config`` flies identically.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
from pathlib import Path

from offboard.campaign.sampling import DIRECTED, draw, run_seed
from offboard.campaign.spec import VARIABLES, CampaignSpec, check_domain
from offboard.config import ConfigError, Section, load_yaml, resolve_include

TASK_VERSION = 1  # bump when the meaning of a task (or of its record) changes: old results are then not reused


def base_mapping(path: str | Path) -> dict:
    """The scenario file as a mapping with its vehicle file inlined, validated."""
    from offboard.scenario import scenario_from_section

    p = Path(path)
    top = load_yaml(p)
    data = copy.deepcopy(top.data)
    base_dir = p.resolve().parent
    if top.has("vehicle"):
        data["vehicle"] = copy.deepcopy(resolve_include(top, "vehicle", base_dir).data)
    data.setdefault("name", p.stem)
    scenario_from_section(Section(data, str(p)), base_dir)
    return data


def get_path(m: dict, path: tuple[str, ...]):
    for k in path:
        if not isinstance(m, dict) or m.get(k) is None:
            return None
        m = m[k]
    return m


def set_path(m: dict, path: tuple[str, ...], value) -> None:
    for k in path[:-1]:
        if m.get(k) is None:
            m[k] = {}
        m = m[k]
    m[path[-1]] = value


def base_values(base: dict, name: str) -> list[float] | None:
    """The scenario's own value(s) of a variable: the elements a relative draw multiplies (a magnitude for the
    directed ones); None if the scenario has none and the variable has no default."""
    var = VARIABLES[name]
    raw = get_path(base, var.path)
    if raw is None:
        if var.default is None:
            return None
        raw = var.default
    if name in DIRECTED:
        v = [float(x) for x in (raw if isinstance(raw, list) else [raw] * 3)]
        return [math.hypot(v[0], v[1])]
    if isinstance(raw, list):
        return [float(x) for x in raw]
    return [float(raw)] * var.per


def check_spec(spec: CampaignSpec, base: dict) -> None:
    """Refuse what cannot be drawn or has no effect, naming the variation."""
    names = {v.name for v in spec.variations}
    disturbance = spec.disturbance or get_path(base, ("sim", "disturbance")) or "none"
    for v in spec.variations:
        where = f"--vary {v.text}"
        check_domain(v, base_values(base, v.name), where)
        if v.var.path[1:2] == ("motors",) and get_path(base, ("vehicle", "motors")) is None:
            raise ConfigError(f"{where}: the scenario's vehicle has no motors (the ideal plant)")
        if v.name == "disturbance_scale" and disturbance != "paper":
            raise ConfigError(f"{where}: acts on the paper's disturbance, which this campaign does not fly "
                              f"(give --disturbance paper)")
    has_drop = get_path(base, ("sim", "payload_drop")) is not None
    for a, b in (("payload_drop_time_s", "payload_drop_mass_kg"), ("payload_drop_mass_kg", "payload_drop_time_s")):
        if a in names and b not in names and not has_drop:
            raise ConfigError(f"--vary {a}: needs {b} too (the scenario has no sim.payload_drop)")


def apply_draw(base: dict, spec: CampaignSpec, d: dict) -> tuple[dict, dict]:
    """(scenario mapping with the draw applied, the drawn physical values by name)."""
    m = copy.deepcopy(base)
    applied: dict = {}
    for v in spec.variations:
        name, var = v.name, v.var
        x = d[name]["x"]
        bv = base_values(base, name)
        if name in DIRECTED:
            mag = bv[0] * (1.0 + x[0]) if v.relative else x[0]
            ang = d[name]["angle_rad"]
            old = get_path(base, var.path)
            z = float(old[2]) if isinstance(old, list) else 0.0
            set_path(m, var.path, [mag * math.cos(ang), mag * math.sin(ang), z])
            applied[name] = mag
            applied[DIRECTED[name]] = math.degrees(ang)
            continue
        if v.relative:
            vals = [b * (1.0 + f) for b, f in zip(bv, x if len(x) == len(bv) else x * len(bv))]
        else:
            vals = list(x) if var.per > 1 else [x[0]] * (len(bv) if bv else 1)
        raw = get_path(base, var.path)
        vector = var.per > 1 or isinstance(raw, list) or name in ("inertia_kg_m2", "wind_gust_std_m_s")
        value = [float(a) for a in vals] if vector else float(vals[0])
        if vector and len(value) == 1:
            value = value * 3
        set_path(m, var.path, value)
        applied[name] = value
    if spec.px4_tune == "fixed" and get_path(base, ("vehicle", "motors")) is not None \
            and get_path(base, ("vehicle", "rate_loop", "tuned_inertia_kg_m2")) is None:
        set_path(m, ("vehicle", "rate_loop", "tuned_inertia_kg_m2"), list(base_values(base, "inertia_kg_m2")))
    if "rate_hz" in applied:
        applied["rate_hz"] = m["controller"]["rate_hz"]
    drop = get_path(m, ("sim", "payload_drop", "mass_kg"))
    if drop is not None and not drop < m["vehicle"]["mass_kg"]:
        raise ConfigError(f"payload_drop_mass_kg {drop:g} kg is not below the drawn mass_kg "
                          f"{m['vehicle']['mass_kg']:g} kg: narrow the ranges")
    return m, applied


def canonical(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def task_id(task: dict) -> str:
    """The identity of a run: a hash of everything that determines its flight."""
    key = {"v": TASK_VERSION, "scenario": task["scenario"], "mission": task["mission"],
           "duration_s": task["duration_s"]}
    return hashlib.sha256(canonical(key).encode()).hexdigest()[:20]


def controllers_of(spec: CampaignSpec, base: dict) -> tuple[str, ...]:
    return spec.controllers or (str(get_path(base, ("controller", "type")) or "asmc"),)


def make_tasks(spec: CampaignSpec, base: dict | None = None) -> list[dict]:
    """Every run of the campaign, run-major (run 0 of every controller, then run 1, ...), so that a partial
    campaign is still a paired one."""
    base = base if base is not None else base_mapping(spec.scenario)
    check_spec(spec, base)
    name = str(base.get("name"))
    tasks = []
    for i in range(spec.runs):
        m, applied = apply_draw(base, spec, draw(spec, i))
        sim = m.setdefault("sim", {}) or {}
        m["sim"] = sim
        sim["seed"] = run_seed(spec.seed, i)
        if spec.disturbance is not None:
            sim["disturbance"] = spec.disturbance
        if spec.duration_s is not None:
            sim["duration_s"] = float(spec.duration_s)
        mission = spec.missions[draw(spec, i)["mission"]] if spec.missions else None
        if mission is not None:
            applied["mission"] = Path(mission).name
        for c in controllers_of(spec, base):
            mc = copy.deepcopy(m)
            mc["name"] = f"{name}-run{i:04d}"
            mc["controller"]["type"] = c
            t = {"index": i, "controller": c, "scenario": mc, "source": spec.scenario, "mission": mission,
                 "duration_s": spec.duration_s, "draw": applied}
            t["id"] = task_id(t)
            tasks.append(t)
    return tasks


def campaign_key(spec: CampaignSpec, base: dict) -> str:
    """What the draws and flights depend on (not the number of runs or the controllers): the default
    campaign folder is named by it, so re-running or extending the same campaign reuses its results."""
    key = {"v": TASK_VERSION, "base": base, "seed": spec.seed, "vary": [v.text for v in spec.variations],
           "missions": list(spec.missions), "disturbance": spec.disturbance, "duration_s": spec.duration_s,
           "px4_tune": spec.px4_tune}
    return hashlib.sha256(canonical(key).encode()).hexdigest()[:8]


__all__ = ["base_mapping", "apply_draw", "make_tasks", "task_id", "campaign_key", "check_spec", "controllers_of",
           "get_path", "set_path", "TASK_VERSION"]

"""What a report compares a log against: the run's ``meta`` dict, from a scenario or from a run's metrics.

Keys (all optional but ``title``; SI units)::

    title, kind ("sim" | "fly" | "replay"), source, scenario, controller, output ("rates" | "torque"),
    metrics        the run's metrics dict (printed as a table)
    nominal        {mass_kg, inertia_kg_m2: [3]}        what the controller was told
    bounds         {mass_kg: [lo, hi], inertia_kg_m2: [lo, hi]}   where the estimates are projected
    truth          {mass_kg, inertia_kg_m2: [3]}        the true vehicle, where known (simulation, bundled mock)
    limits         {thrust_n: [lo, hi], rate_max_rad_s: [3], tilt_max_deg, torque_max_nm: [3] or None}
    segments       [{"segment": name, "start_s": t}]     the flight plan, in plan time [s]

Only the standard library here: ``offboard/runtime/app.py`` records :func:`setup_meta` in metrics.json.
"""

from __future__ import annotations

import math

UNLIMITED = 1e8  # a configured limit at or above this is "no limit" (the YAML default is 1e9)
KIND_LABELS = {"sim": "in-process simulation", "fly": "flight over MAVLink", "replay": "replay of a flight log"}


def _limit(x) -> float | None:
    x = float(x)
    return None if not math.isfinite(x) or abs(x) >= UNLIMITED else x


def _vec_limit(v) -> list | None:
    out = [_limit(x) for x in v]
    return None if all(x is None for x in out) else out


def setup_meta(setup) -> dict:
    """``{nominal, bounds, limits}`` of an ``offboard.control.base.ControllerSetup`` (JSON-safe: no inf)."""
    lim = setup.limits
    return {
        "nominal": {"mass_kg": float(setup.nominal_mass_kg),
                    "inertia_kg_m2": [float(x) for x in setup.nominal_inertia_kg_m2]},
        "bounds": {"mass_kg": [float(x) for x in setup.mass_bounds_kg],
                   "inertia_kg_m2": [float(x) for x in setup.inertia_bounds_kg_m2]},
        "limits": {"thrust_n": [float(lim.thrust_n[0]), _limit(lim.thrust_n[1])],
                   "rate_max_rad_s": _vec_limit(lim.rate_max_rad_s),
                   "tilt_max_deg": math.degrees(lim.tilt_max_rad),
                   "torque_max_nm": _vec_limit(lim.torque_max_nm)},
    }


def _title(scenario, controller, output, kind, mission=None) -> str:
    what = " / ".join(str(x) for x in (scenario, mission, controller) if x)
    out = f" ({output} output)" if output else ""
    return f"{what or 'run'}{out}, {KIND_LABELS.get(kind, kind)}"


def meta_from_metrics(metrics: dict, kind: str) -> dict:
    """The meta a run's own metrics give (metrics.json of ``offboard fly``, ``offboard sim --json``)."""
    m = metrics or {}
    meta = {"title": _title(m.get("scenario"), m.get("controller"), m.get("output"), kind, m.get("mission")),
            "kind": kind}
    for key in ("scenario", "controller", "output"):
        if m.get(key) is not None:
            meta[key] = m[key]
    if m:
        meta["metrics"] = m
    if m.get("true_mass_kg") is not None:
        meta["truth"] = {"mass_kg": m["true_mass_kg"], "inertia_kg_m2": m.get("true_inertia_kg_m2")}
    setup = m.get("setup") or {}
    for key in ("nominal", "bounds", "limits"):
        if setup.get(key):
            meta[key] = setup[key]
    plan = (m.get("fly") or {}).get("plan")
    if plan:
        meta["segments"] = [{"segment": s["segment"], "start_s": s["start_s"]} for s in plan]
    return meta


def meta_from_scenario(sc, metrics: dict | None, kind: str) -> dict:
    """The meta of a run of scenario ``sc`` (``offboard.scenario.Scenario``) with its ``metrics``.

    The truth is the scenario's vehicle for a simulation; for a flight or a replay only what the metrics say
    (the bundled mock records it, a real vehicle has none).
    """
    m = metrics or {}
    meta = meta_from_metrics(m, kind)
    meta["title"] = _title(sc.name, m.get("controller", sc.controller), sc.setup.output, kind, m.get("mission"))
    meta.setdefault("scenario", sc.name)
    meta.setdefault("controller", sc.controller)
    meta.setdefault("output", sc.setup.output)
    meta["source"] = str(sc.source)
    meta.update(setup_meta(sc.setup))
    if kind == "sim" and "truth" not in meta and "true_mass_kg" not in m:
        meta["truth"] = {"mass_kg": float(sc.vehicle.mass_kg),
                         "inertia_kg_m2": [float(x) for x in sc.vehicle.inertia_kg_m2]}
    return meta


def merge_meta(run: dict, fallback: dict) -> dict:
    """``run``'s meta completed by ``fallback`` (e.g. from ``--config``): what the run recorded wins."""
    out = dict(fallback)
    out.update({k: v for k, v in run.items() if v is not None})
    return out


__all__ = ["setup_meta", "meta_from_metrics", "meta_from_scenario", "merge_meta", "KIND_LABELS"]

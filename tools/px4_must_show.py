#!/usr/bin/env python3
"""Fly issue 10's PX4 SIH Must-show flights on one real PX4 v1.15 SIH boot and print their figures side by side.

    python tools/px4_must_show.py --instance 3 --out /tmp/px4_must_show               # ~6 min
    python tools/px4_must_show.py --instance 3 --flights default,tau0 --out DIR       # an A/B of rule 8

Each flight is ``offboard fly --connect udpin://127.0.0.1:14540+N`` with the default first flight, as a user
types it, on the same PX4 (started here, stock parameters, real time; the first flight right after the start,
so the app waits for the estimate):

- ``default``: no config, no mass guess (set up from the vehicle);
- ``mass0.8``: ``--mass-kg 0.8``;
- ``sih1.6``: SIH_MASS set to 1.6 kg over MAVLink first (PARAM_SET; the hover throttle still says 1 kg),
  no config, no mass guess; SIH_MASS is set back to 1.0 kg afterwards;
- ``tau0``: the scenario ``offboard setup`` writes for this vehicle with rule 8 (velocity consistency,
  docs/setup.md) switched off (``velocity_tau_s: 0``), flown with ``--config``: what rule 8 is worth;
  ``tau<T>`` (e.g. ``tau0.05``): the same with ``velocity_tau_s: T`` [s]; ``gdrag<G>`` (e.g. ``gdrag2.78``):
  the same with ``gamma_drag: G`` [kg/m^2] (rule 7's drag-estimate rate); ``kq<K>``: ``k_q: K`` [N] (rule 6's
  coupling gain T / k_q); ``m08`` before any of them (e.g.
  ``m08tau0``): the same from ``offboard setup --mass-kg 0.8``;
- ``sih_yaml``: ``--config configs/px4_sih.yaml`` on this PX4, and ``mock_sih_yaml``: the same scenario on the
  bundled mock in real time (no ``--connect``), for issue 12's side-by-side of the mock and the real SIH.

A flight named twice is flown twice (an A/B on one boot: ``--flights default,gdrag2.78,default,gdrag2.78``);
the second is reported as ``<flight>#2``.  Writes DIR/<flight>/ (the run folders) and DIR/figures.json; prints
one table with a "targets met" row (``missed_targets``).  The issue's targets: max error after settling <= 0.10
m, RMS over the last half <= 0.05 m, heading error p95 <= 0.1 rad, rate limit active <= 5 %; on sih1.6: m-hat
near 1.6 kg (within 10 %) and max error after settling <= 0.15 m.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from real_sitl import RealSITL, skip_reason  # noqa: E402

from offboard.metrics import missed_targets, settled_at
from offboard.runtime.app import FlyOptions, fly  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FIRST_FLIGHT = str(ROOT / "configs/missions/first_flight.yaml")
FLIGHTS = ("default", "mass0.8", "sih1.6", "tau0", "sih_yaml", "mock_sih_yaml")
FIGURES = ("rmse_last_half_m", "max_error_after_settle_m", "settling_time_s", "settled_0.1_m_at_s",
           "settled_0.15_m_at_s", "heading_error_p95_rad", "rate_limit_active_fraction", "mass_estimate")


#: issue 10's PX4 SIH targets (offboard.metrics.missed_targets); sih1.6 also wants m-hat within 10 % of 1.6 kg
TARGETS = {"settled_within_m": 0.10, "rmse_last_half_m": 0.05, "heading_error_p95_rad": 0.1,
           "rate_limit_active_fraction": 0.05}
TARGETS_SIH16 = {"settled_within_m": 0.15}


def flight_misses(kind: str, m: dict, mission_s: float) -> list[str]:
    """The targets this flight misses (empty: all met)."""
    if kind != "sih1.6":
        return missed_targets(m, TARGETS, mission_s)
    out = missed_targets(m, TARGETS_SIH16, mission_s)
    mh = m.get("mass_estimate")
    if mh is None or abs(mh - 1.6) > 0.16:
        out.append(f"m-hat {mh} kg (1.6 kg +- 10 %)")
    return out


def set_px4_param(url: str, name: str, value: float, timeout_s: float = 20.0) -> float:
    """PARAM_SET a REAL32 parameter on the PX4 at ``url`` (udpin) and return the value PARAM_VALUE confirms."""
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(url.replace("udpin://", "udpin:"), source_system=245)
    try:
        hb = conn.wait_heartbeat(timeout=timeout_s)
        if hb is None:
            raise RuntimeError(f"no HEARTBEAT from {url} within {timeout_s:g} s")
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            conn.mav.param_set_send(conn.target_system, 1, name.encode(), float(value),
                                    mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
            m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=1.0)
            while m is not None and m.param_id != name:
                m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=1.0)
            if m is not None and abs(m.param_value - value) < 1e-6:
                return float(m.param_value)
        raise RuntimeError(f"{name} = {value} not confirmed by PARAM_VALUE within {timeout_s:g} s")
    finally:
        conn.close()


def _scenario_with(url: str, out: Path, gain: str, value, mass_kg: float | None = None) -> str:
    """The scenario ``offboard setup`` writes for the vehicle at ``url`` (with ``--mass-kg`` when given), with
    controller.gains.asmc.<gain> set to ``value``."""
    from offboard.cli import main

    mass = ["--mass-kg", str(mass_kg)] if mass_kg is not None else []
    if main(["setup", "--connect", url, "--out", str(out), "--timeout", "90", *mass]) != 0:
        raise RuntimeError("offboard setup failed")
    sc = yaml.safe_load(out.read_text())
    sc["controller"]["gains"]["asmc"][gain] = value
    out.write_text(yaml.safe_dump(sc, sort_keys=False))
    return str(out)


VARIANTS = {"tau": "velocity_tau_s", "gdrag": "gamma_drag", "kq": "k_q"}  # flight-name prefix -> the gain it sets
MASS_PREFIX = "m08"  # a variant flown with --mass-kg 0.8 (e.g. m08tau0): the mass0.8 flight with one gain changed


def _variant(kind: str) -> tuple[str, float, float | None] | None:
    """(gain, value, mass guess) of a ``[m08]tau<T>`` / ``[m08]gdrag<G>`` / ``[m08]kq<K>`` flight, None for any
    other name."""
    mass = 0.8 if kind.startswith(MASS_PREFIX) else None
    rest = kind[len(MASS_PREFIX):] if mass is not None else kind
    for prefix, gain in VARIANTS.items():
        if rest.startswith(prefix):
            try:
                value = float(rest[len(prefix):])
            except ValueError:
                return None
            if value < 0.0:
                return None
            return gain, value, mass
    return None


def fly_one(kind: str, url: str, run_dir: Path) -> dict:
    kw: dict = {"from_vehicle": True}
    if kind == "mass0.8":
        kw["mass_kg"] = 0.8
    elif kind == "sih1.6":
        print(f"SIH_MASS -> {set_px4_param(url, 'SIH_MASS', 1.6):g} kg", flush=True)
    elif _variant(kind) is not None:
        gain, value, mass = _variant(kind)
        kw = {"config": _scenario_with(url, run_dir.parent / f"px4_sih_{run_dir.name}.yaml", gain, value, mass)}
    elif kind in ("sih_yaml", "mock_sih_yaml"):
        kw = {"config": str(ROOT / "configs/px4_sih.yaml")}
    try:
        res = fly(FlyOptions(connect=None if kind == "mock_sih_yaml" else url, mission=FIRST_FLIGHT,
                             run_dir=str(run_dir), plots=True, progress=False, **kw))
    finally:
        if kind == "sih1.6":
            print(f"SIH_MASS -> {set_px4_param(url, 'SIH_MASS', 1.0):g} kg", flush=True)
    m = res.metrics
    f = m.get("fly", {})
    for b in (0.10, 0.15):
        m[f"settled_{b:g}_m_at_s"] = settled_at(m, b)
    mission_s = {s["segment"]: s["duration_s"] for s in f.get("plan", [])}.get("mission", 0.0)
    return {**{k: m.get(k) for k in FIGURES}, "missed_targets": flight_misses(kind, m, mission_s),
            "ok": m.get("ok"), "outcome": f.get("outcome"),
            "handed_back_to": f.get("handed_back_to"), "final_armed": f.get("final_armed"),
            "max_error_mission_m": f.get("max_error_mission_m"), "run_dir": str(run_dir)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--instance", type=int, default=3, help="PX4 instance (ports 14540+N)")
    ap.add_argument("--flights", default=",".join(FLIGHTS[:3]), help=f"comma-separated, of {', '.join(FLIGHTS)}")
    ap.add_argument("--out", required=True, help="folder for the run folders and figures.json")
    a = ap.parse_args(argv)
    kinds = [k for k in a.flights.split(",") if k]
    bad = [k for k in kinds if k not in FLIGHTS and _variant(k) is None]
    if bad:
        ap.error(f"--flights: unknown {bad} (choose from {FLIGHTS})")
    why = skip_reason("px4")
    if why:
        print(why, file=sys.stderr)
        return 2
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    results: dict = {}
    with RealSITL("px4", instance=a.instance) as px4:
        print(f"PX4 SIH started (instance {a.instance}, {px4.url})", flush=True)
        for i, k in enumerate(kinds):
            n = kinds[:i + 1].count(k)
            name = k if n == 1 else f"{k}#{n}"
            try:
                results[name] = fly_one(k, px4.url, out / name.replace("#", "_"))
            except Exception as exc:  # noqa: BLE001 - one failed flight must not lose the others' figures
                results[name] = {"error": f"{type(exc).__name__}: {exc}"}
            print(f"{name}: {json.dumps(results[name])}", flush=True)
            (out / "figures.json").write_text(json.dumps(results, indent=1))
    w = 14
    print(f"\n{'':<28}" + "".join(f"{k:>{w}}" for k in results))
    for f in (*FIGURES, "max_error_mission_m", "handed_back_to"):
        cells = []
        for r in results.values():
            v = r.get(f)
            cells.append("n/a" if v is None else (f"{v:.4f}" if isinstance(v, float) else str(v)))
        print(f"{f:<28}" + "".join(f"{c:>{w}}" for c in cells))
    print(f"{'targets met':<28}" + "".join(f"{'n/a' if 'missed_targets' not in r else str(not r['missed_targets']):>{w}}"
                                           for r in results.values()))
    for name, r in results.items():
        if r.get("missed_targets"):
            print(f"  {name} missed: {'; '.join(r['missed_targets'])}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

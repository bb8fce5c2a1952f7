"""A campaign's inertia draw really changes the vehicle: by default the emulated PX4 rate loop keeps the tune of
the scenario's (nominal) airframe, as a real PX4 does unless re-tuned (issue #11; docs/campaign.md)."""

from dataclasses import replace
from pathlib import Path

import numpy as np

from offboard.campaign.build import make_tasks
from offboard.campaign.runner import scenario_of
from offboard.campaign.spec import CampaignSpec, parse_vary
from offboard.sim import simulate

ROOT = Path(__file__).resolve().parents[2]
REALISTIC = str(ROOT / "configs/paper_realistic.yaml")


def _spec(**kw):
    spec = CampaignSpec(REALISTIC, runs=6, controllers=("asmc",), duration_s=6.0, **kw)
    return spec.with_variation(parse_vary("inertia_kg_m2=0.027,0.063"))


def _rms(tasks):
    out = {}
    for t in tasks:
        if t["scenario"]["vehicle"]["inertia_kg_m2"][0] in out:
            continue
        sc = scenario_of(t)
        e = np.linalg.norm(simulate(sc).log["e"], axis=1)
        out[sc.vehicle.inertia_kg_m2[0]] = (float(np.sqrt(np.mean(e**2))), sc.vehicle.rate_loop.tuned_inertia_kg_m2)
    return out


def test_default_tune_is_the_nominal_airframe_and_inertia_changes_the_flight():
    assert CampaignSpec(REALISTIC).px4_tune == "fixed"
    tasks = make_tasks(_spec())
    drawn = sorted({t["scenario"]["vehicle"]["inertia_kg_m2"][0] for t in tasks})
    assert drawn == [0.027, 0.063], drawn
    res = _rms(tasks)
    assert all(tuned == (0.045, 0.045, 0.045) for _, tuned in res.values())
    lo, hi = res[0.027][0], res[0.063][0]
    assert abs(hi - lo) > 0.05 * min(hi, lo), (lo, hi)  # the draw matters


def test_airframe_tune_makes_inertia_invisible_to_the_rate_loop():
    """The old default, kept as an option: re-tuned to each draw, the closed loop is the same for every inertia
    (identical to ~1e-12), which is why it must not be the default."""
    res = _rms(make_tasks(replace(_spec(), px4_tune="airframe")))
    (lo, tl), (hi, th) = res[0.027], res[0.063]
    assert tl is None and th is None
    assert abs(hi - lo) < 1e-9 * lo

"""Seeded draws: run i of a campaign with seed s draws each variable from its own generator, seeded by
(s, i, crc32(name)).  So any run can be rebuilt alone, a draw does not change when another variable is added
to the campaign, and every controller gets the same draws for run i (the comparison is paired).
"""

from __future__ import annotations

import math
import zlib

import numpy as np

from offboard.campaign.spec import CampaignSpec, Variation

# a magnitude drawn with a uniform horizontal direction, recorded under this name [deg]
DIRECTED = {"cog_offset_m": "cog_direction_deg", "wind_speed_m_s": "wind_direction_deg"}


def rng_for(seed: int, index: int, name: str) -> np.random.Generator:
    return np.random.default_rng([int(seed), int(index), zlib.crc32(name.encode())])


def run_seed(seed: int, index: int) -> int:
    """The simulation seed of run ``index`` (wind gusts, sensor noise): the same for every controller."""
    return int(np.random.SeedSequence([int(seed), int(index)]).generate_state(1)[0])


def draw_one(v: Variation, rng: np.random.Generator) -> list[float]:
    """``v.var.per`` independent draws (fractions if ``v.relative``)."""
    out = []
    for _ in range(v.var.per):
        if v.kind == "range":
            lo, hi = v.values
            out.append(float(lo + (hi - lo) * rng.random()))
        elif v.kind == "choice":
            out.append(float(v.values[int(rng.integers(len(v.values)))]))
        else:
            out.append(float(v.values[0]))
    return out


def draw(spec: CampaignSpec, index: int) -> dict:
    """{name: {"x": [...], "angle_rad": a (directed variables only)}, "mission": k (with missions)}."""
    out: dict = {}
    for v in spec.variations:
        rng = rng_for(spec.seed, index, v.name)
        d = {"x": draw_one(v, rng)}
        if v.name in DIRECTED:
            d["angle_rad"] = float(2.0 * math.pi * rng.random())
        out[v.name] = d
    if spec.missions:
        out["mission"] = int(rng_for(spec.seed, index, "mission").integers(len(spec.missions)))
    return out


__all__ = ["draw", "draw_one", "run_seed", "rng_for", "DIRECTED"]

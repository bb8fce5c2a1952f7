"""numba or plain Python for the numeric kernels: what each costs (the figures behind offboard/jit.py).

    python tools/bench/jit.py [--json] [--no-compile]

Measures, each in a fresh interpreter:
  * the compile from an empty numba cache (NUMBA_CACHE_DIR in a temp folder) of one 250 Hz controller
    (ASMC, body-rate output) and of the bundled mock's kernels (its warm-up), and the load from a warm cache;
  * the cost of one ASMC update and of one mock physics step (1 kHz, with the PX4 rate loop) compiled and as
    plain Python, against their budgets (4 ms at 250 Hz, 1 ms at 1 kHz).
The machine's load is printed with the figures: on a shared 2-core machine every number moves with it.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

CONTROLLER = r"""
import json, time
t0 = time.perf_counter()
from offboard.scenario import load_scenario
from offboard.control.registry import make_controller
from offboard.state import VehicleState, Reference
sc = load_scenario("configs/paper_realistic.yaml")
ctl = make_controller(sc.controller, sc.setup, sc.gains.get(sc.controller))
st = VehicleState.make(p=(0.0, 0.0, -1.0), v=(0.1, 0.0, 0.0)); ref = Reference.hover((0.0, 0.0, -1.0))
t1 = time.perf_counter(); ctl.update(0.0, st, ref); t2 = time.perf_counter()
n = 2000
for k in range(n):
    ctl.update(k * 0.004, st, ref)
t3 = time.perf_counter()
print(json.dumps({"first_call_s": t2 - t1, "per_call_us": 1e6 * (t3 - t2) / n}))
"""

MOCK = r"""
import json, time
import numpy as np
from offboard.scenario import load_scenario
from sitl_mock.warmup import warm_up
from sitl_mock.vehicle import SimVehicle
from offboard.state import VehicleState
sc = load_scenario("configs/paper_realistic.yaml")
t1 = time.perf_counter(); warm_up(sc.vehicle, "px4"); t2 = time.perf_counter()
veh = SimVehicle(sc.vehicle, VehicleState.make(p=(0, 0, -3.0)))
veh.command_rates(np.zeros(3), 0.5)
n = 1000
t3 = time.perf_counter(); veh.advance(n / sc.vehicle.physics_hz); t4 = time.perf_counter()
print(json.dumps({"first_call_s": t2 - t1, "per_call_us": 1e6 * (t4 - t3) / n}))
"""


def _run(code: str, env: dict) -> dict:
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, env=env, timeout=900)
    if p.returncode != 0:
        raise RuntimeError(p.stderr[-2000:])
    return json.loads(p.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--no-compile", action="store_true", help="skip the (slow) compiles from an empty cache")
    a = ap.parse_args(argv)
    base = {k: v for k, v in os.environ.items() if k not in ("OFFBOARD_JIT", "NUMBA_DISABLE_JIT")}
    out = {"load_avg": os.getloadavg(), "cpus": os.cpu_count()}
    with tempfile.TemporaryDirectory() as cache:
        cold = dict(base, NUMBA_CACHE_DIR=cache, NUMBA_DISABLE_JIT="0")
        for name, code in (("controller", CONTROLLER), ("mock", MOCK)):
            r = {}
            if not a.no_compile:
                r["compile_from_empty_cache_s"] = _run(code, cold)["first_call_s"]
                r["load_from_cache_s"] = _run(code, cold)["first_call_s"]
            numba = _run(code, dict(base, NUMBA_DISABLE_JIT="0"))
            python = _run(code, dict(base, NUMBA_DISABLE_JIT="1"))
            r["numba_per_call_us"] = numba["per_call_us"]
            r["python_per_call_us"] = python["per_call_us"]
            r["budget_us"] = 4000.0 if name == "controller" else 1000.0
            out[name] = r
    out["load_avg_after"] = os.getloadavg()
    if a.json:
        print(json.dumps(out, indent=1))
        return 0
    print(f"load average {out['load_avg'][0]:.1f} on {out['cpus']} cores (timings inflated by the load)")
    for name in ("controller", "mock"):
        r = out[name]
        what = "one ASMC update (250 Hz)" if name == "controller" else "one mock physics step (1 kHz)"
        print(f"{what}: numba {r['numba_per_call_us']:.1f} us, plain Python {r['python_per_call_us']:.0f} us "
              f"(budget {r['budget_us']:.0f} us)")
        if "compile_from_empty_cache_s" in r:
            print(f"  compile from an empty cache {r['compile_from_empty_cache_s']:.1f} s, "
                  f"load from the cache {r['load_from_cache_s']:.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

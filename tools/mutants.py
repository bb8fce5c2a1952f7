#!/usr/bin/env python3
"""Targeted mutation testing of the control laws in offboard/control/: does some test fail when a law is wrong?

    python tools/mutants.py [--list] [--only NAME ...] [--keep]

Each mutant is one textual edit of one file (zero an adaptation law, flip its sign, scale its gain x10, drop a
term of the force model, break the freeze under saturation, ...).  The repository is copied once to a temporary
directory (the working tree is never touched); for each mutant the edit is applied there, the tests that guard
that code run against the copy (``pytest -x``, first failure = killed), and the file is restored.  The result table lists every mutant as
KILLED (by which test) or SURVIVED; survivors are explained in docs/theory.md ("Mutation testing").  A mutant
whose text is not found fails loudly (the source moved: update the table below).

The run takes ~30-90 s per mutant (numba recompiles the mutated kernel); the whole table ~15-40 min on 2 cores.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

ASMC = "offboard/control/asmc.py"
# stage 1: quick tests (a few control steps each), run with NUMBA_DISABLE_JIT=1 -- the kernels interpreted, the
# same semantics, no compile: seconds per mutant instead of minutes.  A mutant they do not kill goes to stage 2.
FAST = ("tests/unit/test_asmc_adaptation.py::test_each_adaptation_step_is_dt_times_the_law_computed_independently",
        "tests/unit/test_asmc.py::test_adaptation_freezes_while_saturated",
        "tests/unit/test_asmc.py::test_body_rate_output_is_the_rate_that_zeroes_x",
        "tests/unit/test_asmc.py::test_rate_limit_clamps_and_freezes",
        "tests/unit/test_asmc.py::test_no_unwinding_antipodal_quaternion_gives_the_same_command",
        "tests/unit/test_asmc.py::test_per_axis_attitude_gains_parse_and_act_per_axis",
        "tests/unit/test_asmc.py::test_nan_free_from_a_far_start_with_bounds",
        "tests/unit/test_asmc.py::test_torque_attitude_term_is_minus_k_q_times_the_attitude_error")
# stage 2 (compiled): the tests that guard each kind of mutant; a survivor is re-run against ALL before it is one
UNIT = ("tests/unit/test_asmc_adaptation.py::test_each_adaptation_step_is_dt_times_the_law_computed_independently",
        "tests/unit/test_asmc_adaptation.py")
ATT = ("tests/unit/test_asmc.py",)
ALL = ("tests/unit/test_asmc_adaptation.py", "tests/unit/test_asmc.py", "tests/unit/test_control_math.py")
VCON = "offboard/control/velocity_consistency.py"
VC_TESTS = ("tests/unit/test_velocity_consistency.py",)


@dataclass(frozen=True)
class Mutant:
    name: str
    path: str
    old: str
    new: str
    tests: tuple = UNIT


MUTANTS = (
    # --- mass law (A4)
    Mutant("mass law zeroed", ASMC, "mdot = gam * dot3(S, h) if adapt_on", "mdot = 0.0 * dot3(S, h) if adapt_on"),
    Mutant("mass law sign flipped", ASMC, "mdot = gam * dot3(S, h) if adapt_on", "mdot = -gam * dot3(S, h) if adapt_on"),
    Mutant("mass gain x10", ASMC, "mdot = gam * dot3(S, h) if adapt_on", "mdot = 10.0 * gam * dot3(S, h) if adapt_on"),
    # --- inertia law (A11)
    Mutant("inertia law zeroed", ASMC, "Idot = -alp * (", "Idot = 0.0 * ("),
    Mutant("inertia law sign flipped", ASMC, "Idot = -alp * (", "Idot = alp * ("),
    Mutant("inertia gain x10", ASMC, "Idot = -alp * (", "Idot = -10.0 * alp * ("),
    Mutant("inertia law: Omega_d term sign", ASMC, "- X * a_t + X * dwd_b", "+ X * a_t + X * dwd_b"),
    # --- force-disturbance law (A14)
    Mutant("force law zeroed", ASMC, "proj(d_hat, par[P_GAMMA_D] * S,", "proj(d_hat, 0.0 * S,"),
    Mutant("force law sign flipped", ASMC, "proj(d_hat, par[P_GAMMA_D] * S,", "proj(d_hat, -par[P_GAMMA_D] * S,"),
    Mutant("force gain x10", ASMC, "proj(d_hat, par[P_GAMMA_D] * S,", "proj(d_hat, 10.0 * par[P_GAMMA_D] * S,"),
    # --- drag law (A15)
    Mutant("drag law zeroed", ASMC, "proj(D_hat, -par[P_GAMMA_DRAG] * S * v,", "proj(D_hat, 0.0 * S * v,"),
    Mutant("drag law sign flipped", ASMC, "proj(D_hat, -par[P_GAMMA_DRAG] * S * v,",
           "proj(D_hat, par[P_GAMMA_DRAG] * S * v,"),
    Mutant("drag gain x10", ASMC, "proj(D_hat, -par[P_GAMMA_DRAG] * S * v,",
           "proj(D_hat, -10.0 * par[P_GAMMA_DRAG] * S * v,"),
    # --- force model (A13) and its derivatives
    Mutant("d_hat - D_hat v left out of F", ASMC, "F0[0] = k_s * Sb0[0] + m_hat * h + fd", "F0[0] = k_s * Sb0[0] + m_hat * h"),
    Mutant("d_hat - D_hat v with the wrong sign in F", ASMC, "F0[0] = k_s * Sb0[0] + m_hat * h + fd",
           "F0[0] = k_s * Sb0[0] + m_hat * h - fd"),
    Mutant("model acceleration without the force terms", ASMC, "* b3 + fd / m_hat\n", "* b3\n"),
    Mutant("model jerk without the force terms", ASMC, "mv3(R, wxe3)) / m_hat + fd1 / m_hat", "mv3(R, wxe3)) / m_hat"),
    Mutant("F_ddot without the drag's jerk term", ASMC, "- D_hat * jerk", ""),
    Mutant("F_dot without the adaptation rate of m_hat", ASMC, "F1[1] = k_s * Sb1[1] + mdot * h", "F1[1] = k_s * Sb1[1]"),
    # --- saturation / bounds
    Mutant("no freeze under saturation", ASMC, "saturated = thrust_sat or tilt_sat or inner_sat", "saturated = False"),
    Mutant("force/drag adapt while |S| > s_max", ASMC, "if not saturated and adapt_on and not s_sat:",
           "if not saturated and adapt_on:"),
    Mutant("force bound ignored", ASMC, "projected_step(d_used, ddot, dt, d_lo, d_max)",
           "projected_step(d_used, ddot, dt, 100.0 * d_lo, 100.0 * d_max)"),
    Mutant("drag bounds ignored", ASMC, "projected_step(D_used, Ddot, dt, D_lo, D_hi)",
           "projected_step(D_used, Ddot, dt, D_lo - 100.0, D_hi + 100.0)"),
    # --- attitude loop (A6-A12)
    Mutant("coupling term sign (A9)", ASMC, "beta = -k_b * qv + kapb[0]", "beta = -k_b * qv - kapb[0]", ATT),
    Mutant("no shorter-rotation sign choice (A6)", ASMC, "if qe[3] < 0.0:", "if qe[3] < -2.0:", ATT),
    Mutant("torque's -k_q q~ sign (A10)", ASMC, "- k_om * X - k_q * qv", "- k_om * X + k_q * qv", ATT),
    Mutant("k_beta scaled x10 in beta only", ASMC, "beta = -k_b * qv + kapb[0]", "beta = -10.0 * k_b * qv + kapb[0]",
           ATT),
    Mutant("body-rate output without beta (A12)", ASMC, "rates = wd_b + beta", "rates = wd_b + 0.0 * beta", ATT),
    # --- velocity consistency (A17)
    Mutant("velocity consistency: learning zeroed", VCON, "k = min(dt / self.tau_s, 1.0)",
           "k = 0.0 * min(dt / self.tau_s, 1.0)", VC_TESTS),
    Mutant("velocity consistency: rate x10", VCON, "k = min(dt / self.tau_s, 1.0)",
           "k = min(10.0 * dt / self.tau_s, 1.0)", VC_TESTS),
    Mutant("velocity consistency: correction sign flipped", VCON, "        return v + b\n", "        return v - b\n",
           VC_TESTS),
    Mutant("velocity consistency: jumps learned", VCON, "if not (abs(dx) <= self.jump_m and",
           "if False and not (abs(dx) <= self.jump_m and", VC_TESTS),
    # --- projection operator
    Mutant("projection: no clip after the step", "offboard/math/projection.py",
           "        if out[i] > hi[i]:\n            out[i] = hi[i]", "        if False:\n            out[i] = hi[i]"),
)


def copy_tree(dst: Path) -> None:
    ignore = shutil.ignore_patterns(".git", "__pycache__", "*.egg-info", ".pytest_cache", "runs", "*.png")
    for name in ("offboard", "sitl_mock", "tests", "configs", "tools", "pyproject.toml"):
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dst / name, ignore=ignore)
        elif src.exists():
            shutil.copy2(src, dst / name)


def run_mutant(m: Mutant, work: Path, jit: bool = True) -> tuple[str, str, float]:
    """Apply ``m`` to the copy in ``work``, run its tests there, restore the file (with its mtime, so that
    numba's cache of the unmutated modules stays valid across mutants)."""
    t0 = time.perf_counter()
    f = work / m.path
    orig = f.with_suffix(f.suffix + ".orig")
    shutil.copy2(f, orig)
    try:
        text = f.read_text()
        if m.old and text.count(m.old) != 1:
            raise SystemExit(f"mutant {m.name!r}: the text to replace occurs {text.count(m.old)} times in {m.path}")
        if m.old:
            f.write_text(text.replace(m.old, m.new))
        env = {**os.environ, "PYTHONPATH": str(work), "NUMBA_CACHE_DIR": str(work / ".numba")}
        if not jit:
            env["NUMBA_DISABLE_JIT"] = "1"
        cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "-W", "ignore", *m.tests]
        p = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True, timeout=1200)
    finally:
        shutil.copy2(orig, f)
        orig.unlink()
    if p.returncode == 0:
        return "SURVIVED", "", time.perf_counter() - t0
    failed = [ln.split(" ")[1] for ln in p.stdout.splitlines() if ln.startswith("FAILED ") or ln.startswith("ERROR ")]
    return "KILLED", (failed[0] if failed else p.stdout.strip().splitlines()[-1]), time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[1])
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--only", nargs="+", help="run only mutants whose name contains one of these words")
    ap.add_argument("--keep", action="store_true", help="keep the temporary copy (its path is printed)")
    ap.add_argument("--skip-baseline", action="store_true", help="do not first check that the unmutated copy passes")
    ap.add_argument("--fast-only", action="store_true", help="stage 1 only (interpreted quick tests); the mutants it "
                    "does not kill are reported as 'not killed by stage 1'")
    a = ap.parse_args(argv)
    todo = [m for m in MUTANTS if not a.only or any(w in m.name for w in a.only)]
    if a.only:  # in the order the words were given
        todo.sort(key=lambda m: min(i for i, w in enumerate(a.only) if w in m.name))
    if a.list:
        for m in todo:
            print(f"{m.name:50s} {m.path}")
        return 0
    # check every mutant applies before spending minutes
    for m in todo:
        n = (ROOT / m.path).read_text().count(m.old)
        if n != 1:
            print(f"mutant {m.name!r}: the text to replace occurs {n} times in {m.path}", file=sys.stderr)
            return 2
    work = Path(tempfile.mkdtemp(prefix="offboard-mutants-"))
    rows = []
    try:
        copy_tree(work)
        # the unmutated copy must pass the same tests, or a "kill" means nothing
        if not a.skip_baseline:
            status, by, dt = run_mutant(Mutant("(none: the unmutated tree)", ASMC, "", "", FAST), work, jit=False)
            if status == "SURVIVED" and not a.fast_only:
                status, by, dt2 = run_mutant(Mutant("(none: the unmutated tree)", ASMC, "", "", ALL), work)
                dt += dt2
            if status != "SURVIVED":
                print(f"the unmutated tree fails {by}: fix that first", file=sys.stderr)
                return 2
            print(f"baseline: the unmutated tree passes {', '.join(FAST if a.fast_only else FAST + ALL)} ({dt:.0f} s)",
                  flush=True)
        for m in todo:
            status, by, dt = run_mutant(replace(m, tests=FAST), work, jit=False)
            if status == "KILLED":
                by += " (stage 1, interpreted)"
            elif a.fast_only:
                status = "STAGE1-SURVIVED"
            else:
                status, by, dt2 = run_mutant(m, work)
                dt += dt2
                if status == "SURVIVED" and m.tests != ALL:  # give every guarding test a chance
                    status, by, dt2 = run_mutant(replace(m, tests=ALL), work)
                    dt += dt2
            rows.append((m, status, by))
            print(f"{status:8s} {m.name:50s} {by}  ({dt:.0f} s)", flush=True)
    finally:
        if a.keep:
            print(f"copy kept in {work}")
        else:
            shutil.rmtree(work, ignore_errors=True)
    surv = [m for m, s, _ in rows if s != "KILLED"]
    print(f"\n{len(rows) - len(surv)} of {len(rows)} mutants killed; survivors: "
          + (", ".join(m.name for m in surv) if surv else "none"))
    print("\n| mutant | file | result | killed by |\n|---|---|---|---|")
    for m, s, by in rows:
        print(f"| {m.name} | `{m.path}` | {s.lower()} | {f'`{by}`' if by else '—'} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""tools/reproduce_paper.py runs end to end and writes a report with both figures and both tables."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_reproduce_paper_quick_writes_report_and_figures(tmp_path):
    out = tmp_path / "report.md"
    subprocess.run([sys.executable, str(ROOT / "tools/reproduce_paper.py"), "--quick", "--out", str(out)],
                   check=True, capture_output=True, text=True, timeout=600)
    text = out.read_text()
    assert "Quick mode" in text
    assert "Table 2" in text and "Table 3" in text and "Where we disagree with the paper" in text
    for cfg in ("paper", "paper_tuned", "paper_realistic"):
        for fig in ("fig1_errors", "fig2_estimates"):
            png = tmp_path / "figures" / f"{fig}_{cfg}.png"
            assert png.stat().st_size > 10_000, png
            assert f"figures/{fig}_{cfg}.png" in text
    for name in ("Adaptive SMC", "Conventional SMC", "PID", "Backstepping", "Geometric"):
        assert name in text


def _doc_asmc_rows():
    """(scenario, d(t)) -> (max error after settling, settling, RMS last half) of the ASMC rows of every Table 3
    in docs/paper_reproduction.md (None for "—")."""
    import re

    rows, cfg = {}, None
    for line in (ROOT / "docs/paper_reproduction.md").read_text().splitlines():
        m = re.match(r"## .*`configs/(\w+)\.yaml`", line)
        if m:
            cfg = m.group(1)
        m = re.match(r"### Table 3(?: \((\w+)\))?: comparison, d\(t\) (on|off)", line)
        if m:
            key = (m.group(1) or cfg, "paper" if m.group(2) == "on" else "none")
        if line.startswith("| Adaptive SMC"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            rows[key] = tuple(None if c == "—" else float(c) for c in cells[3:6])
    return rows


def test_reproduction_report_numbers_are_what_the_code_flies():
    """Every ASMC number of docs/paper_reproduction.md's Table 3s, re-flown now: equal to the printed digits
    (+-1 in the last one, +-1 % relative).  A change of the law that moves them fails here until the report is
    regenerated (python tools/reproduce_paper.py)."""
    sys.path.insert(0, str(ROOT / "tools"))
    from reproduce_paper import load_config
    from offboard.sim import simulate

    rows = _doc_asmc_rows()
    assert len(rows) == 8, sorted(rows)  # 3 scenarios + the no-join one, d(t) off and on
    for (cfg, dist), (emax, ts, rms) in rows.items():
        m = simulate(load_config(cfg).with_overrides(controller="asmc", disturbance=dist)).metrics
        for name, doc, got, digits in (("max error after settling", emax, m["max_error_after_settle_m"], 4),
                                       ("settling", ts, m["settling_time_s"], 2),
                                       ("RMS last half", rms, m["rmse_last_half_m"], 4)):
            if doc is None:
                assert got is None, (cfg, dist, name, got)
            else:
                assert abs(got - doc) <= 10.0**-digits + 0.01 * abs(doc), (cfg, dist, name, got, doc)

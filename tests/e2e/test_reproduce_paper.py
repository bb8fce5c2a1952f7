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

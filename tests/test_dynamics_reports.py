import json

import pytest

from tensfem.cli import main


def test_convergence_report_quick(tmp_path):
    out = tmp_path / "conv"
    assert main(["convergence", "--out", str(out), "--quick", "--repeats", "1"]) == 0
    s = json.loads((out / "convergence.json").read_text())
    assert s["orders"]["verlet"] == pytest.approx(2.0, abs=0.1)
    assert s["orders"]["yoshida4"] == pytest.approx(4.0, abs=0.3)
    assert s["orders"]["pefrl"] == pytest.approx(4.0, abs=0.3)
    assert set(s["orders"]) == {"verlet", "yoshida4", "pefrl", "RK45", "DOP853"}
    report = (out / "report.md").read_text()
    assert "Who wins" in report and "fastest" in report and "python" in report
    for png in ("smooth_error_vs_time.png", "chain_error_vs_work.png"):
        assert (out / png).stat().st_size > 10_000


def test_stability_table_quick(tmp_path):
    out = tmp_path / "stab"
    assert main(["stability", "--out", str(out), "--quick"]) == 0
    rows = {r["detail"]: r for r in json.loads((out / "stability.json").read_text())["rows"]}
    assert rows["X-module, v0 = 5 m/s, dt = 1.1 × critical"]["outcome"] == "refused"
    assert rows["X-module, dt = 1.1 × critical with allow_unstable"]["outcome"] == "stopped"
    assert "energy blow-up" in rows["X-module, dt = 1.1 × critical with allow_unstable"]["reason"]
    assert rows["X-module, v0 = 5 m/s, dt = 0.5 × critical"]["outcome"] == "accepted"
    for e in (2, 4, 6, 8):
        assert rows[f"X-module, bar/cable k = 1e{e}"]["outcome"] == "accepted"
    assert rows["X-module, cable rest lengths 1.1 l"]["outcome"] == "accepted"
    crushed = rows["100 discs, lock ×20, v0 = 50 m/s, PEFRL"]
    assert crushed["outcome"] == "stopped" and "crossed" in crushed["reason"]

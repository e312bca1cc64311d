import json

import pytest

from tensfem.cli import main


def test_convergence_report_quick(tmp_path):
    """The exact-solution case shows each fixed-step scheme at its order; on the chain every scheme's error keeps
    falling with its step until it reaches the reference's floor; adaptive schemes get no order."""
    import numpy as np

    from tensfem.formats.files import read_csv

    out = tmp_path / "conv"
    assert main(["convergence", "--out", str(out), "--quick", "--repeats", "1"]) == 0
    s = json.loads((out / "convergence.json").read_text())
    assert s["orders"]["verlet"] == pytest.approx(2.0, abs=0.1)
    assert s["orders"]["yoshida4"] == pytest.approx(4.0, abs=0.3)
    assert s["orders"]["pefrl"] == pytest.approx(4.0, abs=0.3)
    assert set(s["orders"]) == {"verlet", "yoshida4", "pefrl"}  # fixed-step schemes only
    smooth = s["orders_by_case"]["smooth"]
    assert all(smooth[m]["n_points"] >= 4 and smooth[m]["r2"] > 0.99 for m in ("verlet", "yoshida4", "pefrl"))
    assert s["floors"]["smooth"] < 1e-10 and s["floors"]["chain"] < 1e-7
    rows = read_csv(out / "convergence.csv")
    chain = rows["case"] == "chain"
    for m in ("verlet", "yoshida4", "pefrl"):
        sel = chain & (rows["method"] == m)
        err = rows["error"][sel][np.argsort(-rows["dt"][sel])]  # from the largest step down
        resolved = err > 10 * s["floors"]["chain"]
        assert np.all(np.diff(err[resolved]) < 0), (m, err)  # no plateau above the floor
    for m in ("RK45", "DOP853"):  # error against rtol: it falls as rtol tightens
        sel = chain & (rows["method"] == m)
        assert np.all(np.diff(rows["error"][sel][np.argsort(-rows["rtol"][sel])]) < 0)
    report = (out / "report.md").read_text()
    assert "Who wins" in report and "fastest" in report and "floor" in report and "Why:" in report
    for png in ("smooth_error_vs_time.png", "chain_error_vs_work.png", "chain_error_vs_dt.png",
                "lattice_error_vs_rtol.png"):
        assert (out / png).stat().st_size > 10_000


def test_stability_table_quick(tmp_path):
    out = tmp_path / "stab"
    assert main(["stability", "--out", str(out), "--quick"]) == 0
    rows = {r["detail"]: r for r in json.loads((out / "stability.json").read_text())["rows"]}
    assert rows["X-module, v0 = 5 m/s, dt = 1.1 × critical"]["outcome"] == "refused"
    assert rows["X-module, dt = 1.1 × critical with allow_unstable"]["outcome"] == "stopped"
    assert "energy blow-up" in rows["X-module, dt = 1.1 × critical with allow_unstable"]["reason"]
    # Verlet at 0.5 × critical stays bounded but loses ~14 % of the energy: not "accepted"
    half = rows["X-module, v0 = 5 m/s, dt = 0.5 × critical"]
    assert half["outcome"] == "inaccurate" and half["energy_drift"] > 1e-3 and "exceeds 0.001" in half["reason"]
    assert rows["X-module, v0 = 5 m/s, PEFRL, dt = 0.2 × critical"]["outcome"] == "accepted"
    for e in (2, 4, 6, 8):
        r = rows[f"X-module, bar/cable k = 1e{e}"]
        assert r["outcome"] == "accepted" and r["energy_drift"] <= 1e-3
    assert rows["X-module, cable rest lengths 1.1 l"]["outcome"] == "accepted"
    limits = json.loads((out / "stability.json").read_text())["limits"]
    for lim in limits:  # the true limit lies below the estimate under a strike; accuracy needs far smaller steps
        assert 0.3 < lim["bounded"] < 1.0 and lim["accurate"] < 0.2 * lim["bounded"]
    crushed = rows["100 discs, lock ×20, v0 = 50 m/s, PEFRL"]
    assert crushed["outcome"] == "stopped" and "crossed" in crushed["reason"]

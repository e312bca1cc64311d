"""``tensfem verify`` (docs/verification.md): the catalogue passes, names every case's source, and fails, with exit
code 3, when a reference is broken."""

from __future__ import annotations

import json

from tensfem.cli import main
from tensfem.verification import CATALOGUE, Case, Check, run_catalogue, write_report
from tensfem.verification import cases as _  # noqa: F401  (the catalogue)


def test_every_case_of_the_catalogue_passes_and_names_its_source(tmp_path):
    results = run_catalogue(quick=False)
    assert len(results) == len(CATALOGUE) >= 16
    failed = [(r.case.name, r.error, [c for c in r.checks if not c.passed]) for r in results if not r.passed]
    assert not failed
    md, js = write_report(tmp_path, results, quick=False)
    data = json.loads(js.read_text())
    assert data["passed"] and data["n_failed"] == 0
    text = md.read_text()
    doc = open("docs/verification.md").read()
    for r in results:
        assert "docs/verification.md §" in r.case.source, r.case.name
        section = r.case.source.split("docs/verification.md ")[1].rstrip(")").split(";")[0]
        assert f"## {section} " in doc and f"`{r.case.name}`" in doc, r.case.name
        assert f"**{r.case.name}**" in text


def test_a_broken_reference_fails_the_run_with_exit_3(tmp_path, monkeypatch):
    broken = Case("broken", "statics", "a deliberately wrong reference (docs/verification.md §1)",
                  lambda: [Check("two plus two", 5.0, 2.0 + 2.0, 1e-12)])
    raising = Case("raises", "statics", "a case whose computation fails (docs/verification.md §1)",
                   lambda: [Check("x", 1.0, 1 / 0, 0.0)])
    results = run_catalogue(cases=[broken, raising])
    assert [r.passed for r in results] == [False, False]
    assert "ZeroDivisionError" in results[1].error
    monkeypatch.setattr("tensfem.verification.CATALOGUE", [CATALOGUE[0], broken])
    assert main(["--quiet", "verify", "--quick", "--out", str(tmp_path / "v")]) == 3
    text = (tmp_path / "v" / "verify.md").read_text()
    assert "**FAIL**" in text and "1 of 2 cases passed" in text


def test_a_check_with_no_finite_value_fails() -> None:
    assert not Check("nan", 1.0, float("nan"), 1.0).passed
    assert Check("zero reference", 0.0, 1e-13, 1e-12).passed  # relative falls back to absolute at zero
    assert not Check("off", 1.0, 1.1, 1e-3).passed

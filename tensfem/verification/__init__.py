"""``tensfem verify``: a catalogue of verification cases that runs from the installed package (docs/verification.md).

Each :class:`Case` computes tensfem's values of some quantities and holds each against a reference that tensfem did
not compute: a closed form, a published number, or an independent implementation shipped beside the catalogue
(:mod:`.dome`). A :class:`Check` passes when the difference is within its tolerance. ``quick`` cases run in
seconds each; the full catalogue adds the longer ones. The tests run the same catalogue (tests/test_verify.py).
"""

from __future__ import annotations

import math
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ..documents import Document, Value

__all__ = ["CATALOGUE", "Case", "CaseResult", "Check", "run_catalogue", "write_report"]


@dataclass(frozen=True)
class Check:
    """One quantity: tensfem's ``value`` against the ``reference``, passing when the absolute difference is at most
    ``tol`` (``relative``: at most ``tol`` times the reference's magnitude)."""

    quantity: str
    reference: float
    value: float
    tol: float
    relative: bool = True

    @property
    def difference(self) -> float:
        d = abs(self.value - self.reference)
        return d / abs(self.reference) if self.relative and self.reference != 0 else d

    @property
    def passed(self) -> bool:
        return math.isfinite(self.value) and self.difference <= self.tol


@dataclass(frozen=True)
class Case:
    """A verification case: ``name``, the ``capability`` it covers, its ``source`` (the reference's origin, with
    its section in docs/verification.md), and ``run``, which returns its checks. ``quick``: part of
    ``tensfem verify --quick``."""

    name: str
    capability: str
    source: str
    run: Callable[[], Sequence[Check]]
    quick: bool = True


@dataclass(frozen=True)
class CaseResult:
    case: Case
    checks: tuple[Check, ...]
    wall_s: float
    error: str = ""

    @property
    def passed(self) -> bool:
        return not self.error and bool(self.checks) and all(c.passed for c in self.checks)


CATALOGUE: list[Case] = []


def case(name: str, capability: str, source: str, quick: bool = True
         ) -> Callable[[Callable[[], Sequence[Check]]], Callable[[], Sequence[Check]]]:
    """Register a case in :data:`CATALOGUE` (decorator)."""
    def register(fn: Callable[[], Sequence[Check]]) -> Callable[[], Sequence[Check]]:
        CATALOGUE.append(Case(name, capability, source, fn, quick))
        return fn

    return register


def run_catalogue(quick: bool = False, cases: Sequence[Case] | None = None,
                  progress: Callable[[Case], None] | None = None) -> list[CaseResult]:
    """Run the catalogue (the quick cases only with ``quick``); a case that raises fails with its error."""
    from . import cases as _  # noqa: F401  (registers the catalogue)

    chosen = [c for c in (CATALOGUE if cases is None else cases) if c.quick or not quick]
    out = []
    for c in chosen:
        if progress is not None:
            progress(c)
        t0 = time.perf_counter()
        try:
            checks = tuple(c.run())
            err = ""
        except Exception as exc:  # a case that breaks is a failed case, reported with its cause
            checks = ()
            err = f"{type(exc).__name__}: {exc} ({traceback.extract_tb(exc.__traceback__)[-1].name})"
        out.append(CaseResult(c, checks, time.perf_counter() - t0, err))
    return out


@dataclass
class _Report:
    results: list[CaseResult]
    quick: bool
    rows: list[list[Value]] = field(default_factory=list)

    def json(self) -> Document:
        from ..reports.markdown import environment

        return {"passed": all(r.passed for r in self.results), "quick": self.quick,
                "n_cases": len(self.results), "n_failed": sum(not r.passed for r in self.results),
                "cases": [{"name": r.case.name, "capability": r.case.capability, "source": r.case.source,
                           "passed": r.passed, "wall_s": r.wall_s, "error": r.error,
                           "checks": [{"quantity": c.quantity, "reference": c.reference, "value": c.value,
                                       "difference": c.difference, "tolerance": c.tol,
                                       "relative": c.relative, "passed": c.passed} for c in r.checks]}
                          for r in self.results],
                "environment": environment()}

    def markdown(self) -> str:
        from ..reports.markdown import footer, md_table

        n_fail = sum(not r.passed for r in self.results)

        def cell(text: str) -> str:  # a table cell: its pipes escaped
            return text.replace("|", "\\|")

        rows = []
        for r in self.results:
            if r.error:
                rows.append([r.case.name, r.case.capability, "—", "—", "—", "—", "—", f"**error**: {cell(r.error)}"])
            for c in r.checks:
                rows.append([r.case.name, r.case.capability, cell(c.quantity), f"{c.reference:.10g}", f"{c.value:.10g}",
                             f"{c.difference:.2e}", f"{c.tol:.2g}" + (" rel" if c.relative else " abs"),
                             "pass" if c.passed else "**FAIL**"])
        sources = [f"* **{r.case.name}** ({r.case.capability}): {r.case.source}" for r in self.results]
        return "\n".join([
            "# tensfem verify" + (" --quick" if self.quick else "") + "\n",
            f"**{len(self.results) - n_fail} of {len(self.results)} cases passed**"
            + (f", {n_fail} failed" if n_fail else "") + f" ({sum(r.wall_s for r in self.results):.1f} s). "
            "Each quantity is tensfem's value against a reference tensfem did not compute; the sources are below "
            "and in docs/verification.md.\n",
            md_table(["case", "capability", "quantity", "reference", "tensfem", "difference", "tolerance",
                      "result"], rows, ""),
            "\n## Sources\n", *sources, "", footer()])


def write_report(out: Path, results: list[CaseResult], quick: bool) -> tuple[Path, Path]:
    """verify.md and verify.json in ``out``."""
    from ..formats.files import write_json, write_text

    rep = _Report(results, quick)
    out.mkdir(parents=True, exist_ok=True)
    return write_text(out / "verify.md", rep.markdown()), write_json(out / "verify.json", rep.json())

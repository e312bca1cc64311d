"""The hostile-input campaign (scripts/hostile.py): generated bad input through the command line, every case
clean (accepted when valid, refused or stopped in one line, never a traceback, a run past its budget, a silent
accept of input the docs call invalid, or a numpy warning). The short form runs by default; the long one, which
docs/reliability.md reports, under ``-m slow``."""

import importlib.util
import sys

import pytest

from .scenes_helper import ROOT


def _campaign():
    spec = importlib.util.spec_from_file_location("hostile", ROOT / "scripts" / "hostile.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["hostile"] = module  # (dataclasses look their module up by name)
    spec.loader.exec_module(module)
    return module


def _defects(n: int) -> list[str]:
    h = _campaign()
    results = h.campaign(n)
    assert len(results) >= min(n, 100)
    assert {o.outcome for o in results} & {"refused", "accepted"} == {"refused", "accepted"}
    return [f"{o.case.base} {o.case.mutations}: {o.outcome}: {o.message[:200]}" for o in results if o.defect]


def test_the_short_campaign_is_clean():
    assert not _defects(150)


def test_the_campaign_sees_a_defect():
    """The classification can fail: an invalid value the schema no longer checks is a silent accept."""
    h = _campaign()
    case = h.Case("static", (("set", ("controller", "type"), "arc_length"),), h.INVALID, "type")
    assert h.run_case(case).outcome == "silent accept"
    case = h.Case("static", (("set", ("controller", "step"), 0.0),), h.INVALID, "step")
    o = h.run_case(case)
    assert o.outcome == "refused" and "step" in o.message and h.named(o)


@pytest.mark.slow
def test_the_long_campaign_is_clean():
    assert not _defects(10_000)


@pytest.mark.parametrize("base,mutation,outcome,words", [
    ("static", ("set", ("scene", "name"), ""), "refused", "name: must not be empty"),
    ("static", ("set", ("structure", "members", 1, 0), True), "refused", "must hold node indices"),
    ("static", ("set", ("structure", "nodes", 1, 1), "0.5"), "refused", "nodes: expected numbers, got '0.5'"),
    ("dynamic", ("set", ("impact", "nodes"), []), "refused", "at least one node"),
    ("static", ("set", ("stop", "max_steps"), 10**30), "refused", "max_steps: must be an integer from 1 to"),
    ("dynamic", ("set", ("structure", "node_mass", 2), 2.2e-313), "refused", "too small for an explicit run"),
    ("static", ("set", ("controller", "step"), 5e-324), "stopped", "step size fell below its minimum"),
    ("static", ("set", ("controller", "step"), 1.3e157), "stopped", "run st"),
    ("analyze", ("extra", (), "bogus_key"), "refused", "[bogus_key]: unknown section"),
    ("cluster", ("set", ("cluster", 0, "name"), ""), "refused", "name: must not be empty"),
    ("devices", ("set", ("ground", "stiffness"), 4.758668840631677e+16), "refused", "max_steps"),
    ("dynamic", ("set", ("structure", "node_mass", 2), 4.376254341865488e-308), "refused",
     "stiffness over its mass overflows"),
    ("cluster", ("set", ("structure", "axial_stiffness", 0), 7.626128618752032e+188), "stopped",
     "step size fell below its minimum"),
])
def test_the_campaigns_findings_are_refused_in_one_line(base, mutation, outcome, words):
    """What the campaign found: booleans and strings read as numbers, an empty name or node list, a path of 10³⁰
    steps, a subnormal mass (an internal LinAlgError), a subnormal step (cut back for ever), a step of 1e157
    (an OverflowError), `analyze` ignoring a table no kind knows; among the devices, a cluster's empty set name,
    and a ground so stiff that the run would take 5·10⁷ steps (refused before it starts, by its step limit); a
    mass of 4e-308 kg, whose k/m overflowed inside the eigensolver (a LinAlgError); a cable over a pulley with
    friction of EA 8e188 N, whose slipping run's Newton slope underflowed (a ZeroDivisionError)."""
    h = _campaign()
    o = h.run_case(h.Case(base, (mutation,), h.MAYBE, ""))
    assert (o.outcome, o.code) == (outcome, 2 if outcome == "refused" else 3), o.message
    assert words in o.message, o.message


def test_a_sweep_plotting_a_value_no_run_has_says_so_and_keeps_its_results(tmp_path):
    """Found by the campaign: ``--plot nosuch_value`` drew an empty sweep.png and exited 0."""
    h = _campaign()
    o = h.run_case(h.Case("sweep", (("sweep", "impact.v0=1,2", ("--plot", "nosuch_value", "--workers", "1")),),
                          h.INVALID, "--plot"))
    assert (o.outcome, o.code) == ("refused", 2) and "no run's summary has 'nosuch_value'" in o.message, o.message
    assert "impact.v0" in o.message  # the values it could plot


def test_bars_1e14_apart_in_stiffness_trace_without_a_warning():
    """Found by the campaign: the bordered solve at the limit point printed scipy's LinAlgWarning (ill-conditioned)
    beside the run's line; the conditioning is the structure's, and Newton's convergence checks the result."""
    h = _campaign()
    o = h.run_case(h.Case("static", (("set", ("structure", "axial_stiffness", 1), 3.1324413602879892e16),), h.MAYBE,
                          ""))
    assert o.outcome == "accepted", (o.outcome, o.message)


def test_a_sweep_leaves_this_processs_environment_as_it_was():
    """Dask's Nanny sets its workers' variables in the process that starts them (OMP_NUM_THREADS=1, PYTHONHASHSEED,
    ...). Found when the campaign's sweep, run before tests/test_resume.py in one pytest process, made the killed
    run's subprocess take one BLAS thread: its critical step differed by an ulp and --resume was refused."""
    import os

    h = _campaign()
    before = dict(os.environ)
    o = h.run_case(h.Case("sweep", (("sweep", "impact.v0=0.5,1.5", ("--workers", "1")),), h.MAYBE, ""))
    assert o.outcome == "accepted", o.message
    assert dict(os.environ) == before

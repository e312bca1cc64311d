"""Fuzzing: only tensfem's own errors escape the scene loader, the Structure constructor and the CLI, and
nothing is written for rejected input."""

import copy
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import tensfem as tf
from tensfem.cli import main
from tensfem.scene.model import parse_scene

ROOT = Path(__file__).resolve().parents[1]
BASES = [tomllib.loads(p.read_text()) for p in sorted((ROOT / "scenes").glob("*.toml"))]
values = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True),
                   st.text(max_size=8), st.lists(st.one_of(st.text(max_size=6), st.floats()), max_size=3),
                   st.dictionaries(st.text(max_size=5), st.integers(), max_size=2))


@st.composite
def mutated_scene(draw):
    d = copy.deepcopy(draw(st.sampled_from(BASES)))
    for _ in range(draw(st.integers(1, 4))):
        section = draw(st.sampled_from([*d.keys(), "extra", "integrater"]))
        op = draw(st.sampled_from(["set", "drop", "replace_section"]))
        if op == "replace_section":
            d[section] = draw(values)
        elif op == "drop":
            if isinstance(d.get(section), dict) and d[section]:
                d[section].pop(draw(st.sampled_from(sorted(d[section]))))
            else:
                d.pop(section, None)
        else:
            tab = d.setdefault(section, {})
            if isinstance(tab, dict):
                key = draw(st.one_of(st.sampled_from(sorted(tab) or ["x"]), st.text(max_size=6)))
                tab[key] = draw(values)
    return d


@settings(max_examples=2000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_scene())
def test_scene_loader_fuzz(d):
    try:
        scene = parse_scene(d, "fuzz.toml")
    except tf.TensfemError as exc:
        assert str(exc).startswith("fuzz.toml: ")
    else:
        if scene.is_static:
            assert scene.controller["step"] != 0 and (scene.loads or scene.prescribed or scene.sections["actuator"])
        elif scene.kind.name == "dynamic":
            assert scene.integrator["t_end"] > 0 and all(math.isfinite(i["v0"]) for i in scene.impacts)
        elif scene.kind.name == "modal":
            assert scene.sections["modal"]["n_modes"] >= 1 and not (scene.loads or scene.prescribed)


arrays = st.one_of(st.none(), st.floats(), st.text(max_size=3),
                   st.lists(st.lists(st.floats(-2, 2), min_size=0, max_size=4), max_size=5),
                   st.lists(st.integers(-3, 6), max_size=6))


@settings(max_examples=1000, deadline=None)
@given(nodes=arrays, members=arrays, kind=st.one_of(st.sampled_from(["bar", "cable", "rope"]), arrays),
       ea=arrays, rest=arrays, mass=arrays)
def test_structure_constructor_fuzz(nodes, members, kind, ea, rest, mass):
    try:
        s = tf.Structure(nodes, members, kind, axial_stiffness=ea, rest_length=rest,
                         node_mass=0.0 if mass is None else mass)
    except tf.TensfemError as exc:
        assert exc.args[0].startswith("Structure")
    else:
        assert np.all(s.rest_length > 0) and np.all(s.axial_stiffness > 0)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(args=st.lists(st.sampled_from(["--prestrain", "--k", "--l0", "--u-max", "--steps", "--direction", "-1", "0",
                                      "nan", "inf", "1e-3", "abc", "3", "horizontal", "--no-plots"]), max_size=6))
def test_cli_fuzz(tmp_path_factory, args):
    out = tmp_path_factory.mktemp("cli") / "out"
    try:
        rc = main(["two-string", "--out", str(out), "--no-plots", *args])
    except SystemExit as exc:  # argparse rejects the words themselves, before any work
        assert exc.code == 2
        assert not out.exists()
        return
    assert rc in (0, 2)
    if rc == 2:
        assert not out.exists()


@pytest.mark.slow
@settings(max_examples=20000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_scene())
def test_scene_loader_fuzz_long(d):
    test_scene_loader_fuzz.hypothesis.inner_test(d)

"""Kinds of analysis from one registry (tensfem.scene.kinds): tensfem's own, and a plug-in seen through its entry
point only (tests/toy_plugin, a package installed by putting it on PYTHONPATH, as pip would on site-packages)."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import tensfem as tf
from tensfem.cli import main
from tensfem.scene.kinds import analysis_kinds
from tensfem.scene.model import SceneError, parse_scene

PLUGIN = Path(__file__).resolve().parent / "toy_plugin"

MODULE = """
[scene]
name = "module"
[structure]
nodes = [[0.0, 0.0], [0.02, 0.0], [0.02, 0.02], [0.0, 0.02]]
members = [[0, 2], [1, 3], [0, 1], [1, 2], [2, 3], [3, 0]]
kind = ["bar", "bar", "cable", "cable", "cable", "cable"]
axial_stiffness = [3.0e5, 3.0e5, 25.0, 25.0, 25.0, 25.0]
node_mass = 0.0008
prestress = { cable_prestrain = 1e-3 }
"""


def _tensfem(*args, cwd=None):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(PLUGIN), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run([sys.executable, "-m", "tensfem.cli", *args], capture_output=True, text=True, env=env,
                          cwd=cwd)


def test_a_plugged_in_kind_runs_as_a_scene(tmp_path):
    """The toy kind of tests/toy_plugin is known to `tensfem kinds`, parses its own [toy] table and runs into a
    folder like any scene; the lengths it writes are the structure's, scaled. No tensfem file names it."""
    scene = tmp_path / "toy.toml"
    scene.write_text(MODULE + '[analysis]\ntype = "member_lengths"\n[toy]\nscale = 2.0\n')
    listed = _tensfem("kinds")
    assert listed.returncode == 0, listed.stderr
    assert "member_lengths" in listed.stdout and "static" in listed.stdout
    out = tmp_path / "o"
    r = _tensfem("--quiet", "run", str(scene), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "measured, total length" in r.stdout
    with open(out / "lengths.csv") as fh:
        rows = [row for row in csv.reader(line for line in fh if not line.startswith("#"))]
    lengths = np.array([float(row[1]) for row in rows[1:]])
    expected = 2.0 * np.array([0.02 * np.sqrt(2)] * 2 + [0.02] * 4)
    assert np.allclose(lengths, expected, rtol=1e-12)
    assert json.loads((out / "summary.json").read_text())["n_members"] == 6
    bad = tmp_path / "bad.toml"
    bad.write_text(MODULE + '[analysis]\ntype = "member_lengths"\n[toy]\nscale = -1.0\n')
    r = _tensfem("--quiet", "run", str(bad), "--out", str(tmp_path / "b"))
    assert r.returncode == 2 and "[toy] scale: must be positive" in r.stderr and "Traceback" not in r.stderr


def test_without_the_plugin_its_kind_is_unknown_and_its_table_foreign():
    """In this process the plug-in is not installed: its kind is refused naming the known kinds, and a table of a
    kind the scene is not gets 'belongs to ... scenes'."""
    assert "member_lengths" not in analysis_kinds()
    data = {"scene": {"name": "m"}, "structure": {"builder": "prism"}, "analysis": {"type": "member_lengths"}}
    with pytest.raises(SceneError, match=r"\[analysis\] type: must be one of 'static', 'dynamic', 'self_stress'"):
        parse_scene(data)
    data["analysis"] = {"type": "self_stress"}
    data["integrator"] = {"t_end": 1.0}
    with pytest.raises(SceneError, match=r"\[integrator\]: belongs to dynamic scenes; this one is self_stress"):
        parse_scene(data)


def test_self_stress_is_a_scene_kind_and_the_same_as_analyze(tmp_path):
    """`[analysis] type = "self_stress"` run by `tensfem run` writes what `tensfem analyze` writes for the same
    structure: the X-module's one self-stress state and its rigid-body modes only (b − n_free + r = s − m)."""
    scene = tmp_path / "m.toml"
    scene.write_text(MODULE + '[analysis]\ntype = "self_stress"\n[output]\nplots = false\n')
    assert main(["--quiet", "run", str(scene), "--out", str(tmp_path / "run")]) == 0
    dyn = tmp_path / "d.toml"
    dyn.write_text(MODULE + '[analysis]\ntype = "dynamic"\n[impact]\nnodes = [0]\nv0 = 1.0\n'
                            '[integrator]\nt_end = 0.001\n')
    assert main(["--quiet", "analyze", str(dyn), "--out", str(tmp_path / "an"), "--no-plots"]) == 0
    a = json.loads((tmp_path / "run" / "analysis.json").read_text())
    b = json.loads((tmp_path / "an" / "analysis.json").read_text())
    assert a["n_self_stress"] == b["n_self_stress"] == 1 and a["n_mechanisms"] == b["n_mechanisms"] == 0
    assert a["prestress_stable"] is b["prestress_stable"] is True
    drop = ("scene", "environment")
    assert {k: v for k, v in a.items() if k not in drop} == {k: v for k, v in b.items() if k not in drop}


def test_analyze_owns_its_folder_like_a_run(tmp_path, capsys):
    """An analysis into a folder that a live run holds is refused (issue 34: both used to exit 0 and mix files)."""
    out = tmp_path / "o"
    out.mkdir()
    (out / ".tensfem.lock").write_text(f"{os.getppid()}\n")
    assert main(["--quiet", "analyze", "prism", "--out", str(out), "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert f"in use by another tensfem run (PID {os.getppid()})" in err and len(err.strip().splitlines()) == 1
    assert not (out / "analysis.json").exists()


def test_run_scene_takes_a_path_and_the_flat_namespace_reaches_it(tmp_path):
    """tf.run_scene accepts a scene file's path; the flat namespace loads the solvers on first use."""
    scene = tmp_path / "m.toml"
    scene.write_text(MODULE + '[analysis]\ntype = "self_stress"\n[output]\nplots = false\n')
    s = tf.run_scene(scene, tmp_path / "o").summary
    assert s["status"] == 0 and s["n_self_stress"] == 1
    assert tf.load_scene(scene).kind.name == "self_stress"
    for name in ("StaticProblem", "trace_path", "ArcLength", "LoadControl", "DisplacementControl", "simulate",
                 "Recorder", "read_structure", "write_structure", "statics", "dynamics", "laws"):
        assert getattr(tf, name) is not None and name in dir(tf)
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        tf.nonsense  # noqa: B018

"""docs/python_api.md's script runs as written, and loading by set name means the same in Python and in scenes."""

import re
from pathlib import Path

import numpy as np
import pytest

import tensfem as tf

ROOT = Path(__file__).resolve().parents[1]


def test_the_docs_star_dome_script_runs_as_written(tmp_path, monkeypatch, capsys):
    """Python and tf.run_scene(out=None) find the same first limit point; nothing is written by the scene run."""
    pytest.importorskip("meshio")
    text = (ROOT / "docs" / "python_api.md").read_text(encoding="utf-8")
    (script,) = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    monkeypatch.chdir(tmp_path)
    exec(compile(script, "docs/python_api.md", "exec"), {})
    printed = capsys.readouterr().out
    values = re.findall(r"first limit point at λ = (\S+) N", printed)
    assert len(values) == 2 and values[0] == values[1]
    assert float(values[0]) > 0
    assert not list(tmp_path.iterdir())  # the scene run wrote nothing where it ran


def _square():
    return tf.Structure([[0, 0], [1, 0], [1, 1], [0, 1]], [[0, 1], [1, 2], [2, 3], [3, 0], [0, 2]], "bar",
                        axial_stiffness=1e3, node_mass=0.1, node_sets={"left": [0, 3], "right": [1, 2]})


def test_loads_and_supports_by_name_are_the_arrays_they_stand_for():
    """A set name, an index and a {set: axes} support give the arrays a user would type; a node named twice gets
    the sum; a bad name is one error naming the argument and the sets that exist."""
    s = _square()
    named = tf.StaticProblem(s, supports={"left": "xy"}, loads={"right": [1.0, -2.0], 1: [0.5, 0.0]})
    f = np.zeros((4, 2))
    f[[1, 2]] += [1.0, -2.0]
    f[1] += [0.5, 0.0]
    fixed = np.zeros((4, 2), bool)
    fixed[[0, 3]] = True
    by_array = tf.StaticProblem(s.replace(fixed=fixed), load=f)
    assert np.array_equal(named.load, by_array.load) and np.array_equal(named.structure.fixed, fixed)
    a = tf.trace_path(named, tf.LoadControl(step=0.5), lam_max=1.0)
    b = tf.trace_path(by_array, tf.LoadControl(step=0.5), lam_max=1.0)
    assert a.success and np.array_equal(a.x, b.x)
    only_x = tf.StaticProblem(s, supports={"left": ["x"]}, loads={"right": [1.0, 0.0]}, prescribed={3: [0, 1e-3]})
    assert only_x.structure.fixed[:, 0].tolist() == [True, False, False, True]
    assert not only_x.structure.fixed[:, 1].any() and only_x.prescribed[3, 1] == 1e-3
    with pytest.raises(tf.ValidationError, match=r"loads 'roof'.*no node set named 'roof'; known: left, right"):
        tf.StaticProblem(s, supports=["left"], loads={"roof": [0.0, 1.0]})
    with pytest.raises(tf.ValidationError, match=r"StaticProblem\.supports 'left' axes: axis 'z' does not exist"):
        tf.StaticProblem(s, supports={"left": "z"}, loads={"right": [0.0, 1.0]})
    one = tf.StaticProblem(s, supports="left", loads={"right": [1.0, 0.0]})  # one name, not its letters
    assert np.array_equal(one.structure.fixed, fixed)
    with pytest.raises(tf.ValidationError, match="give load or loads, not both"):
        tf.StaticProblem(s, load=f, loads={"right": [0.0, 1.0]})


def test_impacts_by_name_are_the_initial_velocities_they_stand_for():
    s = _square().replace(fixed=np.array([[True, True], [False, False], [False, False], [True, True]]))
    model = tf.TrussModel(s)
    v0 = np.zeros((4, 2))
    v0[[1, 2], 0] = 0.3
    a = tf.simulate(model, s.nodes, None, 0.05, impacts={"right": [0.3, 0.0]},
                    record=tf.Recorder(every=50, fields=("x",)))
    b = tf.simulate(model, s.nodes, v0, 0.05, record=tf.Recorder(every=50, fields=("x",)))
    assert a.success and np.array_equal(a.x, b.x)
    with pytest.raises(tf.ValidationError, match="impacts 'right': expected 2 components"):
        tf.simulate(model, s.nodes, None, 0.05, impacts={"right": [0.3, 0.0, 0.0]})

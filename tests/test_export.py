"""Exports (docs/interop.md): the openseespy script and the MuJoCo model of a structure, each run by its own
package and held against tensfem: OpenSees' linear static response, MuJoCo's tendon forces and frequencies."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse.linalg as spla

import tensfem as tf
from tensfem.builders.prism import prism
from tensfem.cli import main
from tensfem.errors import ValidationError
from tensfem.formats.mujoco import mjcf
from tensfem.formats.opensees import opensees_script
from tensfem.modal import modes
from tensfem.verification import dome


def _linear(s: tf.Structure, f: np.ndarray) -> np.ndarray:
    """tensfem's linear response K_t u = f about the structure's (prestressed) state."""
    asm = tf.Assembler(s)
    u = np.zeros(s.n_dofs)
    u[asm.free_dofs] = spla.spsolve(asm.tangent_stiffness(s.nodes, reduced=True).tocsc(), f.ravel()[asm.free_dofs])
    return u.reshape(s.nodes.shape)


def _dome() -> tuple[tf.Structure, np.ndarray]:
    s = tf.Structure(dome.NODES, dome.MEMBERS, "bar", axial_stiffness=dome.EA,
                     fixed=np.r_[np.zeros((7, 3)), np.ones((6, 3))].astype(bool))
    f = np.zeros((13, 3))
    f[0, 2] = -1.0
    return s, f


def _prism() -> tuple[tf.Structure, np.ndarray]:
    s = prism(3, prestrain=1e-3).structure
    f = np.zeros((6, 3))
    f[3:, 2], f[3, 0] = -0.01, 0.004
    return s, f


@pytest.mark.parametrize("make", [_dome, _prism], ids=["star dome", "prestressed prism"])
def test_opensees_linear_response_of_the_export_is_tensfems(make) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("openseespy.opensees")
    s, f = make()
    ns: dict[str, object] = {}
    exec(opensees_script(s, f), ns)  # the script as a user runs it
    ops = ns["ops"]
    ops.system("FullGeneral")  # type: ignore[attr-defined]
    ops.numberer("Plain")  # type: ignore[attr-defined]
    ops.constraints("Plain")  # type: ignore[attr-defined]
    ops.integrator("LoadControl", 1.0)  # type: ignore[attr-defined]
    ops.algorithm("Linear")  # type: ignore[attr-defined]
    ops.analysis("Static")  # type: ignore[attr-defined]
    assert ops.analyze(1) == 0  # type: ignore[attr-defined]
    u_os = np.array([ops.nodeDisp(i + 1) for i in range(s.n_nodes)])  # type: ignore[attr-defined]
    ops.wipe()  # type: ignore[attr-defined]
    u = _linear(s, f)
    assert np.abs(u_os - u).max() < 1e-9 * np.abs(u).max()


def _mujoco(s: tf.Structure, **kw):  # type: ignore[no-untyped-def]
    mujoco = pytest.importorskip("mujoco")
    m = mujoco.MjModel.from_xml_string(mjcf(s, **kw))
    qadr = []
    for i in range(s.n_nodes):
        for a in range(s.dim):
            if not s.fixed[i, a]:
                j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"node{i}_{'xyz'[a]}")
                qadr.append((int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j]), i, a))
    return mujoco, m, mujoco.MjData(m), qadr


def test_mujoco_tendon_forces_are_tensfems_with_clusters_and_slack_cables() -> None:
    s = prism(3, prestrain=1e-3).structure.with_cluster([3, 4, 5, 3], name="ring").with_cluster([3, 1, 2])
    mujoco, m, d, qadr = _mujoco(s)
    x = s.nodes + 2e-4 * np.random.default_rng(0).standard_normal(s.nodes.shape)
    x[s.fixed] = s.nodes[s.fixed]
    for q, _, i, a in qadr:
        d.qpos[q] = x[i, a] - s.nodes[i, a]
    mujoco.mj_forward(m, d)
    st = tf.Assembler(s).member_state(x)
    assert st.slack.any() and not st.slack.all()  # some cables slack at this configuration, some taut
    f = tf.Assembler(s).internal_force(x, st)
    for _, v, i, a in qadr:  # MuJoCo's passive (tendon spring) force on each joint is −∂E/∂x
        assert d.qfrc_passive[v] == pytest.approx(-f[i, a], rel=1e-9, abs=1e-9 * np.abs(f).max())
    ring = s.member_set("ring")
    k = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, "cluster0")
    assert d.ten_length[k] == pytest.approx(st.length[ring].sum(), rel=1e-12)


def test_mujoco_lowest_frequency_of_the_exported_prism_is_tensfems() -> None:
    s = prism(3, prestrain=1e-3).structure
    md = modes(s, n_modes=None)
    j = md.kinds.index("elastic")
    w, phi = md.omega[j], md.shapes[j]
    mujoco, m, d, qadr = _mujoco(s, timestep=2 * math.pi / w / 1000)
    amp = 1e-7 / np.abs(phi).max()  # small: the response is linear
    for q, _, i, a in qadr:
        d.qpos[q] = amp * phi[i, a]
    t, y = [], []
    for _ in range(10 * 1000):
        mujoco.mj_step(m, d)
        t.append(d.time)
        y.append(sum(s.node_mass[i] * phi[i, a] * d.qpos[q] for q, _, i, a in qadr))  # the modal coordinate
    crossings = [t[k] - y[k] * (t[k + 1] - t[k]) / (y[k + 1] - y[k]) for k in range(len(y) - 1)
                 if y[k] > 0 >= y[k + 1]]
    assert 1 / np.diff(crossings).mean() == pytest.approx(md.frequency_hz[j], rel=1e-6)


def test_export_command_writes_both_and_refuses_what_does_not_export(tmp_path) -> None:  # type: ignore[no-untyped-def]
    assert main(["--quiet", "export", "prism_clustered", "--to", "mujoco", "--out", str(tmp_path / "p.xml")]) == 0
    assert "cluster0" in (tmp_path / "p.xml").read_text()
    assert main(["--quiet", "export", "prism", "--to", "opensees", "--out", str(tmp_path / "p.py")]) == 0
    assert "corotTruss" in (tmp_path / "p.py").read_text()
    assert main(["--quiet", "export", "prism_clustered", "--to", "opensees", "--out", str(tmp_path / "c.py")]) == 2
    assert not (tmp_path / "c.py").exists()
    yielding = prism(3, prestrain=1e-3).structure.with_law(tf.laws.YieldingCable(yield_strain=0.01), [6])
    with pytest.raises(ValidationError, match="does not export to OpenSees"):
        opensees_script(yielding)
    with pytest.raises(ValidationError, match="does not export to MuJoCo"):
        mjcf(yielding)
    chain = tf.Structure([[0.0], [1.0]], [[0, 1]], "bar", axial_stiffness=1.0, node_mass=1.0)
    with pytest.raises(ValidationError, match="2 or 3 dimensions"):
        opensees_script(chain)

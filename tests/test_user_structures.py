"""A user's own tensegrity through the scene pipeline: structures from mesh files and inline arrays, static scenes
(arc-length, displacement control, events), dynamic scenes on inline structures, laws assigned by set."""

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from scipy.optimize import fsolve, minimize_scalar

import tensfem as tf
from tensfem.cli import main
from tensfem.formats import read_structure, write_structure
from tensfem.formats.files import read_csv
from tensfem.laws import YieldingCable
from tensfem.runs.runner import run_scene
from tensfem.scene.model import SceneError, load_scene, parse_scene

pytest.importorskip("meshio")

# the 24-member shallow star dome: apex, a ring of 6 nodes (rotated 30°), a base ring of 6 pinned nodes
EA, R, RHO, H_RING, H_APEX = 1e6, 0.5, 0.25, 0.06216, 0.08216


def star_dome() -> tf.Structure:
    out = np.deg2rad(np.arange(6) * 60.0)
    ring = out + np.pi / 6
    nodes = np.vstack([[[0.0, 0.0, H_APEX]], np.column_stack([RHO * np.cos(ring), RHO * np.sin(ring),
                                                                np.full(6, H_RING)]),
                       np.column_stack([R * np.cos(out), R * np.sin(out), np.zeros(6)])])
    members = ([[0, 1 + i] for i in range(6)] + [[1 + i, 1 + (i + 1) % 6] for i in range(6)]
               + [[1 + i, 7 + i] for i in range(6)] + [[1 + i, 7 + (i + 1) % 6] for i in range(6)])
    return tf.Structure(nodes, members, "bar", axial_stiffness=EA,
                        node_sets={"apex": [0], "ring": np.arange(1, 7), "base": np.arange(7, 13)})


C30 = np.cos(np.pi / 6)


def _lengths(za: float, rho: float, zi: float) -> tuple[float, float, float]:
    return float(np.hypot(rho, za - zi)), rho, float(np.sqrt(rho**2 + R**2 - 2 * rho * R * C30 + zi**2))


def symmetric_gradient(za: float, rho: float, zi: float) -> tuple[float, float, float]:
    """∂U/∂(z_apex, ρ_ring, z_ring) of the dome kept symmetric: an independent 3-unknown model of the path."""
    L = _lengths(H_APEX, RHO, H_RING)
    la, lr, ld = _lengths(za, rho, zi)
    ta, tr, td = (EA / L0 * (li - L0) for li, L0 in zip((la, lr, ld), L, strict=True))
    return (6 * ta * (za - zi) / la, 6 * ta * rho / la + 6 * tr + 12 * td * (rho - R * C30) / ld,
            -6 * ta * (za - zi) / la + 12 * td * zi / ld)


def symmetric_limit_load() -> float:
    """The first limit load under the apex load by scipy on the symmetric model: λ(z_a) = −∂U/∂z_a with the ring
    in equilibrium, maximised over z_a."""
    grad = symmetric_gradient

    def lam(za: float) -> float:
        q = fsolve(lambda q: grad(za, *q)[1:], (RHO, H_RING), xtol=1e-13)
        return -grad(za, *q)[0]

    res = minimize_scalar(lambda za: -lam(za), bounds=(H_APEX - 0.03, H_APEX), method="bounded",
                          options={"xatol": 1e-11})
    return float(-res.fun)


DOME_SCENE = """
[scene]
name = "star_dome"
description = "24-member shallow star dome, apex load, arc-length"

[structure]
file = "dome.vtu"

[analysis]
type = "static"

[[support]]
nodes = "base"

[[load]]
nodes = "apex"
force = [0.0, 0.0, -1.0]

[controller]
type = "arc_length"
step = 0.002
max_step = 0.01

[stop]
displacement = {node = "apex", axis = "z", value = -0.2}
max_steps = 2000

[output]
nodes = ["apex", "ring"]
reactions = ["base"]
vtu = true
vtu_every = 5
"""


def test_star_dome_from_a_vtu_file_snaps_through_by_arc_length(tmp_path):
    write_structure(star_dome(), tmp_path / "dome.vtu")
    (tmp_path / "dome.toml").write_text(DOME_SCENE)
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "dome.toml"), "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["success"] and "terminal event" in s["message"]
    kinds = [e["kind"] for e in s["events"]]
    assert kinds[0] == "limit_point" and "bifurcation" in kinds and kinds[-1] == "event"
    first = s["events"][0]["load_factor"]
    assert first == pytest.approx(symmetric_limit_load(), rel=1e-9)  # located to det K_ff = 0, independent model
    path = read_csv(out / "path.csv")
    uz = path["apex_uz_m"]
    assert uz[-1] == pytest.approx(-0.2, abs=1e-9)  # the stop event, located by bisection
    assert uz.min() < -2 * H_APEX and np.any(np.diff(uz) > 0)  # snapped through, past a snap-back of the apex
    assert path["load_factor"].min() < 0 < path["load_factor"].max()  # the load reverses on the unstable branch
    assert np.allclose(path["base_rz_N"], path["load_factor"], rtol=1e-8, atol=1e-6)  # the base carries the load
    assert path["negative_pivots"].max() >= 1
    frames = list(ET.parse(out / "path.pvd").getroot().iter("DataSet"))
    written = sorted({*range(0, len(uz), 5), len(uz) - 1})  # every 5th point and the last
    assert len(frames) == len(written)
    import meshio

    X = star_dome().nodes
    for frame, lam in zip(frames, path["load_factor"][written], strict=True):  # every written frame is an equilibrium
        x = X + meshio.read(out / frame.get("file")).point_data["displacement"]
        rho, zi = np.hypot(x[1:7, 0], x[1:7, 1]), x[1:7, 2]
        assert np.ptp(rho) < 1e-9 and np.ptp(zi) < 1e-9  # the path stays symmetric
        g = symmetric_gradient(x[0, 2], rho.mean(), zi.mean())
        scale = EA * 0.05
        assert abs(g[1]) < 1e-9 * scale and abs(g[2]) < 1e-9 * scale and abs(-g[0] - lam) < 1e-9 * scale


def test_structure_files_round_trip(tmp_path):
    s = tf.builders.prism(prestrain=0.01).structure.with_law(YieldingCable(0.05), [3, 4, 5])
    for name in ("p.vtu", "p.msh"):
        write_structure(s, tmp_path / name)
        r = read_structure(tmp_path / name, laws=s.laws)
        for field in ("nodes", "members", "kind", "axial_stiffness", "rest_length", "node_mass", "fixed", "law"):
            assert np.array_equal(getattr(r, field), getattr(s, field)), (name, field)
        assert {k: v.tolist() for k, v in r.node_sets.items()} == {k: v.tolist() for k, v in s.node_sets.items()}
        assert {k: v.tolist() for k, v in r.member_sets.items()} == {k: v.tolist() for k, v in s.member_sets.items()}
    assert not list(tmp_path.glob(".*"))  # nothing half-written


def test_structure_file_errors_name_the_field(tmp_path):
    import meshio

    meshio.Mesh(np.eye(3), [("triangle", np.array([[0, 1, 2]]))]).write(tmp_path / "tri.vtu")
    with pytest.raises(tf.ValidationError, match=r"tri\.vtu: has no line cells"):
        read_structure(tmp_path / "tri.vtu")
    meshio.Mesh(np.eye(3), [("line", np.array([[0, 1], [1, 2]]))]).write(tmp_path / "bare.vtu")
    with pytest.raises(tf.ValidationError, match=r"bare.vtu: cell data: needs axial_stiffness"):
        read_structure(tmp_path / "bare.vtu")
    meshio.Mesh(np.eye(3), [("line", np.array([[0, 1], [1, 2]]))],
                cell_data={"axial_stiffness": [np.array([1.0, -2.0])]}).write(tmp_path / "neg.vtu")
    with pytest.raises(tf.ValidationError, match=r"neg.vtu: Structure.axial_stiffness\[1\]: must be positive"):
        read_structure(tmp_path / "neg.vtu")
    (tmp_path / "junk.vtu").write_text("not a mesh")
    with pytest.raises(tf.ValidationError, match=r"junk\.vtu: meshio cannot read it"):
        read_structure(tmp_path / "junk.vtu")
    meshio.Mesh(np.eye(3), [("line", np.array([[0, 1], [1, 2]]))],
                cell_data={"youngs_modulus": [np.array([2e9, 2e9])], "area": [np.array([1e-6, 1e-6])]}).write(
        tmp_path / "ea.vtu")
    assert np.allclose(read_structure(tmp_path / "ea.vtu").axial_stiffness, 2e3)


INLINE_IMPACT = """
[scene]
name = "x_module_impact"
description = "an X-module written inline, struck at its W corner"

[structure]
nodes = [[0.0044721, 0.0134164], [-0.0134164, 0.0044721], [-0.0044721, -0.0134164], [0.0134164, -0.0044721]]
members = [[0, 2], [1, 3], [0, 1], [1, 2], [2, 3], [3, 0]]
kind = ["bar", "bar", "cable", "cable", "cable", "cable"]
axial_stiffness = [288600.0, 288600.0, 24.54, 24.54, 24.54, 24.54]
prestress = [-3.47e-4, -3.47e-4, 2.454e-4, 2.454e-4, 2.454e-4, 2.454e-4]
node_mass = 0.0008
node_sets = {west = [1], east = [3]}

[analysis]
type = "dynamic"

[impact]
nodes = "west"
v0 = 2.0

[integrator]
method = "pefrl"
safety = 0.05
t_end = 0.01
backend = "BACKEND"

[output]
every = 50
fields = ["x"]
histories = ["west", "east"]
"""


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_inline_structure_impact_conserves_energy(tmp_path, backend):
    if backend == "numba":
        pytest.importorskip("numba")
    (tmp_path / "x.toml").write_text(INLINE_IMPACT.replace("BACKEND", backend))
    out = tmp_path / backend
    assert main(["run", str(tmp_path / "x.toml"), "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == 0 and s["wave_analysis"] == "none" and s["backend"] == backend
    e = read_csv(out / "energy.csv")
    assert e["total_J"][0] == pytest.approx(0.5 * 0.0008 * 2.0**2, rel=1e-6)  # the strike's kinetic energy
    assert np.max(np.abs(e["total_J"] / e["total_J"][0] - 1)) < 1e-5 and s["energy_drift"] < 1e-5
    assert np.ptp(e["kinetic_J"]) > 0.1 * e["total_J"][0]  # energy does move between kinetic and elastic
    h = read_csv(out / "histories.csv")
    assert h["west_vx_m_per_s"][0] == pytest.approx(2.0) and "east_ux_m" in h
    with np.load(out / "fields.npz") as z:
        assert set(z.files) == {"x", "t_x"}


def test_inline_impact_numpy_and_numba_agree_bit_for_bit(tmp_path):
    pytest.importorskip("numba")
    runs = []
    for backend in ("numpy", "numba"):
        (tmp_path / f"{backend}.toml").write_text(INLINE_IMPACT.replace("BACKEND", backend))
        run_scene(load_scene(tmp_path / f"{backend}.toml"), tmp_path / f"o_{backend}", plots_enabled=False)
        with np.load(tmp_path / f"o_{backend}" / "fields.npz") as z:
            runs.append(z["x"])
    assert np.array_equal(runs[0], runs[1])


def scene_data(text: str) -> dict:
    import tomllib

    return tomllib.loads(text)


def test_unknown_set_names_are_named_with_a_suggestion(tmp_path):
    write_structure(star_dome(), tmp_path / "dome.vtu")
    d = scene_data(DOME_SCENE)
    d["support"][0]["nodes"] = "bsae"
    (tmp_path / "d.toml").write_text("")
    scene = parse_scene(d, str(tmp_path / "d.toml"))
    with pytest.raises(SceneError, match=r"d.toml: \[\[support\]\] #1 nodes: no node set named 'bsae'; did you "
                                         r"mean 'base'\?"):
        run_scene(scene, tmp_path / "o")
    assert not (tmp_path / "o").exists()  # nothing written for a scene that cannot be built
    d = scene_data(DOME_SCENE)
    d["load"][0]["force"] = [0.0, -1.0]
    with pytest.raises(SceneError, match=r"\[\[load\]\] #1 force: expected 3 components \(the structure is 3D\)"):
        run_scene(parse_scene(d, str(tmp_path / "d.toml")), tmp_path / "o")
    d = scene_data(DOME_SCENE)
    d["structure"]["file"] = "nope.vtu"
    with pytest.raises(SceneError, match=r"\[structure\] file: .*nope.vtu: no such file"):
        run_scene(parse_scene(d, str(tmp_path / "d.toml")), tmp_path / "o")


TWO_STRING_EVENTS = """
[scene]
name = "ts_events"
[structure]
builder = "two_string"
prestrain = 0.01
[analysis]
type = "static"
[[prescribed]]
pattern = "horizontal"
[controller]
type = "load"
step = 1e-4
[stop]
load_factor = 0.002
[[event]]
type = "reaction"
nodes = "centre"
axis = "x"
value = 0.1
[[event]]
type = "cable_slack"
member = 1
terminal = true
"""


def test_static_events_locate_a_reaction_and_stop_when_a_cable_goes_slack(tmp_path):
    (tmp_path / "e.toml").write_text(TWO_STRING_EVENTS)
    s = run_scene(load_scene(tmp_path / "e.toml"), tmp_path / "o", plots_enabled=False).summary
    ts = tf.builders.two_string(prestrain=0.01)
    kink = ts.l0 - ts.lbar  # the right string goes slack here
    ev = {e["name"]: e for e in s["events"] if e["kind"] == "event"}
    assert ev["cable 1 slack"]["load_factor"] == pytest.approx(kink, rel=1e-9)
    # while both strings are taut the reaction is 2 k u: it reaches 0.1 N at u = 0.1 / (2 k)
    assert ev["reaction x = 0.1 N"]["load_factor"] == pytest.approx(0.1 / (2 * ts.k), rel=1e-9)
    assert s["success"] and "terminal event 'cable 1 slack'" in s["message"]
    path = read_csv(tmp_path / "o" / "path.csv")
    assert path["load_factor"][-1] == pytest.approx(kink, rel=1e-9)  # the path ends at the located event


def test_displacement_control_and_a_yielding_law_by_set_in_a_scene(tmp_path):
    """The von Mises truss with its legs made yielding cables, its apex pulled up by displacement control:
    λ(w) = −2 min(k (l − l0), EA ε_y) (h + w)/l, l = √(a² + (h + w)²) (the load pattern points down)."""
    text = """
[scene]
name = "vm"
[structure]
builder = "von_mises"
[laws.soft]
type = "yielding_cable"
yield_strain = 0.01
members = "legs"
[analysis]
type = "static"
[[prescribed]]
pattern = "apex_load"
[controller]
type = "displacement"
node = "apex"
axis = "y"
step = 0.005
max_step = 0.005
[stop]
max_steps = 30
[output]
nodes = ["apex"]
"""
    (tmp_path / "vm.toml").write_text(text)
    s = run_scene(load_scene(tmp_path / "vm.toml"), tmp_path / "o", plots_enabled=False).summary
    assert s["success"] and s["laws"][-1] == {"type": "yielding_cable", "yield_strain": 0.01, "members": 2}
    assert any(e["kind"] == "yield" for e in s["events"])
    path = read_csv(tmp_path / "o" / "path.csv")
    w = path["apex_uy_m"]
    a, h, ea = 1.0, 0.2, 1e4
    l0, l = np.hypot(a, h), np.hypot(a, h + w)
    exact = -2 * np.minimum(ea / l0 * (l - l0), ea * 0.01) * (h + w) / l
    assert np.allclose(path["load_factor"], exact, rtol=1e-9, atol=1e-9) and w[-1] == pytest.approx(0.15)


def test_a_file_read_as_2d_with_a_nonzero_z_is_refused(tmp_path):
    import meshio

    p = tmp_path / "tilted.vtu"
    meshio.write(str(p), meshio.Mesh([[0.0, 0.0, 0.0], [1.0, 0.0, 0.5]], [("line", [[0, 1]])],
                                     cell_data={"axial_stiffness": [[1.0]]}))
    with pytest.raises(tf.ValidationError, match=r"dim: is 2, but point 1 has z = 0\.5"):
        tf.read_structure(p, dim=2)
    assert tf.read_structure(p).dim == 3


def test_a_vtu_whose_point_data_are_columns_reads(tmp_path):
    """Point data written with NumberOfComponents="1" (an (n, 1) array: ParaView does this) were refused:
    node_mass of shape (4, 1) (issue 34)."""
    import meshio

    from tensfem.formats.structure_file import read_structure

    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.3, 0.3, 1.0]])
    lines = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])
    meshio.Mesh(pts, [("line", lines)], point_data={"node_mass": np.full((4, 1), 0.5)},
                cell_data={"axial_stiffness": [np.full((6, 1), 1e4)]}).write(tmp_path / "c.vtu")
    assert 'NumberOfComponents="1"' in (tmp_path / "c.vtu").read_text()
    s = read_structure(tmp_path / "c.vtu")
    assert np.array_equal(s.node_mass, np.full(4, 0.5)) and np.all(s.axial_stiffness == 1e4)

"""Every builder's named sets against their documented definitions, computed here from coordinates and
connectivity, never from the builder's own bookkeeping (issue 35: the beam's struck set missed its struck face)."""

import numpy as np
import pytest

import tensfem as tf
from tensfem.builders.beam3d import beam3d
from tensfem.builders.strip2d import strip2d


def _same(a, b):
    return sorted(np.asarray(a).tolist()) == sorted(np.asarray(b).tolist())


def _beam_layers(s, side):
    """The layer (cell index along x) of each cell node: that of the bar it ends, whose midpoint lies inside its
    cell (x-bars end on the cell's ±x faces, which neighbouring cells share in x)."""
    layer = np.full(s.n_nodes, -1)
    for a, b in s.members[s.is_bar]:
        layer[[a, b]] = int(np.rint(0.5 * (s.nodes[a, 0] + s.nodes[b, 0]) / side))
    return layer


@pytest.mark.parametrize("interface", ["cross", "diamond"])
def test_beam_sets_are_their_documented_definitions(interface):
    """docs/physics.md §6–7: ``impact`` every node of the first layer (its struck face x = −side/2 included),
    ``impact_opposite`` every node of the last, ``right_base``/``left_base`` every node on the x = max / min faces,
    ``column_<i>`` the nodes of layer i (a junction: the lower layer it joins), ``junctions`` the nodes on no bar,
    ``bottom_line`` the cell nodes on the y = min face (a structure keeps its sets in index order; the lattice
    report sorts the line by x)."""
    nx, ny, nz, side = 4, 2, 2, 20e-3
    bm = beam3d(nx, ny, nz, interface=interface)
    s = bm.structure
    X, tol = s.nodes, 1e-9 * side
    layer = _beam_layers(s, side)
    on_bar = layer >= 0
    assert np.sum(on_bar) == 12 * nx * ny * nz
    assert _same(s.node_set("impact"), np.flatnonzero(layer == 0))
    assert _same(s.node_set("impact_opposite"), np.flatnonzero(layer == nx - 1))
    assert len(s.node_set("impact")) == len(s.node_set("impact_opposite")) == 12 * ny * nz
    struck_face = np.flatnonzero(np.abs(X[:, 0] - X[:, 0].min()) < tol)
    assert np.isin(struck_face, s.node_set("impact")).all() and _same(s.node_set("left_base"), struck_face)
    assert _same(s.node_set("right_base"), np.flatnonzero(np.abs(X[:, 0] - X[:, 0].max()) < tol))
    assert _same(s.node_set("junctions"), np.flatnonzero(~on_bar))
    junction_layer = np.floor(X[:, 0] / side + 0.5 - 1e-9).astype(int)  # x-interfaces: the lower layer
    col = np.where(on_bar, layer, junction_layer)
    for i in range(nx):
        assert _same(s.node_set(f"column_{i}"), np.flatnonzero(col == i)), i
    bottom = np.flatnonzero(on_bar & (np.abs(X[:, 1] - X[:, 1].min()) < tol))
    assert _same(s.node_set("bottom_line"), bottom)


def test_the_double_impact_strikes_equal_masses():
    """The beam's double impact gives the two ends the same momentum: its two struck sets weigh the same."""
    s = beam3d(30, 2, 2).structure
    m = s.node_mass
    assert m[s.node_set("impact")].sum() == pytest.approx(m[s.node_set("impact_opposite")].sum(), rel=1e-12)


def test_strip_sets_are_their_documented_definitions():
    """docs/physics.md §7: ``right_base`` the max-x corner of each last-column cell (one per row, on the strip's
    largest x), ``left_base`` the min-x corner of each first-column cell; ``impact`` the 4 nodes of one cell, a
    square of the cell's size, the leftmost cell of the middle row; ``impact_opposite`` its mirror at the right
    end; the columns partition the nodes."""
    rows, cols = 3, 6
    st = strip2d(rows, cols)
    s, X = st.structure, st.structure.nodes
    tol = 1e-9 * 20e-3
    assert _same(s.node_set("right_base"), np.flatnonzero(np.abs(X[:, 0] - X[:, 0].max()) < tol))
    assert _same(s.node_set("left_base"), np.flatnonzero(np.abs(X[:, 0] - X[:, 0].min()) < tol))
    assert len(s.node_set("right_base")) == len(s.node_set("left_base")) == rows
    for name in ("impact", "impact_opposite"):
        sq = X[s.node_set(name)]
        d = np.sort(np.linalg.norm(sq[:, None] - sq[None], axis=2)[np.triu_indices(4, 1)])
        assert np.allclose(d[:4], d[0], rtol=1e-9) and np.allclose(d[4:], d[0] * np.sqrt(2), rtol=1e-9), name
    centre = {n: X[s.node_set(n)].mean(axis=0) for n in ("impact", "impact_opposite")}
    assert np.allclose(centre["impact"] + centre["impact_opposite"], X.min(axis=0) + X.max(axis=0), atol=tol)
    assert centre["impact"][0] < centre["impact_opposite"][0]
    cols_sets = [s.node_set(f"column_{i}") for i in range(cols)]
    assert _same(np.concatenate(cols_sets), np.arange(s.n_nodes))


def test_small_builders_sets():
    """The prism's ``bottom``/``top`` are its z = 0 and z = h nodes; the two-string system's ``centre`` is its
    middle node and ``ends`` the other two; the von Mises truss's ``apex`` is its highest node."""
    p = tf.builders.prism()
    z = p.structure.nodes[:, 2]
    assert _same(p.structure.node_set("bottom"), np.flatnonzero(np.abs(z) < 1e-12))
    assert _same(p.structure.node_set("top"), np.flatnonzero(np.abs(z - z.max()) < 1e-12))
    ts = tf.builders.two_string()
    x = ts.structure.nodes[:, 0]
    assert _same(ts.structure.node_set("centre"), [int(np.argsort(x)[1])])
    assert _same(ts.structure.node_set("ends"), [int(np.argmin(x)), int(np.argmax(x))])
    vm = tf.builders.von_mises()
    assert _same(vm.structure.node_set("apex"), [int(np.argmax(vm.structure.nodes[:, 1]))])


def test_a_prism_of_the_users_material_and_size_gets_its_own_mass_and_self_stressed_twist(tmp_path):
    from tensfem.scene.compose import compose
    from tensfem.scene.model import parse_scene

    steel = {"bar_E": 200e9, "bar_rho": 7850.0, "cable_E": 200e9, "cable_rho": 7850.0}
    scene = parse_scene({"scene": {"name": "steel"}, "structure": {"builder": "prism", **steel},
                         "analysis": {"type": "self_stress"}})
    s = compose(scene).structure
    titanium = tf.builders.prism().structure
    from tensfem.builders.prism import TI6AL4V

    # the node masses are the bars' (lumped at their ends): in proportion to the bars' density
    assert s.node_mass.sum() == pytest.approx(titanium.node_mass.sum() * 7850.0 / TI6AL4V["rho"], rel=1e-12)
    # the n-prism's default twist is its self-stressed one, 90° + 180°/n (the builder's and the CLI's)
    four = tf.builders.prism(n=4)
    assert four.twist_deg == pytest.approx(135.0)
    from tensfem.builders.prism import self_stressed_twist

    assert self_stressed_twist(4) == pytest.approx(135.0, abs=1e-4)

"""Bloch–Floquet dispersion (tensfem.bloch, the ``dispersion`` scene kind; docs/physics.md §12) against the
chains' closed forms, the finite lattice's own modes, and explicit pairs."""

import json

import numpy as np
import pytest

import tensfem as tf
from tensfem.bloch import cell, dispersion, long_wave_speeds, q_path, strained
from tensfem.errors import ValidationError
from tensfem.modal import modes

SCENES = tf.__path__[0] + "/scenes"


def chain_cell(masses, k=400.0, a=0.02):
    """A 1D cell of len(masses) masses at spacing a/len, springs k between them and to the next cell's first mass
    (the image node at x = a, massless: its mass is its master's)."""
    n = len(masses)
    x = np.arange(n + 1)[:, None] * (a / n)
    members = [[i, i + 1] for i in range(n)]
    return tf.Structure(x, members, "bar", stiffness=k, node_mass=[*masses, 0.0])


def test_monatomic_chain_is_two_root_k_over_m_sine_half_qa():
    k, m, a = 400.0, 0.05, 0.02
    c = cell(chain_cell([m], k, a), [[a]])
    assert c.pairs() == [(1, 0, (1,))]
    q, labels = q_path(c, ["G", "X"], 41)
    assert labels == ((0, "G"), (q.shape[0] - 1, "X")) and q[-1, 0] == pytest.approx(np.pi / a)
    d = dispersion(c, q, labels=labels)
    exact = 2 * np.sqrt(k / m) * np.abs(np.sin(q[:, 0] * a / 2)) / (2 * np.pi)
    np.testing.assert_allclose(d.frequency_hz[:, 0], exact, rtol=1e-10, atol=1e-9 * exact.max())
    np.testing.assert_allclose(long_wave_speeds(c, [1.0]), [a * np.sqrt(k / m)], rtol=1e-6)


def test_diatomic_chain_gap_and_optical_top():
    k, m1, m2 = 400.0, 0.05, 0.2
    c = cell(chain_cell([m1, m2], k), [[0.02]])
    q, labels = q_path(c, ["G", "X"], 81)
    d = dispersion(c, q, labels=labels)
    gaps = d.band_gaps()
    assert len(gaps) == 1
    np.testing.assert_allclose(gaps[0], np.sqrt([2 * k / m2, 2 * k / m1]) / (2 * np.pi), rtol=1e-10)
    top = np.sqrt(2 * k * (1 / m1 + 1 / m2)) / (2 * np.pi)
    assert d.frequency_hz[0, 1] == pytest.approx(top, rel=1e-12)  # the optical branch at Γ


def test_a_taut_string_has_a_transverse_band_through_its_geometric_stiffness_alone():
    """A 2D chain of masses on a cable under tension T: the transverse band is 2√(T/(m a))|sin(qa/2)|."""
    tension, ea, m, a = 30.0, 1e4, 0.05, 0.02
    s = tf.Structure([[0.0, 0.0], [a, 0.0]], [[0, 1]], "cable", axial_stiffness=ea,
                     rest_length=a * ea / (ea + tension), node_mass=[m, 0.0])
    c = cell(s, [[a, 0.0]])
    q, _ = q_path(c, ["G", "X"], 21)
    d = dispersion(c, q)
    transverse = 2 * np.sqrt(tension / (m * a)) * np.abs(np.sin(q[:, 0] * a / 2)) / (2 * np.pi)
    np.testing.assert_allclose(d.frequency_hz[:, 0], transverse, rtol=1e-9, atol=1e-9 * transverse.max())


def test_the_finite_chain_spectrum_lies_in_the_cell_bands_and_fills_them():
    """A fixed–fixed diatomic chain of N cells: every mode lies in a band of the cell (none in the gap), and the
    modes come closer to the band edges as N grows."""
    k, m1, m2, a = 400.0, 0.05, 0.2, 0.02
    c = cell(chain_cell([m1, m2], k, a), [[a]])
    q, _ = q_path(c, ["G", "X"], 201)
    bands = dispersion(c, q).frequency_hz
    lo, hi = bands.min(axis=0), bands.max(axis=0)
    edge = []
    for n_cells in (5, 20):
        n = 2 * n_cells + 1
        x = np.arange(n)[:, None] * (a / 2)
        mass = np.array([m1 if i % 2 == 0 else m2 for i in range(n)])
        fixed = np.zeros((n, 1), bool)
        fixed[[0, -1]] = True
        s = tf.Structure(x, [[i, i + 1] for i in range(n - 1)], "bar", stiffness=k, node_mass=mass, fixed=fixed)
        f = modes(s, n_modes=None).frequency_hz
        inside = ((f >= lo[0] - 1e-9) & (f <= hi[0] + 1e-9)) | ((f >= lo[1] - 1e-9) & (f <= hi[1] + 1e-9))
        assert inside.all(), f[~inside]
        edge.append(hi[1] - f.max())
    assert edge[1] < edge[0] / 4  # the optical top is approached as 1/N²


def test_pairs_given_or_found_are_the_same_and_bad_ones_are_refused():
    s = chain_cell([0.05, 0.2])
    found = cell(s, [[0.02]])
    given = cell(s, [[0.02]], pairs=[[2, 0, 0]])
    np.testing.assert_array_equal(found.master, given.master)
    with pytest.raises(ValidationError, match=r"periodicity\.pairs.*does not lie"):
        cell(s, [[0.02]], pairs=[[1, 0, 0]])
    with pytest.raises(ValidationError, match=r"periodicity\.vectors"):
        cell(s, [[0.02], [0.01]])
    with pytest.raises(ValidationError, match="needs 2 lattice vectors"):
        q_path(found, ["G", "M"])


def test_a_2d_strip_cell_doubly_periodic_scene(tmp_path):
    out = tmp_path / "d"
    res = tf.run_scene(f"{SCENES}/strip_cell_dispersion.toml", out=out)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == 0 and len(summary["long_wave_speeds_m_s"]) >= 2
    header = (out / "dispersion.csv").read_text().splitlines()[1].split(",")
    assert header[:5] == ["q_index", "q_norm", "q_x", "q_y", "q_z"] and header[5] == "band_1_hz"
    assert (out / "dispersion.png").exists()
    d = res.dispersion
    assert d is not None and d.frequency_hz[0, 0] == 0.0  # Γ: the acoustic branches start at zero


def test_the_beam_cell_cut_from_a_lattice_is_in_equilibrium_and_its_supercell_folds_its_bands():
    """The beam's cells alternate in orientation, so its lattice is face-centred cubic of primitive vectors
    (0, 1, 1)a, (1, 0, 1)a, (1, 1, 0)a; the cubic vectors aI are refused (not periods). The 2a cubic supercell holds
    four primitive cells: its Γ spectrum is the primitive cell's at the four wave vectors that fold onto Γ."""
    from tensfem.builders.beam3d import beam3d

    bm = beam3d(4, 4, 4, prestrain=0.01)
    a = bm.spacing
    with pytest.raises(ValidationError, match="not periods of the lattice"):
        tf.bloch.lattice_cell(bm.structure, np.eye(3) * a)
    prim = tf.bloch.lattice_cell(bm.structure, np.array([[0, 1, 1], [1, 0, 1], [1, 1, 0]]) * a)
    cs = prim.structure
    f = tf.Assembler(cs).internal_force(cs.nodes)
    balance = np.zeros_like(f)
    np.add.at(balance, prim.master, f)  # a node's force with its images' (a Bloch wave at q = 0)
    assert np.abs(balance).max() < 1e-9 * np.abs(f).max()
    sup = tf.bloch.lattice_cell(bm.structure, np.eye(3) * 2 * a)
    assert sup.masters.size == 4 * prim.masters.size
    folded = np.concatenate([dispersion(prim, [np.pi / a * e]).frequency_hz[0] for e in
                             (np.zeros(3), *np.eye(3))])
    np.testing.assert_allclose(np.sort(dispersion(sup, [np.zeros(3)]).frequency_hz[0]), np.sort(folded),
                               rtol=1e-8, atol=1e-6 * folded.max())


def _dispersion_scene(tmp_path, structure, periodicity, extra=""):
    p = tmp_path / "d.toml"
    p.write_text(f'[scene]\nname = "d"\n[structure]\n{structure}\n[analysis]\ntype = "dispersion"\n'
                 f"[periodicity]\n{periodicity}\n{extra}")
    return p


def test_dispersion_scenes_refuse_what_they_cannot_mean(tmp_path):
    inline = 'nodes = [[0.0], [0.02]]\nmembers = [[0, 1]]\nkind = "bar"\naxial_stiffness = 8.0\nnode_mass = [0.05, 0]'
    with pytest.raises(ValidationError, match=r"unit.*needs a builder with a lattice period"):
        tf.run_scene(_dispersion_scene(tmp_path, inline, 'vectors = [[1]]\nunit = "spacing"'))
    with pytest.raises(ValidationError, match=r"\[dispersion\] q_path.*unknown entry 'Q'"):
        tf.load_scene(_dispersion_scene(tmp_path, inline, "vectors = [[0.02]]", '[dispersion]\nq_path = ["G", "Q"]'))
    with pytest.raises(ValidationError, match=r"'K' is not a named point of an orthogonal lattice; use G, X"):
        tf.run_scene(_dispersion_scene(tmp_path, inline, "vectors = [[0.02]]", '[dispersion]\nq_path = ["G", "K"]'))
    with pytest.raises(ValidationError, match=r"\[periodicity\] vectors"):
        tf.load_scene(_dispersion_scene(tmp_path, inline, "vectors = 0.02"))
    res = tf.run_scene(_dispersion_scene(tmp_path, inline, "vectors = [[0.02]]"))
    k, m, a = 8.0 * 1 / 0.02, 0.05, 0.02  # EA/L
    assert res.summary["long_wave_speeds_m_s"] == pytest.approx([a * np.sqrt(k / m)], rel=1e-6)


def test_the_prism_chain_cut_off_is_twice_root_kt_over_m_from_the_law_slope():
    from tensfem.studies.bands import chain_cutoff

    bloch, exact = chain_cutoff([0.002, 0.01, 0.1])
    np.testing.assert_allclose(bloch, exact, rtol=1e-6)
    assert np.all(np.diff(bloch) > 0)  # the prism law stiffens


def test_the_strip_supercell_folds_the_cell_bands_onto_its_gamma_point():
    """The strip's bands are dispersive (the beam's are flat, which makes its folding check weak): its 2a × 2a
    supercell, cut from the same lattice, has at Γ exactly the cell's frequencies at Γ, X, Y and M."""
    from tensfem.builders.strip2d import strip2d

    st = strip2d(5, 5)
    a = st.spacing
    prim = tf.bloch.lattice_cell(st.structure, np.eye(2) * a)
    sup = tf.bloch.lattice_cell(st.structure, np.eye(2) * 2 * a)
    qs = [np.zeros(2), [np.pi / a, 0.0], [0.0, np.pi / a], [np.pi / a, np.pi / a]]
    folded = np.sort(np.concatenate([dispersion(prim, [q]).frequency_hz[0] for q in qs]))
    assert np.ptp(folded[:8]) > 100  # the low bands do move with q
    np.testing.assert_allclose(np.sort(dispersion(sup, [np.zeros(2)]).frequency_hz[0]), folded, rtol=1e-8,
                               atol=1e-6 * folded.max())


# ---------------------------------------------------------------------------- cells under a macroscopic strain
def test_a_stretched_chain_cell_carries_its_tension_and_its_string_band():
    """One mass and one bar per cell, stretched by e as a periodic cell: spacing a = a0 (1 + e), tension T = EA e;
    the longitudinal band 2√(k/m)|sin(qa/2)| with k = EA/a0, the transverse one 2√(T/(m a))|sin(qa/2)|."""
    a0, ea, m, e = 0.1, 1000.0, 0.2, 0.02
    s = tf.Structure([[0.0, 0.0], [a0, 0.0]], [[0, 1]], "bar", axial_stiffness=ea, rest_length=a0,
                     node_mass=[m, 0.0])
    sc = strained(cell(s, [[a0, 0.0]]), e)
    a, tension = a0 * (1 + e), ea * e
    assert sc.cell.vectors == pytest.approx(np.array([[a, 0.0]]), rel=1e-15)
    assert tf.Assembler(sc.cell.structure).member_state(sc.cell.structure.nodes).force[0] == pytest.approx(tension)
    q, _ = q_path(sc.cell, ["G", "X"], 21)
    d = dispersion(sc.cell, q)
    sine = np.abs(np.sin(q[:, 0] * a / 2)) / (2 * np.pi)
    np.testing.assert_allclose(d.frequency_hz[:, 0], 2 * np.sqrt(tension / (m * a)) * sine, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(d.frequency_hz[:, 1], 2 * np.sqrt(ea / a0 / m) * sine, rtol=1e-9, atol=1e-9)


def test_an_inner_node_of_a_strained_cell_moves_where_its_springs_balance():
    """Two springs k1, k2 in series per cell, stretched by Δ = a e: both carry T = Δ/(1/k1 + 1/k2), the inner node
    sits T/k1 beyond its rest distance (a non-affine move: the affine guess puts it at (1 + e) a/2); the equal
    masses then have the gap between √(2 k1/m) and √(2 k2/m) at X."""
    k1, k2, m, a, e = 1000.0, 3000.0, 0.2, 0.1, 0.02
    s = tf.Structure([[0.0], [a / 2], [a]], [[0, 1], [1, 2]], "bar", axial_stiffness=[k1 * a / 2, k2 * a / 2],
                     rest_length=a / 2, node_mass=[m, m, 0.0])
    sc = strained(cell(s, [[a]]), [[e]])
    T = a * e / (1 / k1 + 1 / k2)
    Y = sc.cell.structure.nodes
    assert Y[1, 0] - Y[0, 0] == pytest.approx(a / 2 + T / k1, rel=1e-13)
    assert Y[2, 0] - Y[0, 0] == pytest.approx(a * (1 + e), rel=1e-14)  # the image, one strained period on
    np.testing.assert_allclose(tf.Assembler(sc.cell.structure).member_state(Y).force, [T, T], rtol=1e-12)
    assert sc.n_newton == 1  # linear springs: one Newton step
    gaps = dispersion(sc.cell, q_path(sc.cell, ["G", "X"], 41)[0]).band_gaps()
    np.testing.assert_allclose(gaps, [np.sqrt([2 * k1 / m, 2 * k2 / m]) / (2 * np.pi)], rtol=1e-10)


def test_the_prism_chain_compressed_as_a_cell_has_the_band_of_the_precompressed_chain(tmp_path):
    """The scene cuts a cell from a chain built at rest and compresses it by 1 % as a periodic cell; the band's top
    at X is 2√(k_t/m) with k_t the law's own slope at ε0 = 0.01 (a central difference of its force), as for the
    chain built precompressed (tensfem.studies.bands)."""
    from tensfem.scene.compose import compose
    from tensfem.studies.bands import chain_cell as precompressed

    path = SCENES + "/chain_cell_precompressed.toml"
    res = tf.run_scene(path, out=tmp_path / "c", plots_enabled=False)
    law = compose(tf.load_scene(path)).laws["prism"]
    cut, m, kt = precompressed(law, 0.01)
    top = res.dispersion.frequency_hz[-1, 0]
    assert top == pytest.approx(2 * np.sqrt(kt / m) / (2 * np.pi), rel=1e-6)
    s = res.summary
    assert s["cell_residual_N"] <= 1e-12 * abs(s["member_force_N"]["min"]) and s["member_force_N"]["min"] < 0
    assert s["lattice_vectors_m"][0][0] == pytest.approx(cut.vectors[0, 0], rel=1e-14)


def test_a_strain_that_cannot_hold_is_refused(tmp_path):
    s = tf.Structure([[0.0, 0.0], [0.1, 0.0]], [[0, 1]], "bar", axial_stiffness=1.0, node_mass=[1.0, 0.0])
    c = cell(s, [[0.1, 0.0]])
    with pytest.raises(ValidationError, match=r"dispersion\.strain.*2 × 2"):
        strained(c, [[0.1, 0.0, 0.0]])
    with pytest.raises(ValidationError, match=r"orientation"):
        strained(c, [[-1.5, 0.0], [0.0, 0.0]])
    with pytest.raises(ValidationError, match=r"above −1"):
        strained(c, -1.5)
    inline = 'nodes = [[0.0], [0.02]]\nmembers = [[0, 1]]\nkind = "bar"\naxial_stiffness = 8.0\nnode_mass = [0.05, 0]'
    with pytest.raises(ValidationError, match=r"\[dispersion\] strain: expected a number or a finite 1 × 1"):
        tf.run_scene(_dispersion_scene(tmp_path, inline, "vectors = [[0.02]]", "[dispersion]\nstrain = [1, 2]"))


def test_the_strip_cell_stretched_balances_its_nodes_and_unstretched_stays_as_it_is():
    from tensfem.studies.bands import strip_cell

    c = strip_cell()
    same = strained(c, 0.0)
    assert same.n_newton == 0  # in equilibrium already; its images placed again from their nodes, to round-off
    np.testing.assert_allclose(same.cell.structure.nodes, c.structure.nodes, rtol=0, atol=1e-16)
    sc = strained(c, [[0.01, 0.0], [0.0, 0.0]])  # stretched along x only: the cables tighten, the bars shorten
    s = sc.cell.structure
    t = tf.Assembler(s).member_state(s.nodes).force
    k_max = float(s.law_set.max_tangent(s.rest_length, s.stiffness).max())
    floor = 16 * np.finfo(float).eps * np.abs(s.nodes).max() * k_max  # the residual's round-off (stiff bars)
    assert sc.residual <= floor < 1e-7 * np.abs(t).max()
    assert sc.n_newton >= 2  # nonlinear: the cell's shape changes
    t0 = tf.Assembler(c.structure).member_state(c.structure.nodes).force
    assert t[s.is_cable].sum() > t0[c.structure.is_cable].sum()
    np.testing.assert_allclose(sc.cell.vectors, c.vectors * [1.01, 1.0], rtol=1e-15)


# ---------------------------------------------------------------------------- named points of other lattices
def _spring_cell(A, bonds, k=100.0, m=0.1):
    """One node of mass m and a spring k to each bond's image node (the bonds: lattice vectors)."""
    L = np.linalg.norm(np.asarray(bonds), axis=1)
    return tf.Structure(np.vstack([np.zeros(A.shape[1]), *bonds]), [[0, i + 1] for i in range(len(bonds))], "bar",
                        axial_stiffness=k * L, rest_length=L, node_mass=[m] + [0.0] * len(bonds))


def _closed_form(q, bonds, k=100.0, m=0.1):
    """The frequencies [Hz] of a one-node lattice of springs k: D(q) = (k/m) Σ_bonds 2(1 − cos q·r) e eᵀ."""
    D = sum(k / m * 2 * (1 - np.cos(q @ r)) * np.outer(r, r) / (r @ r) for r in bonds)
    return np.sqrt(np.abs(np.linalg.eigvalsh(D))) / (2 * np.pi)


@pytest.mark.parametrize(("kind", "A", "bonds", "points"), [
    ("hexagonal", np.array([[1.0, 0.0], [0.5, 3 ** 0.5 / 2]]) * 0.02, lambda A: [A[0], A[1], A[1] - A[0]],
     {"M": 2 * np.pi / 0.02 * np.array([0.0, 1 / 3 ** 0.5]), "K": 4 * np.pi / (3 * 0.02) * np.array([1.0, 0.0])}),
    ("fcc", np.array([[0, 1, 1], [1, 0, 1], [1, 1, 0]]) * 0.015,
     lambda A: [A[0], A[1], A[2], A[0] - A[1], A[1] - A[2], A[2] - A[0]],
     {n: np.pi / 0.015 * np.array(v) for n, v in (("X", (0, 1, 0)), ("L", (.5, .5, .5)), ("W", (.5, 1, 0)),
                                                  ("K", (.75, .75, 0)), ("U", (.25, 1, .25)))}),
    ("bcc", np.array([[-1, 1, 1], [1, -1, 1], [1, 1, -1]]) * 0.015,
     lambda A: [A[0], A[1], A[2], A[0] + A[1] + A[2], A[0] + A[1], A[1] + A[2], A[0] + A[2]],
     {n: np.pi / 0.015 * np.array(v) for n, v in (("H", (0, 0, 1)), ("N", (0, .5, .5)), ("P", (.25, .25, .25)))}),
])
def test_named_points_of_hexagonal_and_cubic_lattices_are_their_zone_corners(kind, A, bonds, points):
    """Each named point lies where the textbook puts it (|q| and the spectrum there: a lattice of springs with the
    full symmetry of its lattice has one spectrum at all equivalent points), for the standard basis and for a
    recombined one (the same lattice given by other vectors)."""
    from tensfem.bloch import lattice_kind

    b = bonds(A)
    for vectors in (A, np.array([A[0], A[0] + A[1], *A[2:]])):
        c = cell(_spring_cell(A, b), vectors)
        assert lattice_kind(c)[0] == kind
        for name, q_exact in points.items():
            q, _ = q_path(c, ["G", name], 2)
            assert np.linalg.norm(q[-1]) == pytest.approx(np.linalg.norm(q_exact), rel=1e-12)
            np.testing.assert_allclose(np.sort(dispersion(c, q[-1:]).frequency_hz[0]),
                                       np.sort(_closed_form(q_exact, b)), rtol=1e-9)


def test_the_beam_cell_is_face_centred_cubic_and_its_named_points_are_the_studys():
    from tensfem.studies.bands import beam_cell, beam_path

    c = beam_cell()
    explicit, _ = beam_path(c, 4)  # X = (π/a)(1, 0, 0), L = (π/2a)(1, 1, 1), typed in the study
    named, labels = q_path(c, ["X", "G", "L"], 4)
    assert [n for _, n in labels] == ["X", "G", "L"]
    d1, d2 = dispersion(c, explicit[[0, -1]]), dispersion(c, named[[0, -1]])
    np.testing.assert_allclose(d2.frequency_hz, d1.frequency_hz, rtol=1e-9, atol=1e-9 * d1.frequency_hz.max())


def test_named_points_are_refused_where_the_lattice_has_none():
    A = np.array([[1.0, 0.0], [0.5, 3 ** 0.5 / 2]]) * 0.02
    hexagonal = cell(_spring_cell(A, [A[0], A[1]]), A)
    with pytest.raises(ValidationError, match=r"'X' is not a named point of the hexagonal lattice; use G, M, K"):
        q_path(hexagonal, ["G", "X"])
    B = np.array([[1.0, 0.0], [0.3, 0.7]]) * 0.02  # oblique
    with pytest.raises(ValidationError, match=r"neither orthogonal nor hexagonal.*\[dispersion\] points"):
        q_path(cell(_spring_cell(B, [B[0], B[1]]), B), ["G", "X"])


def test_a_weak_impact_sends_a_linear_wave_and_a_strong_one_a_supersonic_wave_above_the_band():
    """The struck chain's leading wave against its cell's band (docs/bands.md): at 1 mm/s it travels at the sound
    speed a√(k_t/m) of the band, its power inside the band; at 1 m/s it is supersonic, most of its power above the
    band's top 2√(k_t/m)."""
    from tensfem.studies.bands import chain_wave_spectra

    (weak, strong), cutoff, c0 = chain_wave_spectra([0.001, 1.0], n_discs=250, probes=(20, 30, 40))
    assert weak.speed == pytest.approx(c0, rel=0.02) and weak.above_cutoff < 0.01
    assert strong.speed > 3 * c0 and strong.above_cutoff > 0.5 and strong.median_hz > cutoff
    assert strong.duration < weak.duration / 5


def test_long_wave_speeds_resolve_a_branch_far_below_the_stiff_ones():
    """A taut string of masses whose cable is a million times stiffer axially than its tension makes it sideways:
    the transverse long-wave speed √(T a/m) sits a thousand times below the longitudinal √(EA a/m), both to
    10⁻⁶ (the probe is extrapolated to q → 0); a free mechanism's flat branch gives 0."""
    tension, ea, m, a = 1e-3, 1e3, 0.05, 0.02
    s = tf.Structure([[0.0, 0.0], [a, 0.0]], [[0, 1]], "cable", axial_stiffness=ea,
                     rest_length=a * ea / (ea + tension), node_mass=[m, 0.0])
    speeds = np.sort(long_wave_speeds(cell(s, [[a, 0.0]]), [1.0, 0.0]))
    np.testing.assert_allclose(speeds, [np.sqrt(tension * a / m), np.sqrt(ea * a / m)], rtol=1e-6)
    slack = s.replace(rest_length=np.array([a]))  # no tension: nothing holds the transverse motion
    assert np.sort(long_wave_speeds(cell(slack, [[a, 0.0]]), [1.0, 0.0]))[0] == 0.0


def test_the_beam_cell_scene_walks_the_fcc_zone_by_its_named_points():
    """scenes/beam_cell_dispersion.toml: the path X–Γ–L–W–K of the face-centred cubic zone (cube side 2a), with
    |X| = π/a, |L| = (π/2a)√3, |W| = (π/a)√(5/4), |K| = (π/a)(3/4)√2 at their labels."""
    res = tf.run_scene(SCENES + "/beam_cell_dispersion.toml", out=None)
    a = float(np.abs(np.asarray(res.summary["lattice_vectors_m"])).max())
    assert [n for _, n in res.summary["labels"]] == ["X", "G", "L", "W", "K"]
    d = res.dispersion
    expected = {"X": np.pi / a, "G": 0.0, "L": np.pi / (2 * a) * np.sqrt(3), "W": np.pi / a * np.sqrt(1.25),
                "K": np.pi / a * 0.75 * np.sqrt(2)}
    for i, name in d.labels:
        assert np.linalg.norm(d.q[i]) == pytest.approx(expected[name], rel=1e-12, abs=1e-9), name

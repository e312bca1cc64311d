"""Modal analysis (tensfem.modal, the ``modal`` scene kind; docs/physics.md §11) against closed forms, invariants,
the self-stress analysis and an explicit run: references from first principles, not typed numbers."""

import json

import meshio
import numpy as np
import pytest

import tensfem as tf
from tensfem.builders.beam3d import beam3d
from tensfem.builders.prism import prism
from tensfem.builders.strip2d import strip2d
from tensfem.builders.two_string import two_string
from tensfem.builders.von_mises import von_mises
from tensfem.errors import ValidationError
from tensfem.linalg import have_cholmod, have_pardiso
from tensfem.modal import mass_matrix, modes
from tensfem.selfstress import analyze_equilibrium

SCENES = tf.__path__[0] + "/scenes"


def taut_string(n=20, a=0.1, tension=50.0, m=0.2, ea=1e4):
    """n masses m at spacing a on a cable under tension T between two fixed ends, in the plane."""
    x = np.column_stack([np.arange(n + 2) * a, np.zeros(n + 2)])
    c = np.column_stack([np.arange(n + 1), np.arange(1, n + 2)])
    rest = a * ea / (ea + tension)  # T = EA (a − l̄)/l̄
    fixed = np.zeros((n + 2, 2), bool)
    fixed[[0, -1]] = True
    s = tf.Structure(x, c, "cable", axial_stiffness=ea, rest_length=rest, node_mass=m, fixed=fixed)
    j = np.arange(1, n + 1)
    sin = np.sin(j * np.pi / (2 * (n + 1)))
    transverse = 2 * np.sqrt(tension / (m * a)) * sin  # through the geometric stiffness T/a alone
    longitudinal = 2 * np.sqrt(ea / rest / m) * sin  # through the material stiffness EA/l̄
    return s, np.sort(np.concatenate([transverse, longitudinal])), transverse


def test_taut_string_every_mode_matches_the_closed_form():
    s, omega, transverse = taut_string()
    md = modes(s, n_modes=None)
    assert md.method == "dense" and md.n_zero == 0 and md.residual < 1e-10
    np.testing.assert_allclose(md.omega, omega, rtol=1e-10)
    # the transverse modes exist only through the geometric stiffness: without it they are zero modes
    bare = modes(s, n_modes=None, geometric=False)
    assert bare.n_zero == transverse.size and bare.n_rigid == 0


@pytest.mark.parametrize("method", ["superlu", *(["cholmod"] if have_cholmod() else []),
                                    *(["pardiso"] if have_pardiso() else [])])
def test_shift_invert_lanczos_finds_the_lowest_and_the_nearest_modes(method):
    s, omega, _ = taut_string()
    low = modes(s, n_modes=6, method=method)
    assert low.method.startswith("eigsh/")
    np.testing.assert_allclose(low.omega, omega[:6], rtol=1e-9)
    target = omega[10] / (2 * np.pi)
    near = modes(s, n_modes=3, shift=target, method=method)
    want = np.sort(omega[np.argsort(np.abs(omega**2 - omega[10] ** 2))[:3]])
    np.testing.assert_allclose(near.omega, want, rtol=1e-9)


@pytest.mark.parametrize("mass, factor", [("lumped", 4.0), ("consistent", 12.0)])
def test_a_free_rod_carrying_its_own_mass(mass, factor):
    """One bar of stiffness k and mass m, free in the plane: three rigid motions and the axial mode, ω² = 4k/m
    lumped (m/2 at each end), 12k/m consistent (m/6 [[2, 1], [1, 2]])."""
    k, m = 300.0, 0.5
    s = tf.Structure([[0.0, 0.0], [0.3, 0.1]], [[0, 1]], "bar", stiffness=k)
    md = modes(s, n_modes=None, mass=mass, member_mass=m)
    assert md.kinds == ("rigid", "rigid", "rigid", "elastic")
    np.testing.assert_allclose(md.omega[3] ** 2, factor * k / m, rtol=1e-12)
    np.testing.assert_allclose(md.total_mass, [m, m], rtol=1e-12)


def test_modes_are_mass_orthonormal_and_their_effective_masses_sum_to_the_moving_mass():
    s = prism(prestrain=1e-3).structure
    for mass in ("lumped", "consistent"):
        md = modes(s, n_modes=None, mass=mass, member_mass=np.where(s.is_bar, 0.0, 1e-6))
        phi = md.shapes.reshape(md.n_free, -1).T
        M = mass_matrix(s, np.where(s.is_bar, 0.0, 1e-6), mass).toarray()
        np.testing.assert_allclose(phi.T @ M @ phi, np.eye(md.n_free), atol=1e-10)
        np.testing.assert_allclose(md.effective_mass.sum(axis=0), md.total_mass, rtol=1e-10)
        assert np.all(md.shapes[:, s.fixed] == 0)


def _builders():
    yield "prism", prism(prestrain=1e-3).structure
    yield "two_string", two_string(prestrain=0.01).structure
    yield "von_mises", von_mises().structure
    yield "strip2d", strip2d(2, 3, prestrain=0.01).structure
    yield "beam3d", beam3d(1, 1, 2, prestrain=0.01).structure


@pytest.mark.parametrize("name, s", list(_builders()), ids=[n for n, _ in _builders()])
@pytest.mark.parametrize("supported", [True, False], ids=["supported", "free"])
def test_zero_modes_are_the_rigid_motions_and_mechanisms_of_the_self_stress_analysis(name, s, supported):
    """Without the geometric stiffness K_t = A diag(k) Aᵀ: its zero modes are exactly the null space of the
    equilibrium matrix's transpose, which the SVD splits into rigid motions and mechanisms. With the prestress,
    some mechanisms are stabilised (never more zero modes than that), and the rigid ones stay where the state is
    in equilibrium (a prestressed two-string without its supports is not: its rotation is then no zero mode)."""
    s = s.replace(node_mass=np.maximum(s.node_mass, 1e-3))
    if not supported:
        s = s.replace(fixed=np.zeros_like(s.fixed))
    an = analyze_equilibrium(s)
    bare = modes(s, n_modes=None, geometric=False)
    assert (bare.n_rigid, bare.n_zero - bare.n_rigid) == (an.n_rigid, an.n_mechanisms)
    full = modes(s, n_modes=None)
    assert full.n_zero <= an.n_rigid + an.n_mechanisms
    assert full.n_rigid == an.n_rigid or (name, supported) == ("two_string", False)


def test_the_prestress_stabilises_the_prism_mechanism_at_a_frequency_growing_as_its_square_root():
    f = []
    for e in (1e-4, 4e-4):
        s = prism(prestrain=e).structure
        s = s.replace(fixed=np.zeros_like(s.fixed))
        md = modes(s, n_modes=None)
        assert md.n_zero == md.n_rigid == 6 and md.kinds[6] == "elastic"
        f.append(md.frequency_hz[6])
    assert f[1] / f[0] == pytest.approx(2.0, rel=2e-3)  # K_g ∝ prestress, ω ∝ √prestress (to first order)


def test_an_explicit_run_oscillates_at_the_modal_frequencies():
    """A small-amplitude explicit run (an independent integration of the nonlinear equations) started along two
    modes: the displacement spectrum peaks at their frequencies to within the FFT's resolution."""
    s, _, _ = taut_string(n=5, a=0.1, tension=50.0, m=0.2, ea=5e2)
    md = modes(s, n_modes=None)
    j1, j2 = 0, 2  # the two lowest transverse modes of one symmetry each
    v0 = 1e-4 * (md.shapes[j1] * md.omega[j1] + md.shapes[j2] * md.omega[j2])
    t_end = 60 / md.frequency_hz[j1]
    tr = tf.simulate(tf.TrussModel(s), s.nodes, v0, t_end, integrator="pefrl", safety=0.3,
                     record=tf.Recorder(every=4, fields=("x",)), backend="numpy")
    assert tr.status == 0
    t, y = np.asarray(tr.t), tr.x[:, 2, 1] + tr.x[:, 3, 1]  # two nodes, so that both modes show
    dt = np.diff(t).mean()
    spec = np.abs(np.fft.rfft((y - y.mean()) * np.hanning(y.size)))
    f = np.fft.rfftfreq(y.size, dt)
    df = f[1]
    peaks = [f[i] for i in np.argsort(spec)[::-1] if 0 < i < f.size - 1 and spec[i] >= spec[i - 1]
             and spec[i] >= spec[i + 1]][:2]
    for fm in (md.frequency_hz[j1], md.frequency_hz[j2]):
        assert min(abs(p - fm) for p in peaks) <= df


def test_a_modal_scene_writes_what_the_python_call_computes(tmp_path):
    out = tmp_path / "run"
    res = tf.run_scene(f"{SCENES}/prism_modes.toml", out=out)
    md = modes(res.structure, n_modes=12)
    summary = json.loads((out / "summary.json").read_text())
    np.testing.assert_allclose(summary["frequencies_hz"], md.frequency_hz, rtol=1e-12)
    assert summary["n_zero_modes"] == 0 and summary["self_stress"]["n_stabilised_by_prestress"] == 1
    csv = (out / "modes.csv").read_text().splitlines()
    assert csv[1].split(",")[:5] == ["mode", "frequency_hz", "omega_rad_s", "omega2_rad2_s2", "kind"]
    frame = meshio.read(out / "modes" / "mode_00003.vtu")
    np.testing.assert_allclose(frame.point_data["shape"], md.shapes[3], atol=1e-15)
    assert (out / "modes" / "mode.pvd").read_text().count("<DataSet") == 12
    assert (out / "modes" / "mode_1_animation.pvd").exists() and (out / "spectrum.png").exists()
    quiet = tf.run_scene(f"{SCENES}/prism_modes.toml", out=None)
    assert quiet.out is None and quiet.modes is not None
    np.testing.assert_allclose(quiet.modes.frequency_hz, md.frequency_hz, rtol=1e-12)


def _scene(tmp_path, body):
    p = tmp_path / "s.toml"
    p.write_text('[scene]\nname = "m"\n[structure]\nbuilder = "two_string"\nprestrain = 0.01\n'
                 '[analysis]\ntype = "modal"\n' + body)
    return p


def test_modal_scenes_refuse_loads_and_unknown_keys_in_one_line(tmp_path):
    with pytest.raises(ValidationError, match=r"\[\[load\]\].*own \(prestressed\) state"):
        tf.load_scene(_scene(tmp_path, '[[load]]\nnodes = "apex"\nforce = [0, -1.0]\n'))
    with pytest.raises(ValidationError, match=r"\[modal\]"):
        tf.load_scene(_scene(tmp_path, "[modal]\nn_mode = 3\n"))
    with pytest.raises(ValidationError, match=r"animate.*above \[modal\] n_modes = 2"):
        tf.load_scene(_scene(tmp_path, "[modal]\nn_modes = 2\n[output]\nanimate = [3]\n"))


def test_a_free_dof_without_mass_is_refused_by_name():
    s, _, _ = taut_string(n=3)
    s = s.replace(node_mass=np.array([0.0, 1.0, 0.0, 1.0, 0.0]))
    with pytest.raises(ValidationError, match="node 2 has free degrees of freedom but no mass"):
        modes(s)


# ---------------------------------------------------------------------------- frequencies along a static path
def test_von_mises_frequency_along_its_path_is_the_closed_form_and_vanishes_at_both_limit_points(tmp_path):
    """One free DOF, the apex height y: F(y) = 2 EA (l − L)/L · y/l with l = √(a² + y²), so that
    ω² = F'(y)/m = (2EA/L)(1 − L/l + L y²/l³)/m, with m = 1 kg (half of each 1 kg leg, lumped)."""
    res = tf.run_scene(f"{SCENES}/von_mises_frequencies.toml", out=tmp_path / "vm")
    fp, path = res.frequency_path, res.path
    assert fp is not None and path is not None
    a, h, ea = 1.0, 0.2, 1e4
    L = np.hypot(a, h)
    plain = np.array([not e for e in fp.event])
    y = path.x[fp.point[plain], 2, 1]
    ll = np.hypot(a, y)
    w2 = 2 * ea / L * (1 - L / ll + L * y**2 / ll**3)
    np.testing.assert_allclose(fp.lowest_hz[plain], np.sign(w2) * np.sqrt(np.abs(w2)) / (2 * np.pi), rtol=1e-9)
    crit = [r for r, e in enumerate(fp.event) if e]
    assert [fp.event[r] for r in crit] == ["limit_point", "limit_point"]
    assert all(abs(fp.lowest_hz[r]) < 1e-3 * fp.lowest_hz[0] for r in crit)  # ω² within 1e-6 of zero
    summary = json.loads((tmp_path / "vm" / "summary.json").read_text())
    assert len(summary["frequency_path"]["critical"]) == 2
    header = (tmp_path / "vm" / "frequency_path.csv").read_text().splitlines()[1]
    assert header == "step,event,load_factor,n_zero_modes,f_1_hz"
    assert (tmp_path / "vm" / "frequency_path.png").exists()


def test_star_dome_path_negative_frequencies_count_negative_pivots_and_one_vanishes_at_each_critical_point():
    """Sylvester: with M positive definite, K_ff φ = ω² M φ has as many negative ω² as K_ff has negative pivots,
    which the path tracer counts from its own factorizations; and at each of the 14 located limit points and
    bifurcations some frequency is zero (a double one at the symmetric bifurcations)."""
    from tests.test_user_structures import star_dome

    s = star_dome().replace(node_mass=0.5)
    problem = tf.StaticProblem(s, supports=["base"], loads={"apex": [0.0, 0.0, -1.0]})
    path = tf.trace_path(problem, tf.ArcLength(step=0.002, max_step=0.01), max_steps=400,
                         events=[tf.statics.DisplacementReaches(0, 2, -0.2, terminal=True)])
    fp = tf.modal.path_modes(problem, path, every=1, n_modes=10)
    plain = np.array([not e for e in fp.event])
    negative = np.sum(fp.frequency_hz[plain] < 0, axis=1)
    np.testing.assert_array_equal(negative, path.negative_pivots[fp.point[plain]])
    crit = np.flatnonzero(~plain)
    assert crit.size == 14 and negative.max() >= 3
    f0 = fp.lowest_hz[0]
    assert all(abs(fp.nearest_zero_hz[r]) < 1e-3 * f0 for r in crit)  # ω² within 1e-6 of the first point's


def test_static_scenes_take_a_modal_table_only_along_the_path(tmp_path):
    base = ('[scene]\nname = "v"\n[structure]\nbuilder = "von_mises"\n[analysis]\ntype = "static"\n'
            '[[load]]\nnodes = "apex"\nforce = [0, -1.0]\n[controller]\ntype = "arc_length"\nstep = 0.01\n')
    p = tmp_path / "v.toml"
    p.write_text(base + "[modal]\nn_modes = 3\n")
    with pytest.raises(ValidationError, match=r"along_path.*needs along_path = true"):
        tf.load_scene(p)
    with pytest.raises(ValidationError, match=r"along_path.*belongs to static scenes"):
        tf.load_scene(_scene(tmp_path, "[modal]\nalong_path = true\n"))


def test_a_small_amplitude_explicit_run_rings_at_the_modal_frequencies():
    """The prestressed prism started in a mix of its three lowest elastic modes at 10 nm: the FFT of a top node's
    motion over 40 periods of the lowest peaks at the three modal frequencies, each within one bin of the FFT."""
    from tensfem.dynamics import Recorder, TrussModel, simulate

    s = tf.builders.prism(3, prestrain=1e-3).structure
    md = tf.modes(s, n_modes=None)
    elastic = [j for j, k in enumerate(md.kinds) if k == "elastic"][:3]
    x0 = s.nodes.copy()
    for j, amp in zip(elastic, (1.0, 0.7, 0.5), strict=True):
        x0 += amp * 1e-8 * md.shapes[j] / np.abs(md.shapes[j]).max()
    tr = simulate(TrussModel(s), x0, None, 40 / md.frequency_hz[elastic[0]], record=Recorder(every=4, fields=("x",)))
    u = tr.recorded("x")[:, 3, :] - s.nodes[3]
    spectrum = np.abs(np.fft.rfft(u - u.mean(axis=0), axis=0)).sum(axis=1)
    freqs = np.fft.rfftfreq(u.shape[0], tr.t[1] - tr.t[0])
    peaks = [i for i in range(1, spectrum.size - 1) if spectrum[i] > spectrum[i - 1] and spectrum[i] >= spectrum[i + 1]]
    top = sorted(sorted(peaks, key=lambda i: -spectrum[i])[:3])
    assert np.abs(freqs[top] - md.frequency_hz[elastic]).max() < freqs[1]  # within the FFT's resolution

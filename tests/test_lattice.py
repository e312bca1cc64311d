import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import tensfem as tf
from tensfem.analysis.ccw import ccw_statistics, energy_correlation, member_energies, track_ccw
from tensfem.builders.strip2d import strip2d
from tensfem.cli import main
from tensfem.formats.files import read_csv
from tensfem.formats.vtu import PvdSeries, read_frame

from .scenes_helper import SMALL_STRIP, edited_scene

ROOT = Path(__file__).resolve().parents[1]


def test_strip_topology_and_self_stress():
    st = strip2d(3, 8)
    s = st.structure
    mm = 1e-3
    assert np.allclose(s.nodes[:4] / mm, [[4.4721, 13.4164], [-13.4164, 4.4721], [-4.4721, -13.4164],
                                          [13.4164, -4.4721]], atol=1e-4)
    assert st.spacing == pytest.approx(10 * math.sqrt(5) * mm)
    L = s.lengths()
    assert np.allclose(np.unique(np.round(L / mm, 6)), [10, 20, math.sqrt(800)])
    # every interior contact: a corner at the midpoint of the neighbour's side, the shared 10 mm segment twice
    key = np.sort(s.members, axis=1)
    _, counts = np.unique(key, axis=0, return_counts=True)
    assert counts.max() == 2 and (counts == 2).sum() > 0
    # each pair of neighbours (3 × 7 along x, 2 × 8 along y) shares one 10 mm segment, kept once per cell
    assert (counts == 2).sum() == 3 * 7 + 2 * 8
    f = tf.Assembler(s).internal_force(s.nodes)
    t = tf.Assembler(s).member_state(s.nodes).force
    # the superposed X-module self-stress is exact; what remains is round-off of l − l̄ in the stiff bars
    assert np.abs(f).max() < 1e-6 * np.abs(t).max()
    assert np.allclose(t[s.is_cable], 0.5e9 * math.pi * 0.25e-3**2 / 4 * 1e-5, rtol=1e-6)
    assert s.node_mass[0] == pytest.approx(0.8925e-3, rel=1e-3)


def test_one_overlap_cable_keeps_an_exact_self_stress():
    two, one = strip2d(3, 8).structure, strip2d(3, 8, overlap_cables=1).structure
    assert one.n_members == two.n_members - (3 * 7 + 2 * 8)  # one cable less per shared segment
    _, counts = np.unique(np.sort(one.members, axis=1), axis=0, return_counts=True)
    assert counts.max() == 1
    st = tf.Assembler(one).member_state(one.nodes)
    assert np.abs(tf.Assembler(one).internal_force(one.nodes)).max() < 1e-6 * np.abs(st.force).max()
    t = 0.5e9 * math.pi * 0.25e-3**2 / 4 * 1e-5
    assert np.allclose(np.unique(np.round(st.force[one.is_cable] / t, 6)), [1, 2])  # shared ones carry both


def test_mirror_handedness():
    a, b = strip2d(1, 3), strip2d(1, 3, handedness=-1)
    assert np.allclose(np.sort(a.structure.lengths()), np.sort(b.structure.lengths()))
    assert not np.allclose(a.structure.nodes, b.structure.nodes)


def test_member_energies_sum_to_total():
    st = strip2d(2, 4)
    s = st.structure
    rng = np.random.default_rng(0)
    x = s.nodes + rng.normal(size=s.nodes.shape) * 1e-4
    v = rng.normal(size=s.nodes.shape)
    el = tf.Assembler(s).member_energy(x)
    ke = 0.5 * s.node_mass * np.sum(v * v, axis=1)
    me = member_energies(el, ke, s.members, s.is_bar)
    assert me.sum() == pytest.approx(el.sum() + ke.sum(), rel=1e-12)


def test_vtu_round_trip_and_pvd_valid_after_each_frame(tmp_path):
    rng = np.random.default_rng(1)
    st = strip2d(1, 3)
    s = st.structure
    series = PvdSeries(tmp_path, "frames")
    for k in range(3):
        x = s.nodes + rng.normal(size=s.nodes.shape) * 1e-4
        pd = {"velocity": rng.normal(size=s.nodes.shape), "kinetic_energy": rng.random(s.n_nodes)}
        cd = {"axial_force": rng.normal(size=s.n_members), "kind": s.kind.astype(np.int32)}
        series.add(0.01 * k, x, s.members, pd, cd)
        root = ET.parse(series.index).getroot()  # valid XML after every frame
        files = [d.get("file") for d in root.iter("DataSet")]
        assert len(files) == k + 1 and all((tmp_path / f).exists() for f in files)
        m = read_frame(tmp_path / files[-1])
        assert np.allclose(m.points[:, :2], x) and np.all(m.points[:, 2] == 0)
        assert np.array_equal(m.cells[0].data, s.members)
        assert np.allclose(m.point_data["velocity"][:, :2], pd["velocity"])
        assert np.allclose(m.point_data["kinetic_energy"], pd["kinetic_energy"])
        assert np.allclose(m.cell_data["axial_force"][0], cd["axial_force"])
        assert np.array_equal(m.cell_data["kind"][0], cd["kind"])
    assert not list(tmp_path.glob(".*.tmp"))


def test_tracker_recovers_a_synthetic_packet():
    pos = np.repeat(np.arange(60.0), 4)
    t = np.linspace(0, 1, 201)
    speed = 40.0  # lattice units per second
    frac = np.zeros((t.size, pos.size))
    for i, ti in enumerate(t):
        c = 3 + speed * ti
        pkt = np.exp(-0.5 * ((pos - c) / 0.8) ** 2)
        thermal = np.exp(-0.5 * (pos / 1.5) ** 2)
        frac[i] = 0.3 * pkt / pkt.sum() + 0.7 * thermal / thermal.sum()
    tr = track_ccw(t, frac, pos)
    late = t > 0.3
    assert np.allclose(tr.centre[late], 3 + speed * t[late], atol=0.05)
    assert np.allclose(tr.energy_fraction[late], 0.3, atol=0.01)
    stats = ccw_statistics(tr, 0.02, 18, 43.5)
    assert stats.V_mean == pytest.approx(speed * 0.02, rel=1e-3) and stats.V_std < 0.01 * speed * 0.02


def test_window_centrings_and_statistics_definitions_on_a_skewed_packet():
    """A packet with a sharp front and a long tail: the peak, front and centroid windows sit where their
    definitions say, all move at the packet's speed, and the t_a / t_b / V-sampling options do what they say."""
    pos = np.repeat(np.arange(60.0), 4)
    t = np.linspace(0, 1, 401)
    speed = 40.0
    frac = np.zeros((t.size, pos.size))
    for i, ti in enumerate(t):
        d = pos - np.floor(3.3 + speed * ti)  # the packet's peak column
        pkt = np.where(d <= 0, np.exp(d / 1.5), 0.0) * (d > -8)  # peak, then a tail behind it
        frac[i] = 0.3 * pkt / pkt.sum() + 0.7 * np.exp(-0.5 * (pos / 1.5) ** 2) / np.exp(-0.5 * (pos / 1.5) ** 2).sum()
    late = t > 0.3
    peak = np.floor(3.3 + speed * t[late])
    by = {c: track_ccw(t, frac, pos, centring=c) for c in ("centroid", "peak", "front")}
    assert np.array_equal(by["peak"].centre[late], peak)
    assert np.array_equal(by["front"].centre[late], peak - 2.0)  # the window [peak − 4.5, peak + 0.5]
    assert np.all(by["centroid"].centre[late] < peak) and np.all(by["centroid"].centre[late] > peak - 2.5)
    assert np.all(by["front"].energy_fraction[late] > by["peak"].energy_fraction[late])  # nothing ahead of it
    with pytest.raises(tf.ValidationError, match="centring"):
        track_ccw(t, frac, pos, centring="middle")
    tr = by["peak"]
    plain = ccw_statistics(tr, 0.02, 18, 43.5)
    early = ccw_statistics(tr, 0.02, 18, 43.5, entry="centre", exit="centre")
    assert early.t_a < plain.t_a and early.t_b > plain.t_b
    assert ccw_statistics(tr, 0.02, 18, 43.5, exit="farthest").t_b > early.t_b  # no base reached: the end
    for how in ("passage", "crossings"):
        st = ccw_statistics(tr, 0.02, 18, 43.5, speed_samples=how)
        assert st.V_mean == pytest.approx(speed * 0.02, rel=0.02), how
    assert ccw_statistics(tr, 0.02, 18, 43.5, speed_samples="crossings").V_std < 1e-6  # one column every 1/40 s
    frames = ccw_statistics(tr, 0.02, 18, 43.5, speed_samples="frames")  # a centre that steps column by column:
    assert frames.V_std > 0.5 * speed * 0.02  # frame differences measure the steps, not the wave
    with pytest.raises(tf.ValidationError, match="speed_samples"):
        ccw_statistics(tr, 0.02, 18, 43.5, speed_samples="fft")


def test_follower_passes_through_a_symmetric_collision():
    """Two equal packets meet head-on: while they share the window the centroid stalls between them, so the
    follower must carry on at the wave's speed and come out on the far side with its own packet."""
    from tensfem.analysis.ccw import follow_ccw

    pos = np.repeat(np.arange(60.0), 4)
    t = np.linspace(0, 1, 801)
    frac = np.zeros((t.size, pos.size))
    for i, ti in enumerate(t):
        for c0, v in ((10.0, 40.0), (50.0, -40.0)):
            pkt = np.exp(-0.5 * ((pos - c0 - v * ti) / 0.8) ** 2)
            frac[i] += 0.35 * pkt / pkt.sum()
        frac[i] += 0.3 / pos.size
    tr = follow_ccw(t, frac, pos, 10.0, 40.0, 0.0)
    late = t > 0.8  # the packets met at t = 0.5 and are 24 columns apart
    assert np.allclose(tr.centre[late], 10 + 40 * t[late], atol=0.3)
    assert np.allclose(tr.energy_fraction[late], tr.energy_fraction[t < 0.3].mean(), atol=0.005)  # as it went in


def test_energy_correlation():
    t = np.linspace(0, 1, 11)
    E = np.ones((11, 5))
    E[0] = [5, 0, 0, 0, 0]  # all energy at one node, then spread out evenly
    tt, C = energy_correlation(t, E, 0.0)
    assert C[0] == pytest.approx(1.0) and np.all(np.diff(C) < 0)
    tt2, C2 = energy_correlation(t, np.tile([[5.0, 0, 0, 0, 0]], (11, 1)), 0.0)
    assert np.allclose(C2, 1.0)  # localised energy stays correlated


def test_render_png_offscreen(tmp_path):
    pytest.importorskip("pyvista")
    from tensfem.reports.render import render_members

    st = strip2d(2, 3)
    p = render_members(st.structure.nodes, st.structure.members, tmp_path / "r.png",
                       scalars=np.arange(st.structure.n_members, dtype=float))
    data = p.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


def test_small_strip_scene_end_to_end(tmp_path):
    scene = edited_scene(tmp_path, "strip3x50_v5", {
        "cols = 50": "cols = 12", "part2_start = 18 ": "part2_start = 4 ", "t_end = 0.35": "t_end = 0.02",
        "vtu_every = 2000": "vtu_every = 500",
        "snapshots = [0.02, 0.073, 0.15, 0.22, 0.29]": "snapshots = [0.01, 0.02]\nanimation = true"})
    out = tmp_path / "o"
    assert main(["run", str(scene), "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == 0 and s["energy_drift"] < 1e-4 and s["max_cable_strain"] > 0
    root = ET.parse(out / "frames.pvd").getroot()
    assert len(list(root.iter("DataSet"))) >= 2
    m = read_frame(out / "frames_00001.vtu")
    assert set(m.cell_data) == {"kind", "axial_force", "strain", "energy_fraction", "slack"}
    assert (out / "snapshots.png").stat().st_size > 10_000
    assert (out / "ccw_energy_fraction.csv").exists()
    assert (out / "animation.gif").read_bytes()[:6] == b"GIF89a"


def test_sampled_wave_energy_follows_the_tracked_wave(tmp_path):
    """`sample_times`: Ê_ccw of the wave followed from the impacted end, read off its track at those times."""
    scene = edited_scene(tmp_path, "strip3x50_v5", {
        "cols = 50": "cols = 30", "part2_start = 18 ": "part2_start = 10 ", "t_end = 0.35": "t_end = 0.06",
        "vtu = true": "vtu = false", "snapshots = [0.02, 0.073, 0.15, 0.22, 0.29]": "plots = false",
        "sample_times = [0.073, 0.151, 0.210]": "sample_times = [0.04, 0.055, 1.0]"})
    out = tmp_path / "o"
    assert main(["run", str(scene), "--out", str(out)]) == 0
    at = json.loads((out / "summary.json").read_text())["ccw_energy_fraction_at"]
    assert set(at) == {"0.04", "0.055", "1"} and at["1"] is None  # past the run: no value
    track = read_csv(out / "ccw_energy_fraction.csv")  # before the reflection: the same wave as the main track
    for t in (0.04, 0.055):
        on_track = np.interp(t, track["t_s"], track["ccw_energy_fraction"])
        assert 0 < at[f"{t:g}"] <= 1 and abs(at[f"{t:g}"] - on_track) < 0.02, (t, at, on_track)


def test_beam_cell_and_interfaces():
    from tensfem.builders.beam3d import beam3d, cell_geometry

    X, bars, cables = cell_geometry()
    mm = 1e-3
    assert {tuple(np.round(p / mm, 6)) for p in X[bars[:2].ravel()]} == {(-10, 0, 5), (10, 0, 5), (-10, 0, -5),
                                                                         (10, 0, -5)}
    assert cables.shape == (24, 2) and np.all(np.bincount(cables.ravel()) == 4)
    assert np.allclose(np.linalg.norm(X[cables[:, 1]] - X[cables[:, 0]], axis=1), 5 * mm * math.sqrt(6))
    for interface, per_face in (("cross", 4), ("diamond", 4)):
        bm = beam3d(3, 2, 2, interface=interface)
        s = bm.structure
        n_faces = 2 * 2 * 2 + 3 * 2 * 1 * 2  # x-faces (2 per row of 3) + y- and z-faces
        assert s.n_members == 12 * 30 + per_face * n_faces
        assert s.n_nodes == 12 * 12 + (n_faces if interface == "cross" else 0)
        f = tf.Assembler(s).internal_force(s.nodes)
        t = tf.Assembler(s).member_state(s.nodes).force
        assert np.abs(f).max() < 1e-6 * np.abs(t).max()  # each cell's self-stress, interfaces unstressed
        assert np.all(t[s.is_cable & (bm.member_cell >= 0)] > 0) and np.all(t[s.is_bar] < 0)


def test_small_beam_scene_runs(tmp_path):
    scene = tmp_path / "b.toml"
    scene.write_text('[scene]\nname = "b"\n[structure]\nbuilder = "beam3d"\nnx = 4\n[analysis]\npart2_start = 1\n'
                     '[impact]\nv0 = 1.25\n[integrator]\nt_end = 0.004\nsafety = 0.1\n'
                     '[output]\nevery = 200\nfields = []\nvtu = true\nvtu_every = 1000\nsnapshots = [0.002, 0.004]\n')
    out = tmp_path / "o"
    assert main(["run", str(scene), "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == 0 and s["energy_drift"] < 1e-5
    assert (out / "render3d.png").stat().st_size > 5000 and (out / "frames.pvd").exists()


def test_double_impact_tracks_each_wave_from_its_own_end_through_the_collision(tmp_path):
    """Each wave of a double impact is followed from its impacted end: the right-going centre starts near the left
    end and crosses mid-length, the left-going one the other way; both collisions are measured."""
    scene = edited_scene(tmp_path, "strip1x80_double", {
        "cols = 80": "cols = 40", "t_end = 0.25": "t_end = 0.14", "vtu = true": "vtu = false",
        "snapshots = [0.05, 0.089, 0.138, 0.187, 0.233]": "snapshots = [0.02, 0.06, 0.1, 0.13]"})
    out = tmp_path / "o"
    assert main(["run", str(scene), "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    tr = read_csv(out / "ccw_energy_fraction.csv")
    mid = (40 - 1) / 2
    for wave, start_side in (("right_going", -1), ("left_going", 1)):
        c = tr[f"centre_{wave}"][np.isfinite(tr[f"centre_{wave}"])]
        assert c.size > 10 and np.sign(c[0] - mid) == start_side and np.sign(c[-1] - mid) == -start_side, wave
        assert abs(c[0] - mid) > 8  # it starts near its own end, not at the other one
    for sfx in ("", "_left_going"):
        assert 0 < s["ccw_energy_drop_in_collision" + sfx] < 1 and s["ccw_speed_before_collision_m_per_s" + sfx] > 3
    assert s["collision_time_s"] == pytest.approx(s["collision_time_s_left_going"], rel=0.05)  # they meet
    assert (out / "snapshots.png").stat().st_size > 10_000


def test_peak_cable_strain_is_the_same_whatever_the_output_cadence(tmp_path):
    """ε_m comes from per-member peaks taken at the end of every step (numpy and fused alike), not from the frames:
    recording every step or every 100 steps gives the same bits."""
    results = []
    for every in (1, 100):
        scene = edited_scene(tmp_path, "strip3x50_v5", {**SMALL_STRIP, "t_end = 0.35": "t_end = 0.01",
                                                        "vtu = true": "vtu = false",
                                                        "every = 100 ": f"every = {every} "})
        out = tmp_path / f"e{every}"
        assert main(["run", str(scene), "--out", str(out), "--no-plots"]) == 0
        results.append(json.loads((out / "summary.json").read_text()))
    assert results[0]["max_cable_strain"] == results[1]["max_cable_strain"] > 0
    v = results[1]["max_cable_strain_variants"]
    assert v["cables not attached to the struck nodes, whole run"] <= v["all cables, whole run (every step)"]


@pytest.mark.parametrize("points", ["deformed", "reference"])
def test_vtu_series_ends_with_the_final_state_and_says_how_points_are_stored(tmp_path, points):
    scene = edited_scene(tmp_path, "strip3x50_v5", {**SMALL_STRIP, "t_end = 0.35": "t_end = 0.003",
                                                    "vtu_every = 2000": f"vtu_every = 300\nvtu_points = \"{points}\""})
    out = tmp_path / points
    assert main(["--quiet", "run", str(scene), "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["n_steps"] % 300 != 0  # the last frame is not on the cadence
    sets = list(ET.parse(out / "frames.pvd").getroot().iter("DataSet"))
    assert float(sets[-1].get("timestep")) == pytest.approx(0.003, rel=1e-12)
    assert len(sets) == s["n_steps"] // 300 + 2
    last = read_frame(out / sets[-1].get("file"))
    first = read_frame(out / sets[0].get("file"))
    assert int(last.field_data["points_are_deformed"][0]) == (points == "deformed")
    u = last.point_data["displacement"]
    assert np.abs(u).max() > 0
    if points == "reference":  # reference + displacement: Warp By Vector gives the motion
        assert np.array_equal(last.points, first.points)
    else:  # deformed points: the displacement is already applied
        assert np.allclose(last.points - first.points, u - first.point_data["displacement"], atol=1e-15)

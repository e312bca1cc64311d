import json
from pathlib import Path

import pytest

from tensfem.campaigns.sweep import parse_settings, run_sweep
from tensfem.cli import main
from tensfem.errors import ValidationError
from tensfem.formats.files import read_csv

from .scenes_helper import small_chain_text

ROOT = Path(__file__).resolve().parents[1]


def small_chain(tmp_path: Path) -> Path:
    p = tmp_path / "chain.toml"
    p.write_text(small_chain_text(60, 0.01))
    return p


def test_parse_settings():
    assert parse_settings(["impact.v0=2.5,3.75,5"]) == [("impact", "v0", [2.5, 3.75, 5])]
    assert parse_settings(["laws.prism.eps_cut=0.4,0.45"]) == [("laws.prism", "eps_cut", [0.4, 0.45])]
    with pytest.raises(ValidationError, match=r"--set: expected section\.key"):
        parse_settings(["v0=1"])


def test_sweep_on_local_cluster_and_skip_completed(tmp_path):
    pytest.importorskip("distributed")
    scene = small_chain(tmp_path)
    out = tmp_path / "sweep"
    seen: list[str] = []
    rows = run_sweep(scene, ["impact.v0=0.5,1.0"], out, plot_key="energy0_J",
                     progress=lambda i, n, name: seen.append(name))
    assert len(rows) == 2 and sorted(seen) == sorted(r["folder"] for r in rows)
    res = read_csv(out / "results.csv")
    assert list(res["impact.v0"]) == [0.5, 1.0] and "energy_drift" in res
    for r in rows:
        assert json.loads((out / r["folder"] / "summary.json").read_text())["status"] == 0
        assert r["run_status"] == "ok" and r["folder"].startswith(f"run_v0-{str(r['impact.v0']).replace('.', 'p')}_")
    assert (out / "sweep.png").exists()
    seen.clear()
    run_sweep(scene, ["impact.v0=0.5,1.0"], out, progress=lambda i, n, name: seen.append(name))
    assert seen == []  # completed runs are skipped
    assert json.loads((out / "sweep.json").read_text())["reused"] == sorted(r["folder"] for r in rows)


def test_sweep_validates_every_variant_first(tmp_path):
    scene = small_chain(tmp_path)
    with pytest.raises(ValidationError, match=r"\[impact\] v0: expected"):
        run_sweep(scene, ["impact.v0=1.0,fast"], tmp_path / "o")
    assert not (tmp_path / "o").exists()


def test_nesterenko_overlay_fits_the_exponent_and_draws_the_scaling(tmp_path):
    import numpy as np

    from tensfem.campaigns.sweep import _nesterenko_overlay

    x = np.array([2.5, 3.75, 5.0])
    y = 1.7 * x ** 0.5  # what n = 3 predicts
    over, series = _nesterenko_overlay({"structure": {"builder": "strip2d"}}, [], x, y, None)
    assert over["fit"]["exponent"] == pytest.approx(0.5) and over["fit"]["implied_n"] == pytest.approx(3.0)
    assert over["scaling"]["n"] == 3.0 and over["scaling"]["exponent"] == pytest.approx(0.5)
    gx, gy = series[1][0], series[1][1]
    assert gy[-1] == pytest.approx(y[-1]) and np.allclose(gy, 1.7 * gx ** 0.5)
    over, _ = _nesterenko_overlay({"structure": {"builder": "strip2d"}}, [], x, 1.7 * x ** 0.2, 1.5)
    assert over["fit"]["implied_n"] == pytest.approx(1.5) and over["scaling"]["exponent"] == pytest.approx(0.2)
    with pytest.raises(ValidationError, match="--nesterenko-n: must be a number > 1"):
        run_sweep(small_chain(tmp_path), ["impact.v0=1"], tmp_path / "s", nesterenko_n=0.5)


def test_folder_names_are_unambiguous_and_keyed_by_content(tmp_path):
    from tensfem.campaigns.sweep import _variants, content_key

    scene = small_chain(tmp_path)
    import tomllib

    base = tomllib.loads(scene.read_text())
    vs = _variants(scene, base, parse_settings(["scene.description=a.b,apb"]))
    assert len({v.folder for v in vs}) == 2  # the lossy slugs agree, the content keys do not
    a, b = (_variants(scene, base, parse_settings([f"impact.v0={v}"]))[0] for v in ("1.5", "1.50"))
    assert a.key == b.key == content_key(a.data)  # the same scene: the same run (one sweep refuses both: a twice)


def test_sweep_results_travel_through_dask_to_a_memory_store(tmp_path):
    """Threads of one process share memory://; every result the client reports came back from its task. A
    variant that fails on its worker (a time step above the critical one) is a failed row while the others
    complete; a rerun reuses what is done; an edited scene makes the old runs stale."""
    pytest.importorskip("distributed")
    fsspec = pytest.importorskip("fsspec")
    url = f"memory://sweep-{tmp_path.name}"
    scene = small_chain(tmp_path)
    sets = ["integrator.dt=auto,1.0", "impact.v0=0.5"]
    rows = run_sweep(scene, sets, url, processes=False)
    by = {"ok" if r["integrator.dt"] == "auto" else "bad": r for r in rows}
    good, bad = by["ok"]["folder"], by["bad"]["folder"]
    assert by["ok"]["run_status"] == "ok" and by["bad"]["run_status"] == "failed"
    assert "exceeds the critical time step" in by["bad"]["error"]
    fs = fsspec.filesystem("memory")
    root = url.removeprefix("memory://")
    assert fs.exists(f"{root}/results.csv") and fs.exists(f"{root}/{good}/summary.json")
    assert fs.exists(f"{root}/{good}/done.json")
    assert not fs.exists(f"{root}/{bad}/done.json")
    info = json.loads(fs.cat_file(f"{root}/sweep.json"))
    assert info["failed"] == [bad] and info["estimates"][good]["memory"] > 0
    again = run_sweep(scene, sets, url, processes=False)
    info = json.loads(fs.cat_file(f"{root}/sweep.json"))
    assert info["reused"] == [good] and [r["run_status"] for r in again] == ["ok", "failed"]
    scene.write_text(scene.read_text().replace("disc_mass = 0.02482", "disc_mass = 0.025"))  # the scene changed
    run_sweep(scene, sets, url, processes=False)
    info = json.loads(fs.cat_file(f"{root}/sweep.json"))
    assert info["reused"] == [] and good in info["stale"]


VOLATILE = {"wall_s", "build_wall_s", "analysis_wall_s", "output_s", "output_share"}


def test_sweep_without_a_shared_disk_matches_the_shared_disk_sweep(tmp_path):
    """Three impact speeds on the 3×50 strip (shortened): worker processes (their own scratch folders) write to a
    file:// store the client never lists; the client's results.csv, built from what the tasks returned, equals
    that of a sweep into a local folder (wall times aside)."""
    pytest.importorskip("distributed")
    from .scenes_helper import edited_scene

    scene = edited_scene(tmp_path, "strip3x50_v5", {"t_end = 0.35": "t_end = 0.004", "vtu = true": "vtu = false",
                                                    "snapshots = [0.02, 0.073, 0.15, 0.22, 0.29]": "plots = false"})
    sets = ["impact.v0=2.5,3.75,5"]
    run_sweep(scene, sets, str(tmp_path / "local"), plot_key="energy0_J")
    run_sweep(scene, sets, f"file://{tmp_path / 'store'}", plot_key="energy0_J")
    a, b = read_csv(tmp_path / "local" / "results.csv"), read_csv(tmp_path / "store" / "results.csv")
    assert list(a) == list(b) and len(a["impact.v0"]) == 3
    for k in a:
        if k not in VOLATILE:
            assert list(a[k]) == list(b[k]), k


def test_a_half_finished_sweep_reruns_only_what_is_not_done(tmp_path):
    """A task killed after copying its files but before done.json (or never run) is run again; the rest are
    reused."""
    pytest.importorskip("distributed")
    out = tmp_path / "s"
    rows = run_sweep(small_chain(tmp_path), ["impact.v0=0.5,1.0,1.5"], out, processes=False)
    (out / rows[1]["folder"] / "done.json").unlink()  # as if killed before marking it done
    seen: list[str] = []
    again = run_sweep(small_chain(tmp_path), ["impact.v0=0.5,1.0,1.5"], out, processes=False,
                      progress=lambda i, n, name: seen.append(name))
    assert seen == [rows[1]["folder"]] and [r["run_status"] for r in again] == ["ok"] * 3
    assert json.loads((out / "sweep.json").read_text())["reused"] == sorted([rows[0]["folder"], rows[2]["folder"]])


def test_a_sweep_owns_its_folder(tmp_path, capsys):
    """issue 34: a sweep into a folder that a live run holds is refused in one line (two sweeps, or a sweep and a
    run, into one folder used to lose results.csv)."""
    import os

    pytest.importorskip("distributed")
    out = tmp_path / "sw"
    out.mkdir()
    (out / ".tensfem.lock").write_text(f"{os.getppid()}\n")
    from tensfem.scene import SCENES_DIR

    scene = str(SCENES_DIR / "prism.toml")
    assert main(["--quiet", "sweep", scene, "--set", "structure.prestrain=0,0.01", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert f"in use by another tensfem run (PID {os.getppid()})" in err and len(err.splitlines()) == 1
    assert not (out / "results.csv").exists()


def test_an_unreadable_memory_limit_is_refused_by_name(tmp_path):
    """``--memory-limit lots`` ended in an internal error (issue 34)."""
    pytest.importorskip("distributed")
    with pytest.raises(ValidationError, match=r"--memory-limit: cannot read 'lots' as a size"):
        run_sweep(small_chain(tmp_path), ["impact.v0=0.5"], str(tmp_path / "out"), memory_limit="lots")


def test_sweeps_that_cannot_end_or_repeat_a_run_are_refused(tmp_path):
    """A 1000 × 1000 product, duplicate values (1,1 and 1,1.0: two rows of one run) and a hundred workers per core
    ran for ever or twice (issue 34)."""
    import os

    values = ",".join(str(0.1 * (i + 1)) for i in range(1000))
    with pytest.raises(ValidationError, match=r"--set: the product has 1000000 variants, above the 10000"):
        parse_settings([f"impact.v0={values}", f"integrator.safety={values}"])
    for dup in ("1,1", "1,1.0"):
        with pytest.raises(ValidationError, match=r"impact\.v0 lists 1(\.0)? twice"):
            parse_settings([f"impact.v0={dup}"])
    assert [v for _, _, v in parse_settings(["structure.flag=true,1"])] == [[True, 1]]  # a bool is not 1
    workers = 100 * (os.cpu_count() or 1)
    with pytest.raises(ValidationError, match=rf"--workers: {workers} local workers × 1 threads on"):
        run_sweep(small_chain(tmp_path), ["impact.v0=0.5"], str(tmp_path / "o"), n_workers=workers)


def test_a_sweep_from_another_folder_finds_the_scenes_own_structure_file(tmp_path, monkeypatch):
    """A scene whose structure file is relative to it was refused when swept from another folder, though run
    accepts it (issue 34)."""
    pytest.importorskip("distributed")
    import tensfem as tf
    from tensfem.formats.structure_file import write_structure

    folder = tmp_path / "scene"
    folder.mkdir()
    s = tf.Structure([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.3, 0.3, 1]], [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]],
                     "bar", axial_stiffness=1e4)
    write_structure(s, folder / "tet.vtu")
    (folder / "s.toml").write_text('[scene]\nname = "rel"\n[structure]\nfile = "tet.vtu"\n[analysis]\ntype = "static"\n'
                                   '[[support]]\nnodes = [0, 1, 2]\n[[load]]\nnodes = [3]\nforce = [0.0, 0.0, -1.0]\n'
                                   '[controller]\ntype = "load"\nstep = 0.5\n[stop]\nload_factor = 1.0\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    rows = run_sweep(folder / "s.toml", ["controller.step=0.25,0.5"], "out", processes=False)
    assert [r["run_status"] for r in rows] == ["ok", "ok"]

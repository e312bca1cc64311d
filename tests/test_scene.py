import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from tensfem.cli import main
from tensfem.scene.model import SceneError, load_scene, parse_scene

from .scenes_helper import small_chain_text

ROOT = Path(__file__).resolve().parents[1]
SCENES = sorted((ROOT / "scenes").glob("*.toml"))


def base():
    return tomllib.loads((ROOT / "scenes" / "chain1d.toml").read_text())


@pytest.mark.parametrize("path", SCENES, ids=[p.name for p in SCENES])
def test_shipped_scenes_parse(path):
    scene = load_scene(path)
    assert scene.name
    if scene.is_static:
        assert scene.controller["step"] > 0
    elif scene.kind.name == "dynamic":
        assert scene.integrator["t_end"] > 0
    elif scene.kind.name == "form_finding":
        assert scene.sections["form_finding"]["max_steps"] >= 1
    else:
        assert scene.kind.name in ("modal", "dispersion")


@pytest.mark.parametrize("edit, pattern", [
    (lambda d: d["integrator"].update(metod="verlet"), r"\[integrator\] metod: unknown key; did you mean 'method'"),
    (lambda d: d.update(integrater={}), r"\[integrater\]: unknown section; did you mean \[integrator\]"),
    (lambda d: d["integrator"].update(dt=-1.0), r"\[integrator\] dt: must be positive"),
    (lambda d: d["integrator"].update(dt="fast"), r"\[integrator\] dt: must be \"auto\""),
    (lambda d: d["integrator"].update(method="euler"), r"\[integrator\] method: must be one of"),
    (lambda d: d["integrator"].pop("t_end"), r"\[integrator\] t_end: required key is missing"),
    (lambda d: d["structure"].update(n_discs=2.5), r"\[structure\] n_discs: expected integer, got float 2.5"),
    (lambda d: d["structure"].update(n_discs=True), r"\[structure\] n_discs: expected integer, got a boolean"),
    (lambda d: d["structure"].update(disc_mass=0), r"\[structure\] disc_mass: must be positive"),
    (lambda d: d["structure"].update(precompression=0.5), r"\[structure\] precompression: must be below"),
    (lambda d: d["impact"].update(v0=float("nan")), r"\[impact\] v0: must be finite"),
    (lambda d: d["output"].update(fields=["stress"]), r"\[output\] fields: unknown entry 'stress'"),
    (lambda d: d["structure"].update(builder="tower"), r"\[structure\] builder: unknown builder 'tower'"),
    (lambda d: d["structure"].update(builder="chian"),
     r"\[structure\] builder: unknown builder 'chian'; did you mean 'chain'\?"),
    (lambda d: d.pop("impact"), r"\[impact\]: a dynamic scene needs something to drive it"),
    (lambda d: d["laws"]["prism"].update(regularization="spline"),
     r"\[laws.prism\] regularization: must be one of"),
    (lambda d: d["laws"]["prism"].update(regularization="lock"),
     r"\[laws.prism\] lock_strain: only regularization = \"linear\""),
    (lambda d: d["laws"]["prism"].update(lock_strain=0.3), r"\[laws.prism\] lock_strain: must exceed eps_cut = 0.45"),
    (lambda d: d["laws"]["prism"].update(lock_strain="never"),
     r"\[laws.prism\] lock_strain: must be \"none\" or a strain"),
    (lambda d: d["laws"]["prism"]["compare"][1].update(lock_strain=0.35),
     r"\[laws.prism.compare #2\] lock_strain: must exceed eps_cut = 0.4"),
    (lambda d: d["laws"]["prism"]["compare"][0].update(min_slop_factor=0.1),
     r"\[laws.prism.compare #1\] min_slop_factor: unknown key; did you mean 'min_slope_factor'"),
    (lambda d: d["laws"]["prism"].update(type="rubber"), r"\[laws.prism\] type: must be one of"),
    (lambda d: d["structure"].update(law="steel"), r"\[structure\] law: no \[laws.steel\] table"),
    (lambda d: d["impact"].update(mode="double"), r"\[impact\] mode: a chain is struck on its first disc only"),
    (lambda d: d["analysis"].update(type="static"), r"\[controller\]: required section is missing"),
    (lambda d: d.update(controller={"type": "load", "step": 1.0}), r"\[controller\]: belongs to static scenes"),
    (lambda d: d.update(support=[{"nodes": "wall", "fix": ["q"]}]), r"\[support #1\] fix: unknown entry 'q'"),
])
def test_scene_errors_name_file_key_and_reason(edit, pattern):
    d = base()
    edit(d)
    with pytest.raises(SceneError, match=r"^my\.toml: " + pattern):
        parse_scene(d, "my.toml")


def test_bad_files(tmp_path):
    with pytest.raises(SceneError, match="does not exist"):
        load_scene(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[scene\nname = 1")
    with pytest.raises(SceneError, match=r"bad.toml: TOML: not valid TOML"):
        load_scene(bad)


def test_run_small_chain_scene(tmp_path, capsys):
    text = small_chain_text(150, 0.08)
    scene = tmp_path / "small.toml"
    scene.write_text(text)
    out = tmp_path / "out"
    assert main(["run", str(scene), "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    for key in ("n_members", "n_steps", "dt", "wall_s", "energy_drift", "wave_speed_m_per_s",
                "wave_speed_units_per_s", "wave_support_units"):
        assert s[key] is not None, key
    assert s["n_members"] == 149 and s["energy_drift"] < 1e-2
    assert s["wave_speed_m_per_s"] == pytest.approx(s["wave_speed_units_per_s"] * 0.00541)
    assert "unit length a = 0.00541 m" in s["wave_speed_note"]
    with np.load(out / "fields.npz") as z:
        assert set(z.files) == {"strain", "t_strain"}  # only what the scene asked for
        assert z["strain"].shape[1] == 149
    assert (out / "waveplot.png").stat().st_size > 10_000
    assert not list(out.glob(".*.tmp"))


def test_run_rejects_bad_scene_without_writing(tmp_path, capsys):
    d = small_chain_text(150, -1)
    scene = tmp_path / "bad.toml"
    scene.write_text(d)
    out = tmp_path / "out"
    assert main(["run", str(scene), "--out", str(out)]) == 2
    assert "[integrator] t_end: must be positive" in capsys.readouterr().err
    assert not out.exists()


def test_static_scene_refuses_a_zero_step():
    """A zero controller step would never advance (found by tests/test_fuzz.py): refused at load, naming the key."""
    d = tomllib.loads((ROOT / "scenes" / "prism.toml").read_text())
    d["controller"]["step"] = 0
    with pytest.raises(SceneError, match=r"^prism\.toml: \[controller\] step: must be non-zero and finite"):
        parse_scene(d, "prism.toml")
    d["controller"]["step"] = -0.0025  # a negative step is a direction, not an error
    assert parse_scene(d, "prism.toml").controller["step"] == -0.0025


def test_a_study_report_needs_its_builder_and_a_prism_scene_without_the_compression_gets_the_path_report():
    from tensfem.scene.compose import compose
    from tensfem.scene.model import SceneError, parse_scene

    base = {"scene": {"name": "x"}, "analysis": {"type": "static", "report": "prism"},
            "load": [{"nodes": "apex", "force": [0, -1.0]}], "controller": {"type": "load", "step": 0.1}}
    with pytest.raises(SceneError, match=r"\[analysis\] report: the 'prism' report studies the 'prism' builder"):
        parse_scene({**base, "structure": {"builder": "von_mises"}})
    loaded = parse_scene({**base, "analysis": {"type": "static"}, "structure": {"builder": "prism"},
                          "load": [{"nodes": "top", "force": [0, 0, -1.0]}]})
    assert compose(loaded).report == "path"


@pytest.mark.parametrize("change, pattern", [
    ({"nodes": [["0", "0"], ["1", "0"]]}, r"\[structure\] nodes: expected numbers, got '0'"),
    ({"nodes": [[True, 0.0], [1.0, 0.0]]}, r"\[structure\] nodes: expected numbers, got True"),
    ({"axial_stiffness": ["1"]}, r"\[structure\] axial_stiffness: expected numbers"),
    ({"axial_stiffness": None, "youngs_modulus": [-1.0], "area": [-1.0]}, r"\[structure\] youngs_modulus: must be "
                                                                          r"positive"),
    ({"members": [[0, 1], [1, 0]], "kind": ["bar", "bar"], "axial_stiffness": [1.0, 1.0]},
     r"\[structure\] Structure\.members\[1\]: duplicates member 0"),
])
def test_inline_arrays_of_the_wrong_kind_are_refused(change, pattern):
    from tensfem.scene.compose import compose
    from tensfem.scene.model import SceneError, parse_scene

    st = {"nodes": [[0.0, 0.0], [1.0, 0.0]], "members": [[0, 1]], "kind": ["bar"], "axial_stiffness": [1.0]}
    st.update(change)
    st = {k: v for k, v in st.items() if v is not None}
    with pytest.raises(SceneError, match=pattern):
        compose(parse_scene({"scene": {"name": "x"}, "structure": st, "analysis": {"type": "self_stress"}}))

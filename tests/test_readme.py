"""The README's own-structure example runs exactly as written (in a copy of the example folder), its scene
excerpt matches the shipped file, and its library snippet runs."""

import json
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tensfem.cli import main

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README, flags=re.S)


def test_readme_scene_excerpt_is_the_shipped_scene():
    excerpt = next(b for b in blocks("toml") if "examples/star_dome/dome.toml" in b)
    shipped = [ln.split("#")[0].rstrip() for ln in (ROOT / "examples/star_dome/dome.toml").read_text().splitlines()]
    for line in excerpt.splitlines()[1:]:
        assert line in shipped, line  # every line of the excerpt stands in the file, comments aside


def test_readme_own_structure_example_end_to_end(tmp_path):
    pytest.importorskip("meshio")
    commands = next(b for b in blocks("bash") if "make_dome.py" in b).strip().splitlines()
    assert commands == [".venv/bin/python examples/star_dome/make_dome.py",
                        ".venv/bin/tensfem run examples/star_dome/dome.toml --out out/dome"]
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    subprocess.run([sys.executable, "examples/star_dome/make_dome.py"], cwd=tmp_path, check=True,
                   capture_output=True)
    assert main(["run", str(tmp_path / "examples/star_dome/dome.toml"), "--out", str(tmp_path / "out/dome")]) == 0
    out = tmp_path / "out/dome"
    s = json.loads((out / "summary.json").read_text())
    assert s["success"] and any(e["kind"] == "limit_point" for e in s["events"])
    for name in ("path.csv", "report.md", "path.png", "path.pvd", "path_00005.vtu"):
        assert (out / name).exists(), name
    snippet = next(b for b in blocks("python") if "meshio.read" in b)
    exec(compile(snippet.replace('"out/dome/', f'"{out}/'), "README", "exec"), {})


def test_readme_library_snippet_runs(capsys):
    snippet = next(b for b in blocks("python") if "tf.builders.prism()" in b)
    exec(compile(snippet, "README", "exec"), {"np": np})
    printed = capsys.readouterr().out
    assert "Inertia(" in printed and "limit_point" in printed


def commands() -> list[str]:
    """Every command line of the README's bash blocks (comments stripped)."""
    out = []
    for block in blocks("bash"):
        for line in block.splitlines():
            argv = shlex.split(line, comments=True)
            if argv:
                out.append(shlex.join(argv))
    return out


def _scene_arg(argv: list[str]) -> str | None:
    return argv[2] if len(argv) > 2 and argv[1] in ("run", "analyze", "sweep") else None


def test_every_readme_command_names_a_real_program_target_and_arguments():
    from tensfem.cli import _parser
    from tensfem.scene.model import SCENES_DIR

    makefile = (ROOT / "Makefile").read_text()
    bindir = Path(sys.executable).parent
    assert (bindir / "tensfem").exists(), "the tensfem entry point is not installed beside this python"
    lines = commands()
    assert len(lines) >= 20
    for line in lines:
        argv = shlex.split(line)
        if argv[0] == "make":
            assert re.search(rf"^{argv[1]}:", makefile, flags=re.M), line
        elif argv[0] == ".venv/bin/python":
            script = ROOT / argv[1]
            assert script.is_file(), line
            if script.parts[-2] != "star_dome":  # make_dome.py runs for real in the test above
                r = subprocess.run([sys.executable, str(script), "--help"], cwd=ROOT, capture_output=True, text=True)
                assert r.returncode == 0 and "--quiet" in r.stdout, (line, r.stderr)
        elif argv[0] == ".venv/bin/tensfem":
            args = _parser().parse_args(argv[1:])  # exits (a failure) on an unknown option
            scene = _scene_arg(argv)
            if scene and scene != "my_module.toml" and "star_dome" not in scene:
                assert (ROOT / scene).is_file() or (SCENES_DIR / f"{scene}.toml").is_file(), line
            assert args.command
        else:
            raise AssertionError(f"unknown program in the README: {line}")


QUICK = ("prism", "two-string", "fit", "run prism", "analyze prism", "--quiet run prism", "run scenes/chain1d.toml",
         "statics-convergence", "scenes", "run prism_modes", "run strip_cell_dispersion", "run prism_lander",
         "run cable_hysteresis", "run prism_morphing", "run prism_striker", "run prism_shaker",
         "run prism_buckling", "run prism_clustered", "analyze prism_clustered", "run octahedron_form_finding",
         "verify")


def _in(out: Path, argv: list[str]) -> list[str]:
    return [str(out / a) if a.startswith("out/") else a for a in argv]


def test_readme_quick_commands_run_as_written(tmp_path):
    """The commands that take seconds run for real (output under tmp_path instead of out/); the others are run by
    the slow test below."""
    done = []
    for line in commands():
        argv = shlex.split(line)
        if argv[0] != ".venv/bin/tensfem" or not any(f"{' '.join(argv[1:])} ".startswith(q + " ") for q in QUICK):
            continue
        assert main(_in(tmp_path, argv[1:])) == 0, line
        done.append(line)
    assert len(done) >= 15, done
    assert (tmp_path / "out/fit/fits.csv").exists() and (tmp_path / "out/chain/summary.json").exists()


def test_readme_first_scene_of_your_own(tmp_path, monkeypatch):
    toml = next(b for b in blocks("toml") if b.startswith("# my_module.toml"))
    (tmp_path / "my_module.toml").write_text(toml)
    monkeypatch.chdir(tmp_path)
    lines = [shlex.split(c) for c in commands() if "my_module.toml" in c]
    assert [a[1] for a in lines] == ["analyze", "run"]
    for argv in lines:
        assert main(argv[1:]) == 0
    s = json.loads((tmp_path / "out/my_module/summary.json").read_text())
    assert s["status"] == 0 and s["energy_drift"] < 1e-4
    a = json.loads((tmp_path / "out/my_module_analysis/analysis.json").read_text())
    assert a["n_self_stress"] == 1 and a["prestress_stable"]
    for name in ("histories.csv", "energy.csv", "report.md", "frames.pvd", "energy.png"):
        assert (tmp_path / "out/my_module" / name).exists(), name


@pytest.mark.slow
def test_every_readme_command_as_written_in_a_copy_of_the_repository(tmp_path):
    """Every command line of the README, through the shell, in a copy of the tracked files (the scripts regenerate
    docs/ there, not here), with this .venv linked in."""
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    for f in files:
        (tmp_path / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, tmp_path / f)
    (tmp_path / ".venv").symlink_to(Path(sys.executable).parents[1])
    (tmp_path / "my_module.toml").write_text(next(b for b in blocks("toml") if b.startswith("# my_module.toml")))
    env = {**os.environ, "TENSFEM_PROGRESS": "lines"}
    for line in commands():
        if line.startswith("make "):
            continue  # CI runs make test; make demo is the same commands as below
        r = subprocess.run(line, shell=True, cwd=tmp_path, capture_output=True, text=True, env=env, timeout=1800)
        assert r.returncode == 0, (line, r.stderr[-2000:])

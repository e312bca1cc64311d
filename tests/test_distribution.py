"""Distribution: one version everywhere, the licence, the shipped scenes found from any folder, python -m tensfem,
and one-line messages for missing extras. (.ci/run installs the built wheel into a clean venv and runs from an
empty folder: .ci/wheel_check.)"""

import importlib.metadata
import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

import tensfem
from tensfem.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_one_version_and_a_licence_that_matches():
    assert importlib.metadata.version("tensfem") == tensfem.__version__
    cff = (ROOT / "CITATION.cff").read_text()
    assert re.search(rf'^version: "{re.escape(tensfem.__version__)}"$', cff, flags=re.M)
    assert "doi: \"10.1007/s11071-019-04986-8\"" in cff  # the paper it reproduces, as a reference
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")
    assert 'license = "MIT"' in (ROOT / "pyproject.toml").read_text()
    assert f"## {tensfem.__version__}" in (ROOT / "CHANGELOG.md").read_text()


def test_python_m_tensfem_and_version():
    r = subprocess.run([sys.executable, "-m", "tensfem", "--version"], capture_output=True, text=True, cwd="/")
    assert r.returncode == 0 and r.stdout.strip() == f"tensfem {tensfem.__version__}"


def test_shipped_scenes_are_package_data_listed_and_run_by_name_from_anywhere(tmp_path, monkeypatch, capsys):
    from tensfem.scene.model import SCENES_DIR

    assert SCENES_DIR.is_relative_to(Path(tensfem.__file__).parent)
    monkeypatch.chdir(tmp_path)  # no scenes/ here
    assert main(["scenes"]) == 0
    listed = capsys.readouterr().out
    for name in ("prism", "chain1d", "strip3x50_v5", "beam2x2x30_single"):
        assert re.search(rf"^  {name} +\S", listed, flags=re.M), name
    assert main(["--quiet", "run", "prism", "--out", "p", "--no-plots"]) == 0
    assert json.loads((tmp_path / "p" / "summary.json").read_text())["status"] == 0


@pytest.mark.parametrize("missing,argv,extra", [
    ("distributed", ["sweep", "strip3x50_v5.toml", "--set", "impact.v0=1,2", "--out", "sw"], "dist"),
    ("pyvista", ["run", "beam2x2x30_single.toml", "--out", "b"], "render"),
])
def test_a_missing_extra_is_one_line_before_any_work(tmp_path, monkeypatch, capsys, missing, argv, extra):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == missing else real(name, *a))
    scene = ROOT / "scenes" / argv[1]
    argv = [argv[0], str(scene), *argv[2:]]
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"pip install 'tensfem[{extra}]'" in err and missing in err
    assert not any(tmp_path.iterdir())  # nothing written

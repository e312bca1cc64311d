"""The gallery's scripts (examples/gallery, built into the documentation by ``make docs``) run, each drawing its
figure, and the first-scene example is the README's scene."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted((ROOT / "examples" / "gallery").glob("plot_*.py"))


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_gallery_script_runs_and_draws(script, tmp_path):
    code = (f"import runpy, matplotlib; matplotlib.use('Agg'); import matplotlib.pyplot as plt; "
            f"runpy.run_path({str(script)!r}, run_name='__main__'); "
            "assert plt.get_fignums(), 'no figure drawn'; plt.gcf().savefig('fig.png')")
    env = {**os.environ, "TENSFEM_PROGRESS": "off"}
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, env=env,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert (tmp_path / "fig.png").stat().st_size > 10_000
    assert script.read_text().startswith('"""\n') and "=====" in script.read_text()  # a gallery header


def test_first_scene_example_is_the_readme_scene():
    readme = (ROOT / "README.md").read_text()
    block = next(b for b in re.findall(r"```toml\n(.*?)```", readme, flags=re.S) if b.startswith("# my_module"))
    example = (ROOT / "examples" / "gallery" / "plot_first_scene.py").read_text()
    assert block.strip() in example

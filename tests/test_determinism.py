import hashlib
import json
from pathlib import Path

import numpy as np

from tensfem.cli import main

ROOT = Path(__file__).resolve().parents[1]
VOLATILE = {"wall_s", "law_wall_s", "analysis_wall_s", "output_s", "output_share", "environment", "source"}


def digest(folder: Path) -> dict[str, str]:
    out = {}
    s = json.loads((folder / "summary.json").read_text())
    out["summary"] = hashlib.sha256(json.dumps({k: v for k, v in s.items() if k not in VOLATILE},
                                               sort_keys=True).encode()).hexdigest()
    with np.load(folder / "fields.npz") as z:
        for k in sorted(z.files):
            out[k] = hashlib.sha256(np.ascontiguousarray(z[k]).tobytes()).hexdigest()
    for csv in sorted(folder.glob("*.csv")):
        out[csv.name] = hashlib.sha256(csv.read_bytes()).hexdigest()
    return out


def test_same_scene_gives_identical_results(tmp_path):
    text = (ROOT / "scenes" / "strip3x50_v5.toml").read_text()
    text = (text.replace("cols = 50", "cols = 10").replace("part2_start = 18", "part2_start = 4")
            .replace("t_end = 0.30", "t_end = 0.01").replace("vtu = true", "vtu = false")
            .replace("fields = []", 'fields = ["x", "strain"]').replace("snapshots = [0.02, 0.073, 0.15, 0.22, 0.29]",
                                                                         "plots = false"))
    scene = tmp_path / "s.toml"
    scene.write_text(text)
    runs = []
    for name in ("a", "b"):
        assert main(["run", str(scene), "--out", str(tmp_path / name)]) == 0
        runs.append(digest(tmp_path / name))
    assert runs[0] == runs[1] and len(runs[0]) >= 5

"""What a dynamic run's pictures cost, drawn by the run itself or by helper processes (issue 14, items 2 and 6); a
section of benchmarks/run.py.

Each scene runs as a user types it (``python -m tensfem --quiet run SCENE``), as its own process, with the
pictures drawn in the run's own process (``TENSFEM_PICTURE_PROCESSES=0``, as before helpers) and by the two helper
processes of :class:`tensfem.reports.painter.Painter` (the default), in back-to-back pairs so that a slow phase of the
machine hits both alike. "analysis" is the summary's ``analysis_wall_s``: everything after the integration loop,
pictures included. The first table gives medians over the pairs; the second the cost of each of the single
beam's pictures in a fresh process and again once that process has drawn them (the part helpers take off the
run: imports, fonts, VTK's first render). The third runs the same pairs on a loaded machine: as many busy loops
at normal priority as there are cores, so that the helpers (at the lowest priority) get a few percent of a core;
the run then draws what its starved helpers have not (tensfem/reports/painter.py), and its ratio should stay
near 1 rather than the several times it was when the run waited for them. Usage: python benchmarks/pictures.py
[--quick] (writes benchmarks/pictures.md, or out/benchmarks_quick/pictures.md).
"""

from __future__ import annotations

import contextlib
import json
import os
import pickle
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from tensfem.reports.markdown import md_table
from tensfem.reports.painter import PROCESSES_VARIABLE

ROOT = Path(__file__).resolve().parents[1]
SCENES = ("strip3x50_v5", "beam2x2x30_single", "beam2x2x30_double")
LOADED_SCENES = ("chain1d", "beam2x2x30_single")


def _scene_file(name: str, folder: Path, t_end: float | None) -> str:
    """The shipped scene, or a copy of it with a shorter ``t_end`` (--quick)."""
    if t_end is None:
        return name
    text = (ROOT / "tensfem" / "scenes" / f"{name}.toml").read_text()
    lines = [f"t_end = {t_end}" if ln.startswith("t_end =") else ln for ln in text.splitlines()]
    path = folder / f"{name}.toml"
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def _run(scene: str, out: Path, processes: str) -> dict[str, float]:
    env = {**os.environ, PROCESSES_VARIABLE: processes}
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "tensfem", "--quiet", "run", scene, "--out", str(out)], check=True,
                   cwd=ROOT, env=env, stdout=subprocess.DEVNULL)
    whole = time.perf_counter() - t0
    s = json.loads((out / "summary.json").read_text())
    return {"whole": whole, "loop": s["wall_s"], "analysis": s["analysis_wall_s"]}


def helper_rows(pairs: int, t_end: float | None = None, scenes: tuple[str, ...] = SCENES) -> list[list[Any]]:
    """(scene, loop in-process, loop helpers, analysis in-process, analysis helpers, whole in-process, whole
    helpers, whole in-process / helpers) [s], medians over ``pairs`` back-to-back pairs."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="tensfem-bench-") as tmp:
        folder = Path(tmp)
        for name in scenes:
            scene = _scene_file(name, folder, t_end)
            runs: dict[str, list[dict[str, float]]] = {"0": [], "2": []}
            for k in range(pairs):
                for n in ("0", "2"):
                    runs[n].append(_run(scene, folder / f"{name}-{n}-{k}", n))
            med = {n: {key: float(np.median([r[key] for r in rs])) for key in rs[0]} for n, rs in runs.items()}
            ratio = float(np.median([a["whole"] / b["whole"] for a, b in zip(runs["0"], runs["2"], strict=True)]))
            rows.append([name + (f" (t_end {t_end:g} s)" if t_end else ""), med["0"]["loop"], med["2"]["loop"],
                         med["0"]["analysis"], med["2"]["analysis"], med["0"]["whole"], med["2"]["whole"], ratio])
    return rows


@contextlib.contextmanager
def busy_machine(loops: int | None = None) -> Iterator[int]:
    """``loops`` (default: one per core) busy Python loops at normal priority while the block runs."""
    n = loops or os.cpu_count() or 2
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]
    try:
        yield n
    finally:
        for proc in procs:
            proc.kill()
            proc.wait()


def loaded_rows(pairs: int, t_end: float | None = None) -> list[list[Any]]:
    """:func:`helper_rows` of ``LOADED_SCENES`` while :func:`busy_machine` loads every core."""
    with busy_machine():
        return helper_rows(pairs, t_end, LOADED_SCENES)


_CAPTURE = """
import pickle, sys
from pathlib import Path
import tensfem.reports.plots as plots, tensfem.reports.render as render
calls = []
def wrap(mod, name):
    f = getattr(mod, name)
    def g(*a, **k):
        calls.append((mod.__name__, name, a, k))
        return f(*a, **k)
    setattr(mod, name, g)
for n in ("plot_lattice_snapshots", "plot_xy"):
    wrap(plots, n)
wrap(render, "render_members")
from tensfem.cli import _scene_path
from tensfem.runs.runner import run_scene
from tensfem.scene.model import load_scene
run_scene(load_scene(_scene_path(Path(sys.argv[1]))), sys.argv[2], plots_enabled=True)
pickle.dump(calls, open(sys.argv[3], "wb"))
"""

_TIME = """
import importlib, json, pickle, sys, time
calls = pickle.load(open(sys.argv[1], "rb"))
rows = []
for rep in range(2):
    for k, (mod, name, a, kw) in enumerate(calls):
        t = time.perf_counter()
        getattr(importlib.import_module(mod), name)(*a, **kw)
        rows.append((rep, k, name, (a[1] if name == "plot_xy" else a[2]).name, time.perf_counter() - t))
print(json.dumps(rows))
"""


def picture_rows(t_end: float | None = None) -> list[list[Any]]:
    """(picture, first in a fresh process [s], again in that process [s]) for the single beam's pictures, drawn
    from the arguments its run passed (captured by a run in its own process)."""
    with tempfile.TemporaryDirectory(prefix="tensfem-bench-") as tmp:
        folder = Path(tmp)
        scene = _scene_file("beam2x2x30_single", folder, t_end)
        env = {**os.environ, PROCESSES_VARIABLE: "0", "TENSFEM_PROGRESS": "off"}
        calls = folder / "calls.pkl"
        subprocess.run([sys.executable, "-c", _CAPTURE, scene, str(folder / "out"), str(calls)], check=True,
                       cwd=ROOT, env=env, stdout=subprocess.DEVNULL)
        done = subprocess.run([sys.executable, "-c", _TIME, str(calls)], check=True, cwd=ROOT, env=env,
                              capture_output=True, text=True)
        timed = json.loads(done.stdout.strip().splitlines()[-1])
        with calls.open("rb") as fh:
            n = len(pickle.load(fh))
    first = {k: (name, path, s) for rep, k, name, path, s in timed if rep == 0}
    again = {k: s for rep, k, _, _, s in timed if rep == 1}
    rows: list[list[Any]] = [[f"{first[k][0]} ({first[k][1]})", first[k][2], again[k]] for k in range(n)]
    rows.append(["all", sum(r[1] for r in rows), sum(r[2] for r in rows)])
    return rows


HEADER = ["scene", "loop, in-process [s]", "loop, helpers [s]", "analysis, in-process [s]", "analysis, helpers [s]",
          "whole, in-process [s]", "whole, helpers [s]", "whole in-process / helpers (median of the pairs)"]


def section(quick: bool) -> list[str]:
    """The pictures' section of benchmarks/README.md (``quick``: one pair each, t_end 0.05 s)."""
    return ["\n## Pictures: drawn by the run, or by helper processes\n",
            __doc__.split("\n\n", 1)[1].strip() + "\n",
            md_table(HEADER, helper_rows(1 if quick else 3, 0.05 if quick else None), ".3g"),
            "\nThe single beam's pictures" + (" (t_end 0.05 s)" if quick else "") + ":\n",
            md_table(["picture", "first, fresh process [s]", "again, same process [s]"],
                     picture_rows(0.05 if quick else None), ".3g"),
            "\nOn a loaded machine (a busy loop per core)" + (" (t_end 0.05 s)" if quick else "") + ":\n",
            md_table(HEADER, loaded_rows(1 if quick else 3, 0.05 if quick else None), ".3g")]


if __name__ == "__main__":
    import standalone

    standalone.main("pictures", "Pictures: drawn by the run, or by helper processes", section,
                    "one pair of runs per scene, t_end 0.05 s")

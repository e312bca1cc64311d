"""Whole-process times of the commands users run most (issue 14, item 6); a section of benchmarks/run.py.

Each command runs as its own process, as a user types it (``python -m tensfem …``), the median of ``reps`` runs
taken round-robin over the commands, beside the bare interpreter and ``import tensfem.cli`` measured in the same
way. tensfem's bytecode is compiled first, as installing a wheel does (this project's machines set
PYTHONDONTWRITEBYTECODE, under which an editable checkout would compile every module on every start).
"""

from __future__ import annotations

import compileall
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

COMMANDS: list[tuple[str, list[str]]] = [
    ("python (interpreter only)", ["-c", "pass"]),
    ("import tensfem.cli", ["-c", "import tensfem.cli"]),
    ("tensfem prism", ["-m", "tensfem", "--quiet", "prism", "--out", "{out}"]),
    ("tensfem prism --plots", ["-m", "tensfem", "--quiet", "prism", "--plots", "--out", "{out}"]),
    ("tensfem run strip3x50_v5 --no-plots", ["-m", "tensfem", "--quiet", "run", "strip3x50_v5", "--no-plots",
                                             "--out", "{out}"]),
    ("tensfem run strip3x50_v5", ["-m", "tensfem", "--quiet", "run", "strip3x50_v5", "--out", "{out}"]),
]


def _once(args: list[str]) -> float:
    with tempfile.TemporaryDirectory(prefix="tensfem-bench-") as tmp:
        cmd = [sys.executable, *(a.replace("{out}", str(Path(tmp) / "out")) for a in args)]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        return time.perf_counter() - t0


def process_rows(reps: int) -> list[list[Any]]:
    """(command, median wall [s], ratio to the interpreter's start)."""
    import tensfem

    compileall.compile_dir(Path(tensfem.__file__).parent, quiet=1)
    runs: dict[str, list[float]] = {label: [] for label, _ in COMMANDS}
    for rep in range(reps):  # round-robin, so that a slow phase of the machine hits every command alike
        for label, args in COMMANDS:
            if rep == 0 or "strip" not in label:  # the strip runs take seconds: once
                runs[label].append(_once(args))
    times = {label: float(np.median(t)) for label, t in runs.items()}
    base = times[COMMANDS[0][0]]
    return [[label, t, t / base] for label, t in times.items()]

"""A run killed with SIGKILL mid-way and resumed from its checkpoint gives the uninterrupted results bit for bit."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from tensfem.cli import main

from .scenes_helper import SMALL_STRIP, edited_scene
from .test_determinism import digest

ROOT = Path(__file__).resolve().parents[1]


def small_strip(tmp_path: Path) -> Path:
    return edited_scene(tmp_path, "strip3x50_v5", {**SMALL_STRIP, "t_end = 0.35": "t_end = 0.06",
                                                  "vtu_every = 2000": "vtu_every = 1000",
                                                  "fields = []": 'fields = ["x"]'})


def test_sigkill_then_resume_is_bit_identical(tmp_path):
    scene = small_strip(tmp_path)
    ref = tmp_path / "ref"
    assert main(["run", str(scene), "--out", str(ref), "--checkpoint-every", "1000"]) == 0
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "tensfem.cli", "run", str(scene), "--out", str(out),
                             "--checkpoint-every", "1000"], cwd=ROOT)
    deadline = time.time() + 120
    while not (out / "checkpoint.npz").exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    killed = proc.poll() is None
    if killed:
        os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert killed, "the run finished before it could be killed; make it longer"
    assert not (out / "summary.json").exists()
    # what the killed run left is valid: the PVD index lists only complete frames
    import xml.etree.ElementTree as ET

    for d in ET.parse(out / "frames.pvd").getroot().iter("DataSet"):
        assert (out / d.get("file")).stat().st_size > 0
    assert main(["run", str(scene), "--out", str(out), "--checkpoint-every", "1000", "--resume"]) == 0
    assert digest(out) == digest(ref)
    assert (out / "frames.pvd").read_text() == (ref / "frames.pvd").read_text()
    assert not (out / "checkpoint.npz").exists() and not (ref / "checkpoint.npz").exists()  # done: removed


def test_resume_without_checkpoint_is_refused(tmp_path, capsys):
    scene = small_strip(tmp_path)
    assert main(["run", str(scene), "--out", str(tmp_path / "o"), "--resume"]) == 2
    assert "--resume: no checkpoint" in capsys.readouterr().err


def test_checkpoint_every_must_be_a_multiple_of_the_check(tmp_path, capsys):
    scene = small_strip(tmp_path)
    assert main(["run", str(scene), "--out", str(tmp_path / "o"), "--checkpoint-every", "150"]) == 2
    assert "checkpoint_every: must be a positive multiple" in capsys.readouterr().err


def test_sigint_stops_cleanly_keeps_the_checkpoint_and_resume_is_bit_identical(tmp_path):
    scene = edited_scene(tmp_path, "strip3x50_v5", {**SMALL_STRIP, "t_end = 0.35": "t_end = 0.3",
                                                   "vtu_every = 2000": "vtu_every = 5000",
                                                   "fields = []": 'fields = ["x"]'})  # seconds: time to interrupt
    ref = tmp_path / "ref"
    assert main(["--quiet", "run", str(scene), "--out", str(ref), "--checkpoint-every", "1000"]) == 0
    out = tmp_path / "interrupted"
    # a test run in the background (CI behind `&`) inherits SIGINT ignored; the child gets its default back, as
    # in a terminal, so that Python installs its KeyboardInterrupt handler
    proc = subprocess.Popen([sys.executable, "-m", "tensfem", "--quiet", "run", str(scene), "--out", str(out),
                             "--checkpoint-every", "1000"], cwd=ROOT, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 120
    while not (out / "checkpoint.npz").exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.01)
    running = proc.poll() is None
    if running:
        proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert running, "the run finished before it could be interrupted; make it longer"
    assert proc.returncode == 3 and "Traceback" not in err
    assert err.strip().startswith("tensfem run: interrupted;") and len(err.strip().splitlines()) == 1
    assert (out / "checkpoint.npz").exists() and not (out / "summary.json").exists()
    assert main(["--quiet", "run", str(scene), "--out", str(out), "--resume"]) == 0
    assert digest(out) == digest(ref)


def test_damaged_checkpoints_are_refused_in_one_line(tmp_path, capsys):
    import numpy as np

    scene = small_strip(tmp_path)
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "tensfem", "--quiet", "run", str(scene), "--out", str(out),
                             "--checkpoint-every", "1000"], cwd=ROOT, stderr=subprocess.DEVNULL)
    while not (out / "checkpoint.npz").exists() and proc.poll() is None:
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    good = (out / "checkpoint.npz").read_bytes()
    with np.load(out / "checkpoint.npz") as z:
        arrays = {k: z[k] for k in z.files}

    def tampered(**changes):
        from io import BytesIO

        buf = BytesIO()
        np.savez(buf, **{k: v for k, v in {**arrays, **changes}.items() if v is not None})
        return buf.getvalue()

    cases = {"truncated": good[: len(good) // 2], "empty": b"", "random bytes": os.urandom(4096),
             "missing key": tampered(x=None), "step past the end": tampered(k=np.array(10**9)),
             "another version": tampered(tensfem=np.array("0.0.1")), "old format": tampered(format=None)}
    for name, data in cases.items():
        (out / "checkpoint.npz").write_bytes(data)
        assert main(["--quiet", "run", str(scene), "--out", str(out), "--resume"]) == 2, name
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and err.startswith("tensfem run: error: --resume:"), (name, err)

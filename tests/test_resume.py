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
    # issue 34: each of these resumed to exit 0 before (several to a summary unlike the uninterrupted run's)
    from tensfem.runs.checkpoint import _digest

    def signed(**changes):
        from io import BytesIO

        merged = {k: v for k, v in {**arrays, **changes}.items() if v is not None and k != "digest"}
        buf = BytesIO()
        np.savez(buf, **merged, digest=np.array(_digest({k: np.asarray(v) for k, v in merged.items()})))
        return buf.getvalue()

    x_moved = arrays["x"] + 1.0
    nan = np.full_like(arrays["law_state"], np.nan)
    hostile = {
        "a frame outside the folder": (signed(frame_file=np.array(["../../../../etc/passwd"]),
                                              frame_t=np.array([0.0])), "not a frame file of this run's folder"),
        "an absolute frame path": (signed(frame_file=np.array(["/etc/passwd"]), frame_t=np.array([0.0])),
                                   "not a frame file"),
        "t = -1": (signed(t=np.array(-1.0)), "t = -1.0 s at step"),
        "NaN energies": (signed(energy0=np.array(np.nan)), "non-finite or negative energies"),
        "a law state of the wrong length": (signed(law_state=np.zeros(3)), "a law state that is not"),
        "a NaN law state": (signed(law_state=nan), "a law state that is not"),
        "a state moved by 1 m, unsigned": (tampered(x=x_moved), "its digest does not match"),
    }
    for name, (data, what) in hostile.items():
        (out / "checkpoint.npz").write_bytes(data)
        assert main(["--quiet", "run", str(scene), "--out", str(out), "--resume"]) == 2, name
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and what in err, (name, err)
    (out / "checkpoint.npz").write_bytes(good)
    other = scene.parent / "other.toml"
    other.write_text(scene.read_text() + "\n# edited after the stop\n")
    assert main(["--quiet", "run", str(other), "--out", str(out), "--resume"]) == 2
    assert "another scene or structure file" in capsys.readouterr().err


def test_the_checkpoints_scene_hash_covers_the_structure_file(tmp_path):
    """issue 34: editing the structure file between a stop and --resume used to resume silently, mixing two
    structures in one result; the hash a checkpoint is tied to now covers that file's bytes."""
    import tensfem as tf
    from tensfem.runs.checkpoint import scene_hash
    from tensfem.scene import load_scene

    s = tf.Structure([[0.0, 0.0], [0.02, 0.0]], [[0, 1]], "bar", axial_stiffness=1e3, node_mass=1e-3)
    tf.write_structure(s, tmp_path / "s.vtu")
    (tmp_path / "d.toml").write_text('[scene]\nname = "d"\n[structure]\nfile = "s.vtu"\n[analysis]\n'
                                     'type = "dynamic"\n[impact]\nnodes = [1]\nv0 = 1.0\n[integrator]\n'
                                     't_end = 0.001\n')
    before = scene_hash(load_scene(tmp_path / "d.toml"))
    tf.write_structure(s.replace(axial_stiffness=[2e3]), tmp_path / "s.vtu")
    assert scene_hash(load_scene(tmp_path / "d.toml")) != before

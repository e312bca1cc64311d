"""The pictures' helper processes (tensfem/reports/painter.py): same pictures, errors raised in the run, no second
run of the user's script, and the run's own process as the fallback."""

import contextlib
import hashlib
import json
import multiprocessing
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from tensfem.errors import ValidationError
from tensfem.formats.files import atomic_path
from tensfem.reports import plots
from tensfem.reports.painter import PROCESSES_VARIABLE, Painter

from .scenes_helper import ROOT, edited_scene


def _drawn_here_unless_helper(path: Path) -> None:
    """A drawing function that dies in a helper process and writes its file in the run's own process."""
    if multiprocessing.parent_process() is not None:
        os._exit(3)
    path.write_text("drawn in the run's own process")


def _pid_to(path: Path) -> None:
    path.write_text(str(os.getpid()))


def test_helpers_draw_the_pictures_and_raise_their_errors_in_the_run(tmp_path, monkeypatch):
    # a loaded machine may starve the helpers, and the run would draw for them: not what this test is about
    monkeypatch.setattr("tensfem.reports.painter.STARVED_SHARE", 0.0)
    with Painter(("matplotlib",), processes=2) as painter:
        assert painter.processes == 2
        painter.draw(_pid_to, tmp_path / "pid.txt")
        painter.draw(plots.plot_xy, [(np.arange(3.0), np.arange(3.0) ** 2, "C0-", "y")], tmp_path / "xy.png",
                     "x", "y", "t")
    assert int((tmp_path / "pid.txt").read_text()) != os.getpid()
    assert (tmp_path / "xy.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    painter = Painter(("matplotlib",), processes=1)
    painter.draw(plots.plot_xy, [(np.arange(3.0), np.arange(4.0), "C0-", "y")], tmp_path / "bad.png", "x", "y", "t")
    with pytest.raises(ValueError, match="same first dimension"):  # the helper's error, raised in the run
        painter.finish()
    assert not (tmp_path / "bad.png").exists()


def test_a_helper_that_dies_leaves_its_picture_to_the_run(tmp_path):
    with Painter(("matplotlib",), processes=1) as painter:
        painter.draw(_drawn_here_unless_helper, tmp_path / "a.txt")
    assert (tmp_path / "a.txt").read_text() == "drawn in the run's own process"
    with Painter(("matplotlib",), processes=0) as painter:  # no helpers: drawn at once, in this process
        assert painter.processes == 0
        painter.draw(_pid_to, tmp_path / "pid.txt")
        assert int((tmp_path / "pid.txt").read_text()) == os.getpid()


def test_processes_variable_is_checked(monkeypatch):
    monkeypatch.setenv(PROCESSES_VARIABLE, "two")
    with pytest.raises(ValidationError, match=PROCESSES_VARIABLE):
        Painter(("matplotlib",))
    monkeypatch.setenv(PROCESSES_VARIABLE, "0")
    assert Painter(("matplotlib",)).processes == 0
    with pytest.raises(ValueError, match="unknown picture libraries"):
        Painter(("gnuplot",), processes=0)


def test_a_script_without_a_main_guard_runs_once(tmp_path):
    """spawn would run the caller's script again in every helper: a user's script without
    ``if __name__ == "__main__":`` must not integrate its run a second and third time."""
    log = tmp_path / "ran.log"
    script = tmp_path / "user_script.py"
    script.write_text(textwrap.dedent(f"""
        from pathlib import Path
        import numpy as np
        from tensfem.reports import plots
        from tensfem.reports.painter import Painter

        with Path({str(log)!r}).open("a") as fh:
            fh.write("ran\\n")
        with Painter(("matplotlib",), processes=2) as painter:
            painter.draw(plots.plot_xy, [(np.arange(3.0), np.arange(3.0), "C0-", "y")], {str(tmp_path / "p.png")!r},
                         "x", "y", "t")
    """))
    subprocess.run([sys.executable, str(script)], check=True, cwd=tmp_path, timeout=120)
    assert log.read_text() == "ran\n"
    assert (tmp_path / "p.png").exists()


def _digests(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.glob("*.png"))}


def test_scene_pictures_are_the_same_drawn_by_helpers_or_by_the_run(tmp_path):
    """A short 3×10 strip with every picture: the helpers' PNGs are the run's own, byte for byte, and the report
    names the same pictures."""
    scene = edited_scene(tmp_path, "strip3x50_v5", {"cols = 50": "cols = 10", "part2_start = 18 ": "part2_start = 4 "})
    out = {}
    for n in ("0", "2"):
        out[n] = tmp_path / f"out{n}"
        env = {**os.environ, PROCESSES_VARIABLE: n}
        subprocess.run([sys.executable, "-m", "tensfem", "--quiet", "run", str(scene), "--out", str(out[n])],
                       check=True, cwd=ROOT, env=env, timeout=300)
    assert len(_digests(out["0"])) >= 4
    assert _digests(out["0"]) == _digests(out["2"])
    pictures = [ln for ln in (out["0"] / "report.md").read_text().splitlines() if ln.startswith("![")]
    assert pictures == [ln for ln in (out["2"] / "report.md").read_text().splitlines() if ln.startswith("![")]
    for ln in pictures:
        assert (out["2"] / ln.split("(")[1].rstrip(")")).exists()
    assert json.loads((out["2"] / "summary.json").read_text())["status"] == 0


def _gone(pid: int) -> bool:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return True
    return "\nState:\tZ" in status  # a zombie: exited, not yet reaped by whoever inherited it


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads /proc")
def test_helpers_leave_when_their_run_is_killed(tmp_path):
    """A run killed outright (SIGKILL: no shutdown, no atexit) leaves no helper waiting for work."""
    pid_file = tmp_path / "helper.pid"
    script = textwrap.dedent(f"""
        import os, signal, time
        from pathlib import Path
        from tensfem.reports.painter import Painter
        from tests.test_painter import _pid_to

        painter = Painter(("matplotlib",), processes=1)
        painter.draw(_pid_to, Path({str(pid_file)!r}))
        while not Path({str(pid_file)!r}).exists():
            time.sleep(0.05)
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", script], cwd=ROOT, env=env, timeout=120)
    assert done.returncode == -9
    helper = int(pid_file.read_text())
    for _ in range(100):
        if _gone(helper):
            break
        time.sleep(0.1)
    assert _gone(helper)


def test_a_stopped_runs_pictures_print_no_numpy_warning_from_the_helpers(tmp_path):
    """A run that blows up draws its non-finite last frames quietly in its own process; the helpers take the run's
    numpy error state and warning filters along, so that nothing but the run's status reaches the terminal."""
    scene = tmp_path / "b.toml"
    scene.write_text('[scene]\nname = "b"\n[structure]\nbuilder = "beam3d"\nnx = 3\n[analysis]\npart2_start = 1\n'
                     '[impact]\nv0 = 1e308\n[integrator]\nt_end = 0.004\n[output]\nevery = 100\n')
    env = {**os.environ, PROCESSES_VARIABLE: "2"}
    done = subprocess.run([sys.executable, "-m", "tensfem", "--quiet", "run", str(scene), "--out", str(tmp_path / "o")],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 3, done.stderr
    assert "Warning" not in done.stderr + done.stdout, done.stderr
    assert (tmp_path / "o" / "render3d.png").exists() and (tmp_path / "o" / "report.md").exists()


def _draw_in_a_daemon(path: Path) -> None:
    with Painter(("matplotlib",), processes=2) as painter:
        assert painter.processes == 0
        painter.draw(plots.plot_xy, [(np.arange(3.0), np.arange(3.0), "C0-", "y")], path, "x", "y", "t")


def test_a_daemonic_process_draws_its_own_pictures(tmp_path):
    """A run inside a daemonic process (a multiprocessing pool's worker) may not start helpers: it draws itself."""
    ctx = multiprocessing.get_context("spawn")
    p = ctx.Process(target=_draw_in_a_daemon, args=(tmp_path / "d.png",), daemon=True)
    p.start()
    p.join(120)
    assert p.exitcode == 0
    assert (tmp_path / "d.png").exists()


def _draws_for_ever(marker: Path, path: Path) -> None:
    """A picture that, in a helper, begins its temporary file, says so (its pid into ``marker``) and keeps drawing
    for ever (a busy core); in the run's own process it is drawn at once."""
    if multiprocessing.parent_process() is None:
        path.write_text("drawn by the run")
        return
    with atomic_path(path) as tmp:
        tmp.write_text("half a picture")
        marker.write_text(str(os.getpid()))
        while True:
            pass


def _painter_script(tmp_path: Path, body: str) -> subprocess.CompletedProcess[str]:
    """Run ``body`` after a one-helper Painter has begun ``_draws_for_ever`` (its pid in ``helper``) and has a
    second picture queued; a Painter that waits for ever ends at the timeout."""
    script = textwrap.dedent(f"""
        import os, signal, threading, time
        from pathlib import Path
        from tensfem.reports.painter import Painter
        from tests.test_painter import _draws_for_ever, _pid_to

        marker, picture, second = Path({str(tmp_path / "marker")!r}), Path({str(tmp_path / "a.png")!r}), \\
            Path({str(tmp_path / "b.txt")!r})
        painter = Painter(("matplotlib",), processes=1)
        painter.draw(_draws_for_ever, marker, picture)
        painter.draw(_pid_to, second)
        while not marker.exists() or not marker.read_text():
            time.sleep(0.05)
        helper = int(marker.read_text())
    """) + textwrap.dedent(body)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    logs = tmp_path.parent / f"{tmp_path.name}-logs"
    logs.mkdir()
    with (logs / "out").open("w") as out, (logs / "err").open("w") as err:  # files, not pipes the helper holds
        try:
            code = subprocess.run([sys.executable, "-c", script], cwd=ROOT, env=env, stdout=out, stderr=err,
                                  timeout=120).returncode
        except subprocess.TimeoutExpired:
            code = -1  # the Painter waited for its helper: stop the helper, which would busy a core for ever
            marker = tmp_path / "marker"
            if marker.exists() and marker.read_text():
                with contextlib.suppress(OSError):
                    os.kill(int(marker.read_text()), signal.SIGKILL)
    return subprocess.CompletedProcess([], code, (logs / "out").read_text(), (logs / "err").read_text())


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_a_starved_helper_leaves_its_picture_to_the_run(tmp_path):
    """A helper that gets no CPU while the run waits (stopped here: a loaded machine starves the helpers' low
    priority) costs the run no more than drawing the picture itself: the run draws it, and the queued one, stops
    the helper and removes the temporary file it had begun. Before, the run waited for the helper."""
    done = _painter_script(tmp_path, """
        os.kill(helper, signal.SIGSTOP)
        painter.finish()
        print(helper, os.getpid())
    """)
    assert done.returncode == 0, done.stderr
    helper, run = map(int, done.stdout.split())
    assert (tmp_path / "a.png").read_text() == "drawn by the run"
    assert int((tmp_path / "b.txt").read_text()) == run
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "b.txt", "marker"]  # no ".a.png.*.tmp"
    for _ in range(100):
        if _gone(helper):
            break
        time.sleep(0.1)
    assert _gone(helper)


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_ctrl_c_while_the_run_waits_for_a_busy_helper_ends_it_at_once(tmp_path):
    """Ctrl-C while the run waits for a picture a (busy, not starved) helper is drawing: the run ends now, the
    helper is stopped, and neither its picture nor its temporary file is left. Before, the run waited for the helper
    and a second Ctrl-C hung it at exit."""
    done = _painter_script(tmp_path, """
        signal.signal(signal.SIGINT, signal.default_int_handler)  # a test run behind `&` inherits SIGINT ignored
        threading.Timer(1.0, os.kill, (os.getpid(), signal.SIGINT)).start()
        try:
            painter.finish()
        except KeyboardInterrupt:
            print(helper, "interrupted")
    """)
    assert done.returncode == 0, done.stderr
    helper, word = done.stdout.split()
    assert word == "interrupted"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["marker"]
    for _ in range(100):
        if _gone(int(helper)):
            break
        time.sleep(0.1)
    assert _gone(int(helper))

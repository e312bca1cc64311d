"""Progress reporting: plain lines off a terminal, a tqdm bar on one, nothing with --quiet; -v logs the solvers."""

import io

import pytest

from tensfem import progress
from tensfem.cli import main

from .scenes_helper import SMALL_STRIP, edited_scene


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.fixture(autouse=True)
def _restore(monkeypatch):
    monkeypatch.delenv("TENSFEM_PROGRESS", raising=False)
    yield
    progress.configure("off")


def test_lines_mode_reports_position_elapsed_and_time_left():
    out = io.StringIO()
    progress.configure("auto", interval=0.0, stream=out)  # not a terminal: plain lines
    assert progress.mode() == "lines"
    with progress.task("run x", 2.0, "s") as t:
        t.update_to(0.5)
        t.update_to(1.0, "step 10")
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("run x:  25% (0.5/2 s)") and "left" in lines[0]
    assert "50%" in lines[1] and lines[1].endswith("; step 10")
    assert lines[-1].endswith("— done") and len(lines) == 3


def test_lines_are_throttled_and_a_stopped_task_says_so():
    out = io.StringIO()
    progress.configure("lines", interval=3600.0, stream=out)
    with pytest.raises(KeyboardInterrupt), progress.task("sweep", 10, "runs") as t:
        for _ in range(5):
            t.advance()
        raise KeyboardInterrupt
    lines = out.getvalue().splitlines()
    assert len(lines) == 1 and "50% (5/10 runs)" in lines[0] and "stopped (KeyboardInterrupt)" in lines[0]


def test_bar_on_a_terminal_and_nothing_when_off():
    tty = _Tty()
    progress.configure("auto", stream=tty)
    assert progress.mode() == "bar"
    with progress.task("run y", 1.0, "s") as t:
        t.update_to(0.25)
    assert "run y:" in tty.getvalue() and "|" in tty.getvalue() and "0.25/1 s" in tty.getvalue()
    quiet = io.StringIO()
    progress.configure("off", stream=quiet)
    with progress.task("run z", 1.0, "s") as t:
        t.update_to(1.0)
    assert quiet.getvalue() == ""


def test_environment_overrides_the_mode(monkeypatch):
    progress.configure("lines")
    monkeypatch.setenv("TENSFEM_PROGRESS", "off")
    assert progress.mode() == "off"


def test_cli_run_reports_progress_quiet_silences_it_and_v_logs_the_solver(tmp_path, capsys):
    scene = edited_scene(tmp_path, "strip3x50_v5", {**SMALL_STRIP, "t_end = 0.35": "t_end = 0.005",
                                                    "vtu = true": "vtu = false"})
    assert main(["-v", "run", str(scene), "--out", str(tmp_path / "a"), "--no-plots"]) == 0
    err = capsys.readouterr().err
    assert "run strip3x50_v5: 100% (0.005/0.005 s)" in err and "— done" in err  # stderr is not a terminal here
    assert "simulate: pefrl, dt = " in err and "backend" in err and "member force evaluations per second" in err
    assert main(["--quiet", "run", str(scene), "--out", str(tmp_path / "b"), "--no-plots"]) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and "run strip3x50_v5: reached" in captured.out


def test_quiet_wins_over_the_environment(monkeypatch):
    monkeypatch.setenv("TENSFEM_PROGRESS", "lines")
    progress.configure("off", quiet=True)
    assert progress.mode() == "off"
    progress.configure("off")
    assert progress.mode() == "lines"  # the library's default yields to the environment

"""Ctrl-C during a long dense decomposition (tensfem/interrupt.py): the wait ends at once, not when LAPACK returns,
and the command line then ends its process without waiting for the abandoned call."""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from tensfem.interrupt import INTERRUPTIBLE_SIZE, abandoned, interruptible

from .scenes_helper import ROOT


def test_small_and_large_calls_give_the_direct_results_and_errors():
    rng = np.random.default_rng(0)
    for n in (10, int(np.sqrt(INTERRUPTIBLE_SIZE)) + 1):  # called directly, then on a thread of its own
        A = rng.standard_normal((n, n))
        assert np.array_equal(interruptible(np.linalg.svd, A)[1], np.linalg.svd(A)[1])
        with pytest.raises(np.linalg.LinAlgError):
            interruptible(np.linalg.cholesky, -np.eye(n))
    assert not abandoned()


def _script(body: str) -> subprocess.CompletedProcess[str]:
    head = textwrap.dedent("""
        import os, signal, sys, threading, time
        import numpy as np
        signal.signal(signal.SIGINT, signal.default_int_handler)  # a test run behind `&` inherits SIGINT ignored
    """)
    return subprocess.run([sys.executable, "-c", head + textwrap.dedent(body)], cwd=ROOT, capture_output=True,
                          text=True, timeout=300, env={**os.environ, "PYTHONPATH": str(ROOT)})


def test_ctrl_c_stops_the_wait_for_a_long_svd_and_the_cli_ends_without_it():
    """Ctrl-C half a second into an SVD that takes several seconds: the wait ends while the SVD is still running
    (its thread alive), and the command line's end (``_end_if_abandoned``) leaves with the command's exit code
    instead of waiting for it. Before, the interrupt was handled only when LAPACK returned."""
    done = _script("""
        from tensfem.cli import _end_if_abandoned
        from tensfem.interrupt import abandoned, interruptible

        A = np.random.default_rng(1).standard_normal((3000, 3000))
        threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT)).start()
        try:
            interruptible(np.linalg.svd, A)
            print("finished")
        except KeyboardInterrupt:
            running = [t.name for t in threading.enumerate() if t.name == "tensfem-dense"]
            print("interrupted", running, abandoned(), flush=True)
        _end_if_abandoned(3)
        print("not reached")
    """)
    assert done.returncode == 3, done.stderr
    assert done.stdout.split("\n")[0] == "interrupted ['tensfem-dense'] True"
    assert "not reached" not in done.stdout


def test_analyze_interrupted_in_its_svd_ends_with_the_interrupted_line(tmp_path):
    """`tensfem analyze` of a strip whose equilibrium matrix takes seconds to decompose, interrupted in the SVD:
    exit 3 and the run's one line, no traceback."""
    scene = tmp_path / "strip.toml"
    scene.write_text('[scene]\nname = "s"\n[structure]\nbuilder = "strip2d"\nrows = 8\ncols = 30\n')
    done = _script(f"""
        import subprocess
        proc = subprocess.Popen([sys.executable, "-m", "tensfem", "--quiet", "-v", "analyze", {str(scene)!r},
                                 "--out", {str(tmp_path / "o")!r}], stderr=subprocess.PIPE, text=True,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        seen = []
        for line in proc.stderr:
            seen.append(line)
            if "equilibrium matrix" in line:
                time.sleep(0.5)
                proc.send_signal(signal.SIGINT)
                break
        rest = proc.stderr.read()
        print(proc.wait(), repr("".join(seen) + rest))
    """)
    code, err = done.stdout.split(" ", 1)
    assert code == "3", err
    assert "interrupted" in err and "Traceback" not in err

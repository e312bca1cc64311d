"""Hostile inputs and faults: every one ends in one line and an exit code, never a traceback. Bounded work is
shown by the limits that refuse before any work starts (nesting, dotted keys, sizes, max_steps: their messages are
asserted), never by a wall-clock time, which a loaded machine stretches 2–5×."""

import warnings

import pytest

from tensfem.cli import main

from .scenes_helper import ROOT


def _one_line(capsys, code, argv):
    assert main(argv) == code, argv
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("text,what", [
    ("a = " + "[" * 3000 + "]" * 3000, "nested more than"),
    ("x = {" + "a = {" * 200 + "}" * 201, "nested more than"),
    ("." .join(["k"] * 20000) + " = 1", "dotted parts"),
    ("[" + ".".join(["t"] * 5000) + "]", "dotted parts"),
    ("\x00\xff\xfe binary", "not UTF-8 text"),
    ("[scene\nname = 1", "not valid TOML"),
])
def test_hostile_scene_files(tmp_path, capsys, text, what):
    p = tmp_path / "s.toml"
    p.write_bytes(text.encode("utf-8", "surrogateescape") if "\x00" not in text else b"\x00\xff\xfe binary")
    for argv in (["run", str(p), "--out", str(tmp_path / "o")], ["analyze", str(p), "--out", str(tmp_path / "a")],
                 ["sweep", str(p), "--set", "impact.v0=1,2", "--out", str(tmp_path / "w")]):
        err = _one_line(capsys, 2, argv)
        assert what in err, err
    assert not (tmp_path / "o").exists() and not (tmp_path / "w").exists()


def test_scene_size_limit(tmp_path, capsys, monkeypatch):
    p = tmp_path / "big.toml"
    p.write_text((ROOT / "scenes" / "prism.toml").read_text() + "\n# " + "x" * 5000 + "\n")
    monkeypatch.setenv("TENSFEM_MAX_SCENE_BYTES", "4096")
    err = _one_line(capsys, 2, ["run", str(p), "--out", str(tmp_path / "o")])
    assert "more than the limit of 4096" in err and "TENSFEM_MAX_SCENE_BYTES" in err


@pytest.mark.parametrize("argv,what", [
    (["run", "no/such/scene.toml", "--out", "OUT"], "does not exist"),
    (["run", "prism", "--out", "/dev/null"], "is not a folder"),
    (["fit", "/dev/null", "--x", "a", "--y", "b", "--windows", "0,1", "--out", "OUT"], "CURVE"),
    (["sweep", "prism", "--set", "impact.v0=1", "--out", "OUT", "--workers", "0"], "--workers"),
])
def test_bad_paths_and_values(tmp_path, capsys, argv, what):
    argv = [a.replace("OUT", str(tmp_path / "o")) for a in argv]
    if argv[0] == "sweep":
        argv[1] = str(ROOT / "scenes" / "strip3x50_v5.toml")
    err = _one_line(capsys, 2, argv)
    assert what in err, err


@pytest.mark.parametrize("argv,code,what", [
    (["prism", "--radius", "1e308"], 2, "overflows float64"),
    (["prism", "--height", "1e308"], 2, "overflows float64"),
    (["two-string", "--l0", "1e308"], 2, "overflows float64"),
    (["two-string", "--u-max", "1e308", "--steps", "20"], 0, ""),  # ends with a status on stdout, not an error
    (["two-string", "--k", "1e308", "--steps", "20"], 0, ""),
])
def test_values_near_the_float64_limit_get_one_line_and_no_numpy_warning(tmp_path, capsys, argv, code, what):
    """Coordinates or stiffnesses near 1e308 overflow inside numpy; the user sees one line naming the problem (or
    the run's own status), never numpy's RuntimeWarnings beside it (warnings.simplefilter("always"): pytest would
    otherwise collect them out of sight)."""
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rc = main(["--quiet", *argv, "--no-plots", "--out", str(tmp_path / "o")])
    out, err = capsys.readouterr()
    assert rc in ((code,) if code else (0, 3)), (rc, out, err)
    assert not [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
    assert (len(err.strip().splitlines()) == 1 and what in err) if what else not err.strip(), err


def test_library_errors_are_tensfem_errors():
    import numpy as np

    import tensfem as tf
    from tensfem.builders.strip2d import strip2d
    from tensfem.dynamics import TrussModel, simulate
    from tensfem.linalg import factorize

    s = strip2d(1, 3).structure
    with pytest.raises(tf.ValidationError, match="check"):
        simulate(TrussModel(s), s.nodes, np.zeros_like(s.nodes), 1e-3, check_every=0)
    import scipy.sparse as sp

    for method in ("superlu", "dense"):
        with pytest.raises(tf.SolverError):
            factorize(sp.csc_matrix(np.array([[1.0, 1.0, 0], [1.0, 1.0, 0], [0, 0, 2.0]])), method)


def test_a_run_owns_its_folder(tmp_path, capsys):
    """A live run's lock refuses a second run (naming its PID); a dead run's lock, temporaries and frames of an
    earlier run are cleared by a fresh run."""
    import os

    out = tmp_path / "o"
    out.mkdir()
    (out / ".tensfem.lock").write_text(f"{os.getppid()}\n")  # a live process
    err = _one_line(capsys, 2, ["--quiet", "run", "prism", "--out", str(out), "--no-plots"])
    assert f"in use by another tensfem run (PID {os.getppid()})" in err
    (out / ".tensfem.lock").write_text("999999999\n")  # a dead one
    for junk in ("frames_00099.vtu", "frames.pvd", ".summary.json.abc.tmp"):
        (out / junk).write_text("from an earlier run")
    assert main(["--quiet", "run", "prism", "--out", str(out), "--no-plots"]) == 0
    left = sorted(p.name for p in out.iterdir())
    assert "summary.json" in left and not any(n.startswith((".", "frames")) for n in left), left


@pytest.mark.parametrize("edit,what", [
    ({"t_end = 0.35": "t_end = 1e300"}, "more than max_steps"),
    ({"t_end = 0.35": "t_end = 1e4"}, "more than max_steps"),
    ({"dt = \"auto\"": "dt = 1e-300"}, "more than max_steps"),
    ({"t_end = 0.35": "t_end = 30.0", "every = 100 ": "every = 1 ", "fields = []": 'fields = ["x", "v"]'},
     "recorded frames"),
    ({"prism_step = 0.0025": "prism_step = 1e-7"}, "prism_step: 1e-07 gives 9.5e+06 steps"),
])
def test_runs_that_could_not_finish_are_refused_before_they_start(tmp_path, capsys, edit, what):
    from .scenes_helper import edited_scene

    scene = edited_scene(tmp_path, "chain1d" if "prism_step" in what else "strip3x50_v5", edit)
    err = _one_line(capsys, 2, ["--quiet", "run", str(scene), "--out", str(tmp_path / "o")])
    assert what in err, err


def _cli_argvs():
    from hypothesis import strategies as st

    num = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=32).map(lambda v: f"{v:g}"),
                    st.sampled_from(["0", "-1", "1e308", "abc", "", "0.5", "2", "1e-300"]))
    windows = st.lists(st.sampled_from(["0", "0.05", "0.1", "0.3", "0.5", "0.9", "1.5", "-0.1", "nan", "x"]),
                       min_size=0, max_size=4).map(",".join)
    prism = st.tuples(st.just("prism"), st.sampled_from(["--radius", "--height", "--twist", "--eps-max", "--step",
                                                         "--chain-mass", "--windows", "--n"]),
                      st.one_of(num, windows)).map(lambda t: [t[0], t[1], t[2], "--no-plots"])
    steps = st.one_of(st.sampled_from(["0", "-1", "1e308", "abc", "", "0.5", "nan", "-5"]),
                      st.integers(1, 400).map(str))  # (a large whole number is a long run, not bad input)
    two = st.one_of(
        st.tuples(st.just("two-string"), st.sampled_from(["--prestrain", "--k", "--l0", "--u-max"]), num
                  ).map(lambda t: [t[0], t[1], t[2], "--no-plots", "--steps", "20"]),
        steps.map(lambda v: ["two-string", "--steps", v, "--no-plots"]))
    fit = st.tuples(st.sampled_from(["eps", "force_N", "nope", ""]), st.sampled_from(["eps", "force_N", "x"]),
                    windows).map(lambda t: ["fit", "CURVE", "--x", t[0], "--y", t[1], "--windows", t[2], "--no-plots"])
    run = st.tuples(st.sampled_from(["run", "analyze"]),
                    st.sampled_from(["nosuch", "prism.toml", "/dev/null", "CURVE", "two_string", "/"]),
                    st.sampled_from(["--no-plots", "--resume", "--checkpoint-every=0", "--checkpoint-every=-5"])
                    ).map(lambda t: [t[0], t[1], t[2]] if t[0] == "run" or t[2] == "--no-plots" else [t[0], t[1]])
    return st.one_of(prism, two, fit, run)


def test_hypothesis_over_the_command_line_never_a_traceback():
    """Random arguments to the quick commands: an exit code of 0, 2 or 3 (or argparse's usage error), and no
    traceback."""
    import contextlib
    import io
    import tempfile

    from hypothesis import HealthCheck, given, settings

    with tempfile.TemporaryDirectory() as d:
        curve = f"{d}/curve.csv"
        with open(curve, "w") as fh:
            fh.write("eps,force_N\n" + "".join(f"{e / 100},{(e / 100) ** 2}\n" for e in range(60)))

        @settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
        @given(_cli_argvs())
        def check(argv):
            argv = [a.replace("CURVE", curve) for a in argv] + ["--out", f"{d}/o"]
            err = io.StringIO()
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()), \
                    warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                try:
                    code = main(["--quiet", *argv])
                except SystemExit as exc:  # argparse: usage and one error line
                    code = exc.code
            assert code in (0, 2, 3), (argv, code, err.getvalue())
            assert "Traceback" not in err.getvalue(), (argv, err.getvalue())
            numeric = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
            assert not numeric, (argv, numeric)  # a user would see them on stderr beside the one line

        check()


@pytest.mark.filterwarnings("error::RuntimeWarning")
@pytest.mark.parametrize("kind", ["strip", "beam", "heavy_disc"])
def test_runs_that_blow_up_or_stop_still_write_their_report(tmp_path, capsys, kind):
    """v0 = 1e308 (the state turns non-finite at once) and a 0.5 kg disc crushing the chain: the run stops,
    exits 3, and still writes its summary and report, with whatever plots its data allow, and no numpy warning
    (a user would see it on stderr beside the one-line message)."""
    from .scenes_helper import SMALL_STRIP, edited_scene, small_chain_text

    if kind == "strip":
        scene = edited_scene(tmp_path, "strip3x50_v5", {**SMALL_STRIP, "t_end = 0.35": "t_end = 0.01",
                                                        "v0 = 5.0": "v0 = 1e308", "plots = false": "plots = true"})
    elif kind == "beam":
        scene = tmp_path / "b.toml"
        scene.write_text('[scene]\nname = "b"\n[structure]\nbuilder = "beam3d"\nnx = 3\n[analysis]\npart2_start = 1\n'
                         '[impact]\nv0 = 1e308\n[integrator]\nt_end = 0.004\n[output]\nevery = 100\n')
    else:
        scene = tmp_path / "c.toml"
        scene.write_text(small_chain_text(60, 0.05).replace("disc_mass = 0.02482", "disc_mass = 0.5"))
    out = tmp_path / "o"
    code = main(["--quiet", "run", str(scene), "--out", str(out)])
    s = __import__("json").loads((out / "summary.json").read_text())
    assert code == (0 if s["status"] == 0 else 3) and capsys.readouterr().err == ""
    assert (out / "report.md").exists() and s["message"] in (out / "report.md").read_text()
    if kind != "heavy_disc":
        assert code == 3 and "non-finite" in s["message"]


@pytest.mark.parametrize("structure", ['builder = "beam3d"\nnx = 9223372036854775807',
                                       'builder = "strip2d"\nrows = 3\ncols = 100000000',
                                       'builder = "chain"\nn_discs = 1000000000\nlaw = "p"\n[laws.p]\ntype = "linear"'])
def test_structures_too_large_are_refused_before_they_are_built(tmp_path, capsys, structure):
    p = tmp_path / "big.toml"
    p.write_text(f'[scene]\nname = "big"\n[structure]\n{structure}\n[impact]\nv0 = 1\n[integrator]\nt_end = 0.001\n')
    err = _one_line(capsys, 2, ["--quiet", "run", str(p), "--out", str(tmp_path / "o")])
    assert "more than the limit" in err and "TENSFEM_MAX_MEMBERS" in err, err


def test_a_bad_scheduler_and_a_name_too_long_are_one_line(tmp_path, capsys):
    pytest.importorskip("distributed")
    scene = str(ROOT / "scenes" / "strip3x50_v5.toml")
    err = _one_line(capsys, 2, ["--quiet", "sweep", scene, "--set", "impact.v0=1", "--out", str(tmp_path / "w"),
                                "--scheduler", "nonsense"])
    assert "--scheduler" in err
    err = _one_line(capsys, 2, ["--quiet", "run", "prism", "--out", str(tmp_path / ("x" * 300)), "--no-plots"])
    assert "File name too long" in err, err

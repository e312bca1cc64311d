import json

import numpy as np
import pytest

from tensfem.cli import main
from tensfem.formats.files import read_csv


def test_prism_cli_writes_everything(tmp_path, capsys):
    out = tmp_path / "prism"
    assert main(["prism", "--out", str(out), "--plots"]) == 0
    assert "fits" in capsys.readouterr().out
    curve = read_csv(out / "curve.csv")
    for col in ("eps", "force_N", "twist_deg", "lowest_eigenvalue", "bar_force_N", "cross_cable_force_N",
                "base_cable_force_N", "base_radius_m"):
        assert col in curve
    assert curve["eps"][-1] == pytest.approx(0.95)
    fits = read_csv(out / "fits.csv")  # the numeric columns
    assert fits["eps_lo"].tolist() == [0, 0.05, 0.1, 0.2, 0.3]
    assert np.all(np.abs(fits["n"] - fits["paper_n"]) <= 0.02)
    assert np.all(np.abs(fits["c_N"] / fits["paper_c_N"] - 1) <= 0.03)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == 0 and 0.45 < summary["peak_eps"] < 0.55
    report = (out / "report.md").read_text()
    for png in ("force_fits.png", "force_loglog.png", "twist.png", "member_forces.png", "deformation.png"):
        assert (out / png).stat().st_size > 10_000 and png in report
    assert "Nesterenko" in report and "Sampling sensitivity" in report
    assert not list(out.glob(".*.tmp"))  # no temporary files left behind


def test_prism_cli_draws_figures_only_when_asked(tmp_path, capsys):
    """`tensfem prism` is the quick command (its figures cost more than the rest of it): no PNG unless --plots,
    and a message that says how to get them; --no-plots is still accepted."""
    for argv in (["prism", "--out", str(tmp_path / "a")], ["prism", "--out", str(tmp_path / "b"), "--no-plots"]):
        assert main(argv + ["--eps-max", "0.2", "--windows", "0,0.05,0.1"]) == 0
        assert "no figures (--plots draws them)" in capsys.readouterr().out
    assert not list(tmp_path.rglob("*.png")) and "![" not in (tmp_path / "a" / "report.md").read_text()


def test_fit_cli_on_prism_curve_matches_prism_fits(tmp_path):
    out = tmp_path / "p"
    assert main(["prism", "--out", str(out), "--no-plots"]) == 0
    fo = tmp_path / "f"
    assert main(["fit", str(out / "curve.csv"), "--x", "eps", "--y", "force_N", "--windows",
                 "0,0.05,0.1,0.2,0.3,0.4", "--out", str(fo)]) == 0
    a, b = read_csv(out / "fits.csv"), read_csv(fo / "fits.csv")
    assert np.allclose(a["c_N"], b["c_N"], rtol=1e-10) and np.allclose(a["n"], b["n"], rtol=1e-10)
    assert (fo / "fits.png").exists() and "Log–log regression" in (fo / "report.md").read_text()


@pytest.mark.parametrize("prestrain,direction", [("0", "transverse"), ("0.01", "transverse"),
                                                 ("0.01", "horizontal"), ("0", "horizontal")])
def test_two_string_cli(tmp_path, prestrain, direction):
    out = tmp_path / "ts"
    assert main(["two-string", "--out", str(out), "--prestrain", prestrain, "--direction", direction,
                 "--no-plots"]) == 0
    s = json.loads((out / "summary.json").read_text())
    for key in ("k_N_per_m", "l0_m", "lbar_m", "max_relative_error"):
        assert key in s
    assert s["max_relative_error"] < 1e-9
    c = read_csv(out / "curve.csv")
    u = c["y_m" if direction == "transverse" else "x_m"]
    assert u[0] == 0 and u[-1] >= 0.5 * s["l0_m"] * (1 - 1e-12)
    assert "force_N" in c


def test_statics_convergence_cli(tmp_path):
    out = tmp_path / "c"
    assert main(["statics-convergence", "--out", str(out), "--repeats", "1", "--no-plots"]) == 0
    s = json.loads((out / "convergence.json").read_text())
    for order in s["orders_curve_error_vs_step"].values():
        assert order == pytest.approx(2.0, abs=0.15)


@pytest.mark.parametrize("argv, message", [
    (["fit", "missing.csv", "--x", "a", "--y", "b", "--windows", "0,1"], "CURVE: no such file"),
    (["prism", "--eps-max", "1.5"], "--eps-max: must lie in (0, 1)"),
    (["prism", "--twist", "120"], None),  # a mechanism: must end with a status, not a traceback
])
def test_cli_errors_are_clear(tmp_path, capsys, argv, message):
    argv = [*argv, "--out", str(tmp_path / "o")]
    rc = main(argv)
    err = capsys.readouterr().err
    if message is None:
        assert rc in (0, 2)
    else:
        assert rc == 2 and message in err and "Traceback" not in err


def test_fit_cli_missing_column(tmp_path, capsys):
    f = tmp_path / "c.csv"
    f.write_text("a,b\n0,0\n0.1,1\n0.2,4\n0.3,9\n")
    assert main(["fit", str(f), "--x", "a", "--y", "force", "--windows", "0,0.3", "--out", str(tmp_path)]) == 2
    assert "--y: column 'force' not in" in capsys.readouterr().err
    assert main(["fit", str(f), "--x", "a", "--y", "b", "--windows", "0.3,0", "--out", str(tmp_path / "x")]) == 2
    assert not (tmp_path / "x").exists()  # nothing written for rejected input


def test_argparse_rejects_bad_numbers(capsys):
    with pytest.raises(SystemExit) as e:
        main(["prism", "--out", "x", "--radius", "-1"])
    assert e.value.code == 2 and "must be positive" in capsys.readouterr().err


def test_a_users_own_prism_gets_no_paper_columns(tmp_path):
    out = tmp_path / "mine"
    assert main(["prism", "--out", str(out), "--radius", "0.1", "--height", "0.15", "--eps-max", "0.6",
                 "--step", "0.01", "--no-plots"]) == 0
    fits = read_csv(out / "fits.csv")
    assert "paper_c_N" not in fits and "c_N" in fits
    report = (out / "report.md").read_text()
    assert "paper c" not in report and "paper's values" not in report
    s = json.loads((out / "summary.json").read_text())
    assert s["reference"] == "none" and s["parameters"]["radius_m"] == 0.1
    paper = tmp_path / "paper"
    assert main(["prism", "--out", str(paper), "--no-plots", "--eps-max", "0.6", "--step", "0.005"]) == 0
    assert "paper_c_N" in read_csv(paper / "fits.csv")  # the paper's prism keeps them


def test_output_modes_follow_the_umask(tmp_path):
    """Every file a run writes gets the modes ``open()`` would give it under the user's umask (not mkstemp's 0600)."""
    import os
    import stat

    from .scenes_helper import SMALL_STRIP, edited_scene

    scene = edited_scene(tmp_path, "strip3x50_v5", {**SMALL_STRIP, "t_end = 0.35": "t_end = 0.01",
                                                    "vtu_every = 2000": "vtu_every = 20",
                                                    "plots = false": "snapshots = [0.005]"})
    old = os.umask(0o022)
    try:
        assert main(["--quiet", "run", str(scene), "--out", str(tmp_path / "run")]) == 0
        assert main(["prism", "--out", str(tmp_path / "prism")]) == 0
    finally:
        os.umask(old)
    files = [p for p in tmp_path.rglob("*") if p.is_file() and p.suffix != ".toml"]
    kinds = {p.suffix for p in files}
    assert {".json", ".csv", ".md", ".png", ".vtu", ".pvd"} <= kinds, kinds
    modes = {str(p.relative_to(tmp_path)): oct(stat.S_IMODE(p.stat().st_mode)) for p in files}
    assert set(modes.values()) == {"0o644"}, modes


def test_fit_cli_names_columns_and_units_from_the_csv(tmp_path):
    x = np.linspace(0, 5, 11)
    (tmp_path / "c.csv").write_text("disp_mm,load_kN,eps\n" + "".join(f"{a},{2 * a**2},{a / 10}\n" for a in x))
    out = tmp_path / "f"
    assert main(["fit", str(tmp_path / "c.csv"), "--x", "disp_mm", "--y", "load_kN", "--windows", "0,2,5",
                 "--out", str(out)]) == 0
    fits = read_csv(out / "fits.csv")
    assert {"disp_mm_lo", "disp_mm_hi", "c", "n"} <= set(fits) and "c_N" not in fits
    assert np.allclose(fits["c"], 2.0, rtol=1e-6) and np.allclose(fits["n"], 2.0, rtol=1e-6)
    s = json.loads((out / "summary.json").read_text())
    assert (s["x_unit"], s["y_unit"], s["c_unit"]) == ("mm", "kN", "kN/mm^n")
    report = (out / "report.md").read_text()
    assert "load_kN = c · disp_mmⁿ" in report and "c [kN/mm^n]" in report and " N" not in report.split("##")[1]
    out2 = tmp_path / "g"  # dimensionless x: c takes y's unit and its column y's suffix; --y-unit overrides
    assert main(["fit", str(tmp_path / "c.csv"), "--x", "eps", "--y", "load_kN", "--windows", "0,0.2,0.5",
                 "--out", str(out2), "--no-plots"]) == 0
    assert "c_kN" in read_csv(out2 / "fits.csv")
    assert main(["fit", str(tmp_path / "c.csv"), "--x", "eps", "--y", "load_kN", "--y-unit", "lbf", "--windows",
                 "0,0.2,0.5", "--out", str(tmp_path / "h"), "--no-plots"]) == 0
    assert json.loads((tmp_path / "h" / "summary.json").read_text())["c_unit"] == "lbf"


def test_error_boundary_exit_codes_and_one_line_messages(tmp_path, capsys, monkeypatch):
    """2: bad input or an OS error, 3: a run that did not complete, 1: a bug; always one line, no traceback."""
    from tensfem import cli

    from .scenes_helper import small_chain_text

    (tmp_path / "file").write_text("x")
    for out in (tmp_path / "file", tmp_path / "file" / "sub"):  # --out a file, or below one: refused up front
        assert main(["--quiet", "run", "prism", "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and err.startswith("tensfem run: error: --out:"), err
    chain = tmp_path / "c.toml"  # a run that stops early: exit 3, and its report says why
    chain.write_text(small_chain_text(60, 0.02).replace("v0 = 5.0 ", "v0 = 10.0 "))
    assert main(["--quiet", "run", str(chain), "--out", str(tmp_path / "c")]) == 3
    assert "stopped at t = " in (tmp_path / "c" / "report.md").read_text()
    assert (tmp_path / "c" / "waveplot.png").exists() and capsys.readouterr().err == ""

    def interrupted(a):
        raise KeyboardInterrupt

    def bug(a):
        raise ZeroDivisionError("float division by zero")

    def no_space(a):
        raise OSError(28, "No space left on device", str(tmp_path / "x.csv"))

    for fn, code, text in ((interrupted, 3, "interrupted"), (bug, 1, "internal error (ZeroDivisionError"),
                           (no_space, 2, "No space left on device: ")):
        monkeypatch.setitem(cli.COMMANDS, "scenes", fn)
        assert main(["scenes"]) == code
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and text in err, err
    monkeypatch.setitem(cli.COMMANDS, "scenes", bug)
    with pytest.raises(ZeroDivisionError):  # -v shows the traceback
        main(["-v", "scenes"])


def test_quiet_and_verbose_work_after_the_command_too(tmp_path, capsys):
    from tensfem.cli import _parser

    def parse(argv: list[str]):
        return _parser().parse_args(argv + ["--out", "o"] if argv[0] == "run" else argv[:2] + ["x", "--out", "o"])

    assert parse(["run", "x", "--quiet"]).quiet and parse(["--quiet", "run"]).quiet
    assert not parse(["run", "x"]).quiet and parse(["run", "x"]).verbose == 0
    assert parse(["run", "x", "-vv"]).verbose == 2 and parse(["-v", "run"]).verbose == 1
    assert main(["run", "cable_hysteresis", "--out", str(tmp_path / "b"), "-v"]) == 0
    assert "trace_path" in capsys.readouterr().err


def test_analyze_needs_only_the_structure(tmp_path):
    (tmp_path / "only.toml").write_text('[scene]\nname = "only"\n\n[structure]\nbuilder = "prism"\n')
    assert main(["analyze", str(tmp_path / "only.toml"), "--out", str(tmp_path / "o"), "--no-plots"]) == 0
    import json

    summary = json.loads((tmp_path / "o" / "analysis.json").read_text())
    assert summary["n_self_stress"] == 1 and summary["n_mechanisms"] == 1


def test_out_takes_local_folders_and_file_urls_and_refuses_other_urls(tmp_path, capsys):
    """--out s3://… made run write into a local folder named "s3:" (issue 34); file:// URLs name a local folder;
    a sweep refuses memory://, whose results vanish with its process."""
    assert main(["--quiet", "run", "prism", "--out", f"file://{tmp_path / 'p'}"]) == 0
    assert (tmp_path / "p" / "report.md").is_file()
    for url in ("s3://bucket/x", "memory://x", "nosuchproto://x"):
        with pytest.raises(SystemExit) as exc:
            main(["--quiet", "run", "prism", "--out", url])
        assert exc.value.code == 2
        assert "must be a local folder, got the URL" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--quiet", "sweep", "scenes/prism.toml", "--set", "structure.prestrain=0.001", "--out", "memory://x"])
    assert "memory:// keeps nothing" in capsys.readouterr().err

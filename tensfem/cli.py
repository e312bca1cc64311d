"""Command-line interface: parse, call the library, print. ``tensfem --help`` lists the commands."""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING

from .builders.chain import PAPER_DISC_MASS_KG
from .documents import Document, Value
from .errors import TensfemError, ValidationError

if TYPE_CHECKING:
    from .scene.kinds import AnalysisKind
    from .scene.model import Scene
    from .verification import Case

log = logging.getLogger("tensfem")


def _floats(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not v > 0 or v != v or v == float("inf"):
        raise argparse.ArgumentTypeError(f"must be positive and finite, got {text!r}")
    return v


def _finite(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if v != v or abs(v) == float("inf"):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return v


def _out(text: str) -> Path:
    """A local folder (``file://`` URLs too); other URLs are refused: only ``tensfem sweep`` writes to them."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must name a folder, got an empty string")
    if text.startswith("file://"):
        return Path(text.removeprefix("file://") or ".")
    if "://" in text:
        raise argparse.ArgumentTypeError(f"must be a local folder, got the URL {text!r} (only tensfem sweep writes to "
                                         "fsspec URLs such as s3://…)")
    return Path(text)


def _out_url(text: str) -> str:
    """A sweep's output: a local folder, or an fsspec URL that outlives the process (not ``memory://``)."""
    if text.startswith("memory://"):
        raise argparse.ArgumentTypeError("memory:// keeps nothing once the sweep's process ends; give a folder or a "
                                         "lasting URL (s3://…, gs://…)")
    return str(_out(text)) if "://" not in text or text.startswith("file://") else text


def _steps(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of steps, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be ≥ 1, got {v}")
    return v


def _parser() -> argparse.ArgumentParser:
    from . import __version__

    ap = argparse.ArgumentParser(prog="tensfem", description="Nonlinear mechanics of tensegrity structures.")
    ap.add_argument("--version", action="version", version=f"tensfem {__version__}")
    ap.add_argument("-v", "--verbose", action="count", default=0,
                    help="log what the solvers do (steps chosen, backends, cut-backs, events); -vv: every step")
    ap.add_argument("-q", "--quiet", action="store_true", help="no progress bar or progress lines")
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("prism", help="trace the t-prism force–strain curve and write the fitting report")
    p.add_argument("--out", required=True, type=_out)
    p.add_argument("--n", type=int, default=3, help="bars of the prism (3: t-prism)")
    p.add_argument("--radius", type=_positive, default=5.0e-3, help="base circumradius [m]")
    p.add_argument("--height", type=_positive, default=5.41e-3, help="initial height h0 [m]")
    p.add_argument("--twist", type=_finite, default=None, help="twist angle [deg] (default 90 + 180/n: 150 for "
                                                                "the t-prism, the self-stressed twist)")
    p.add_argument("--eps-max", type=_positive, default=0.95)
    p.add_argument("--step", type=_positive, default=0.0025, help="strain step of the traced curve")
    p.add_argument("--windows", type=_floats, default=[0, 0.05, 0.10, 0.20, 0.30, 0.40])
    p.add_argument("--chain-mass", type=_positive, default=PAPER_DISC_MASS_KG,
                   help="disc mass for the Nesterenko table [kg]")
    p.add_argument("--plots", action=argparse.BooleanOptionalAction, default=False,
                   help="draw the five figures too (they take longer than the rest of the command); the default "
                        "writes the curve, the fits and the report only (`tensfem run prism` draws them as the "
                        "scene asks)")

    t = sub.add_parser("two-string", help="trace the two-string system against its exact law")
    t.add_argument("--out", required=True, type=_out)
    t.add_argument("--prestrain", type=_finite, default=0.0, help="P = (l0 − l̄)/l̄")
    t.add_argument("--direction", choices=["transverse", "horizontal"], default="transverse")
    t.add_argument("--k", type=_positive, default=1000.0, help="string stiffness [N/m]")
    t.add_argument("--l0", type=_positive, default=0.01, help="string length [m]")
    t.add_argument("--u-max", type=_positive, default=None, help="largest displacement [m] (default 0.5 l0)")
    t.add_argument("--steps", type=int, default=200)
    t.add_argument("--no-plots", action="store_true")

    f = sub.add_parser("fit", help="power-law fitting report for any CSV curve")
    f.add_argument("curve", type=Path)
    f.add_argument("--x", required=True)
    f.add_argument("--y", required=True)
    f.add_argument("--windows", type=_floats, required=True)
    f.add_argument("--x-unit", default=None, help="unit of the x column (default: read from its name, e.g. "
                                                  "force_N → N, eps → none)")
    f.add_argument("--y-unit", default=None, help="unit of the y column (default: read from its name)")
    f.add_argument("--out", required=True, type=_out)
    f.add_argument("--no-plots", action="store_true")

    c = sub.add_parser("statics-convergence", help="statics error against step size and run time")
    c.add_argument("--out", required=True, type=_out)
    c.add_argument("--repeats", type=int, default=3)
    c.add_argument("--no-plots", action="store_true")

    r = sub.add_parser("run", help="run a scene file (TOML), or a shipped scene by name, and write what it requests")
    r.add_argument("scene", type=Path, help="a scene file, or the name of a shipped scene (e.g. prism, chain1d)")
    r.add_argument("--out", required=True, type=_out)
    r.add_argument("--no-plots", action="store_true")
    r.add_argument("--checkpoint-every", type=_steps, default=None, metavar="STEPS",
                   help="write DIR/checkpoint.npz every STEPS steps (a multiple of 100)")
    r.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint.npz")

    an = sub.add_parser("analyze", help="self-stress states, mechanisms and prestress stability of a scene's "
                                       "structure")
    an.add_argument("scene", type=Path, help="a scene file, or the name of a shipped scene")
    an.add_argument("--out", required=True, type=_out)
    an.add_argument("--no-plots", action="store_true")

    cv = sub.add_parser("convergence", help="work–precision of the explicit integrators against RK45/DOP853")
    cv.add_argument("--out", required=True, type=_out)
    cv.add_argument("--repeats", type=int, default=3, help="timed runs per point (minimum and maximum reported)")
    cv.add_argument("--no-plots", action="store_true")
    cv.add_argument("--quick", action="store_true", help="smaller chain and shorter sweeps")

    sb = sub.add_parser("stability", help="table of stiff and extreme dynamic cases")
    sb.add_argument("--out", required=True, type=_out)
    sb.add_argument("--quick", action="store_true", help="fewer steps per case")

    w = sub.add_parser("sweep", help="run the Cartesian product of scene settings as Dask tasks")
    w.add_argument("scene", type=Path)
    w.add_argument("--set", dest="settings", action="append", required=True, metavar="SECTION.KEY=V1,V2,…")
    w.add_argument("--out", required=True, type=_out_url,
                   help="a folder, or an fsspec URL (file://, s3://, gs://, memory://)")
    w.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler")
    w.add_argument("--workers", type=int, default=2, help="LocalCluster workers (default 2)")
    w.add_argument("--threads-per-worker", type=int, default=1, help="LocalCluster threads per worker (default 1)")
    w.add_argument("--memory-limit", default=None, help="LocalCluster memory per worker, e.g. 4GB (default: "
                                                        "Dask's share of this machine)")
    w.add_argument("--plot", default=None, help="summary value to plot against the swept parameter")
    w.add_argument("--nesterenko-n", type=float, default=None,
                   help="contact exponent n of the Nesterenko scaling V ∝ v0^((n-1)/(n+1)) drawn on speed sweeps "
                        "(default: 3, the cubic two-string law, for lattices; chains use their own prediction)")

    ex = sub.add_parser("export", help="write a scene's structure as an OpenSees (openseespy) script or a MuJoCo "
                                       "MJCF model")
    ex.add_argument("scene", type=Path, help="a scene file, or the name of a shipped scene")
    ex.add_argument("--to", required=True, choices=("opensees", "mujoco"))
    ex.add_argument("--out", required=True, type=_out, help="the file to write (.py for OpenSees, .xml for MuJoCo)")
    vf = sub.add_parser("verify", help="run the verification catalogue (closed forms and independent references) "
                                       "and write verify.md and verify.json; exit 3 if a case fails")
    vf.add_argument("--out", type=_out, default=Path("verify"), help="folder for the report (default: verify)")
    vf.add_argument("--quick", action="store_true", help="the quick cases only (well under a minute)")
    sub.add_parser("scenes", help="list the shipped scenes (run one by name: tensfem run NAME --out DIR)")
    sub.add_parser("kinds", help="list the kinds of analysis a scene's [analysis] type may name (plug-ins too)")

    d = sub.add_parser("demo", help="the main job: every static report into one folder")
    d.add_argument("--out", type=Path, default=Path("out"))
    for each in sub.choices.values():  # -v and --quiet after the command's name too (given there, they count)
        each.add_argument("-v", "--verbose", action="count", default=argparse.SUPPRESS,
                          help="as before the command: log what the solvers do; -vv: every step")
        each.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                          help="no progress bar or progress lines")
    return ap


def _shipped_data(name: str) -> tuple[Document, str]:
    import tomllib

    from .scene.model import shipped_scene

    path = shipped_scene(name)
    return tomllib.loads(path.read_text(encoding="utf-8")), str(path)


def _run_data(data: Document, source: str, out: Path, plots: bool) -> Document:
    from .runs.runner import run_scene
    from .scene.model import parse_scene

    return dict(run_scene(parse_scene(data, source), out, plots_enabled=plots).summary)


def _completion(summary: Document) -> int:
    """Exit 0 for a path that reached its end, 3 for one that did not (a failed trace)."""
    ok = summary.get("success", summary.get("status", 0) == 0)
    return EXIT_OK if ok else EXIT_INCOMPLETE


def _check_prism_options(a: argparse.Namespace) -> None:
    if a.n < 3:
        raise ValidationError("--n", f"a prism needs 3 bars or more, got {a.n}")
    if not 0 < a.eps_max < 1:
        raise ValidationError("--eps-max", f"must lie in (0, 1), got {a.eps_max!r}")
    if not a.step <= a.eps_max:
        raise ValidationError("--step", f"must not exceed --eps-max = {a.eps_max!r}, got {a.step!r}")
    w = a.windows
    if len(w) < 2 or any(b <= c for c, b in zip(w, w[1:], strict=False)) or w[0] < 0 or w[-1] > a.eps_max:
        raise ValidationError("--windows", f"must be ≥ 2 increasing strains within [0, --eps-max = {a.eps_max:g}], "
                                           f"got {','.join(f'{v:g}' for v in w)}")


def _cmd_prism(a: argparse.Namespace) -> tuple[str, int]:
    """A front end over scenes/prism.toml: the options replace its values (a prism that is not the paper's gets no
    paper columns)."""
    _check_prism_options(a)
    data, source = _shipped_data("prism")
    st = data["structure"]
    twist = a.twist if a.twist is not None else 90.0 + 180.0 / a.n  # the n-prism's self-stressed twist
    mine = {"n": a.n, "radius": a.radius, "height": a.height, "twist_deg": twist}
    if any(st.get(k, v) != v for k, v in mine.items() if k != "n") or a.n != 3:
        data["scene"]["reference"] = "none"
    st.update(mine)
    data["analysis"].update(windows=a.windows, chain_mass=a.chain_mass)
    data["controller"].update(step=a.step, max_step=a.step)
    data["stop"].update(load_factor=a.eps_max, max_steps=int(math.ceil(a.eps_max / a.step * 2)) + 10)
    s = _run_data(data, f"{source} (tensfem prism options)", a.out, a.plots)
    fits = ", ".join(f"[{f['eps_lo']:g},{f['eps_hi']:g}]: c={f['c']:.4g} N n={f['n']:.3f}" for f in s["fits"])
    pictures = " and five figures" if a.plots else "; no figures (--plots draws them)"
    return (f"prism: {s['message']}; peak {s['peak_force_N']:.4g} N at eps={s['peak_eps']:.3g}; "
            f"path {s['wall_s']:.3f} s\n  fits {fits}\n  wrote {a.out}/curve.csv, fits.csv, path.csv, summary.json, "
            f"report.md{pictures}"), _completion(s)


def _cmd_two_string(a: argparse.Namespace) -> tuple[str, int]:
    """A front end over scenes/two_string.toml."""
    if a.steps < 1:
        raise ValidationError("--steps", f"must be ≥ 1, got {a.steps}")
    data, source = _shipped_data("two_string")
    data["structure"].update(k=a.k, l0=a.l0, prestrain=a.prestrain)
    data["prescribed"][0]["pattern"] = a.direction
    u_max = 0.5 * a.l0 if a.u_max is None else a.u_max
    data["controller"].update(step=u_max / a.steps, max_step=u_max / a.steps)
    data["stop"].update(load_factor=u_max, max_steps=2 * a.steps + 10)
    s = _run_data(data, f"{source} (tensfem two-string options)", a.out, not a.no_plots)
    return (f"two-string ({a.direction}, prestrain {a.prestrain:g}): {s['message']}; max relative error "
            f"{s['max_relative_error']:.2e}; wrote {a.out}/curve.csv, path.csv, summary.json, report.md"), \
        _completion(s)


def _cmd_fit(a: argparse.Namespace) -> str:
    import numpy as np

    from .formats.files import read_csv
    from .reports.static import write_fit_report

    if not a.curve.is_file():
        raise ValidationError("CURVE", f"no such file: {a.curve}")
    try:
        data = read_csv(a.curve)
    except (ValueError, IndexError) as exc:
        raise ValidationError("CURVE", f"{a.curve} is not a numeric CSV with one header row ({exc})") from None
    for opt, col in (("--x", a.x), ("--y", a.y)):
        if col not in data:
            raise ValidationError(opt, f"column {col!r} not in {a.curve} (columns: {', '.join(data)})")
    for opt, col in (("--x", a.x), ("--y", a.y)):
        if data[col].dtype.kind != "f":
            raise ValidationError(opt, f"column {col!r} of {a.curve} is not numeric")
    x, y = np.asarray(data[a.x]), np.asarray(data[a.y])
    s = write_fit_report(x, y, a.x, a.y, a.windows, a.out, str(a.curve), plots_enabled=not a.no_plots,
                         x_unit=a.x_unit, y_unit=a.y_unit)
    cu = f" {s['c_unit']}" if s["c_unit"] else ""
    fits = ", ".join(f"[{f['eps_lo']:g},{f['eps_hi']:g}]: c={f['c']:.4g}{cu} n={f['n']:.3f}" for f in s["fits"])
    return f"fit {a.y} = c·{a.x}^n: {fits}; wrote {a.out}/fits.csv, report.md"


def _cmd_statics_convergence(a: argparse.Namespace) -> str:
    from .reports.static import write_statics_convergence

    if a.repeats < 1:
        raise ValidationError("--repeats", f"must be ≥ 1, got {a.repeats}")
    s = write_statics_convergence(a.out, a.repeats, plots_enabled=not a.no_plots)
    orders = ", ".join(f"{k} {v:.2f}" for k, v in s["orders_curve_error_vs_step"].items())
    return f"statics-convergence: orders {orders}; wrote {a.out}/convergence.csv, convergence.json, report.md"


def _cmd_demo(a: argparse.Namespace) -> tuple[str, int]:
    out: Path = a.out
    lines = []
    code = EXIT_OK
    p = _parser()
    for argv in (["prism", "--out", str(out / "prism"), "--plots"],
                 ["two-string", "--out", str(out / "two_string")],
                 ["two-string", "--out", str(out / "two_string_prestressed"), "--prestrain", "0.01"],
                 ["two-string", "--out", str(out / "two_string_horizontal"), "--prestrain", "0.01",
                  "--direction", "horizontal"],
                 ["statics-convergence", "--out", str(out / "statics_convergence"), "--repeats", "2"],
                 ["run", "chain1d", "--out", str(out / "chain1d")],
                 ["run", "strip3x50_v5", "--out", str(out / "strip3x50_v5")],
                 ["stability", "--out", str(out / "stability"), "--quick"]):
        t0 = time.perf_counter()
        result = COMMANDS[argv[0]](p.parse_args(argv))
        text, c = result if isinstance(result, tuple) else (result, EXIT_OK)
        code = max(code, c)
        lines.append(text + f"  [{time.perf_counter() - t0:.1f} s]")
    return "\n".join(lines), code


def _scene_path(arg: Path) -> Path:
    """A scene file, or the name of a shipped scene (``tensfem run prism``)."""
    from .scene.model import SCENES_DIR, shipped_scene

    if arg.is_file() or arg.suffix or not (SCENES_DIR / f"{arg}.toml").is_file():
        return arg
    return shipped_scene(str(arg))


def _cmd_run(a: argparse.Namespace) -> tuple[str, int]:
    from .runs.runner import run_scene
    from .scene.model import load_scene

    scene = load_scene(_scene_path(a.scene))
    s = run_scene(scene, a.out, plots_enabled=not a.no_plots, checkpoint_every=a.checkpoint_every,
                  resume=a.resume).summary
    return _described(scene, scene.kind, s, a.out), _completion(dict(s))


def _described(scene: Scene, kind: AnalysisKind, s: Mapping[str, Value], out: Path) -> str:
    """The kind's own lines about a finished run (its message when it has none), and where it wrote."""
    describe = kind.resolve("describe") if kind.describe is not None else None
    text = describe(scene, s) if describe is not None else str(s.get("message", "done"))
    return f"{'analyze' if kind.name == 'self_stress' else 'run'} {scene.name}: {text}\n  wrote {out}"


def _cmd_analyze(a: argparse.Namespace) -> str:
    from .runs.self_stress import analyze_scene
    from .scene.kinds import analysis_kind
    from .scene.model import known_sections, load_scene, parse_scene, read_scene_data

    path = _scene_path(a.scene)
    data = read_scene_data(path)
    if "analysis" not in data:  # the structure alone (and its laws and supports) is all an analysis needs
        known_sections(str(path), data)  # the other tables are left out, but a typo is not a table of some kind
        structural = {k: v for k, v in data.items() if k in ("scene", "structure", "laws", "support")}
        scene = parse_scene({**structural, "analysis": {"type": "self_stress"}}, str(path))
    else:
        scene = load_scene(path)
    s = analyze_scene(scene, a.out, plots_enabled=not a.no_plots).summary
    return _described(scene, analysis_kind("self_stress"), s, a.out)


def _cmd_convergence(a: argparse.Namespace) -> str:
    from .reports.dynamics import write_convergence

    if a.repeats < 1:
        raise ValidationError("--repeats", f"must be ≥ 1, got {a.repeats}")
    s = write_convergence(a.out, a.repeats, plots_enabled=not a.no_plots, quick=a.quick)
    return ("convergence: fixed-step orders on the smooth case " + ", ".join(f"{k} {v:.2f}" for k, v in
                                                                            s["orders"].items())
            + "; floors " + ", ".join(f"{k} {v:.1g}" for k, v in s["floors"].items()) + f"; wrote {a.out}")


def _cmd_stability(a: argparse.Namespace) -> str:
    from .reports.dynamics import write_stability

    s = write_stability(a.out, quick=a.quick)
    return "stability: " + "; ".join(f"{r['detail']}: {r['outcome']}" for r in s["rows"]) + f"; wrote {a.out}"


def _cmd_sweep(a: argparse.Namespace) -> tuple[str, int]:
    from .campaigns.sweep import run_sweep

    rows = run_sweep(a.scene, a.settings, a.out, a.scheduler, a.workers, a.plot, nesterenko_n=a.nesterenko_n,
                     threads_per_worker=a.threads_per_worker, memory_limit=a.memory_limit)
    failed = [r["folder"] for r in rows if r["run_status"] == "failed"]
    text = f"sweep: {len(rows)} runs" + (f", {len(failed)} failed ({', '.join(failed)})" if failed else "") + \
        f"; wrote {a.out}/results.csv"
    return text, EXIT_INCOMPLETE if failed else EXIT_OK


def _cmd_export(a: argparse.Namespace) -> str:
    from .runs.export import export_scene
    from .scene.model import load_scene

    text = export_scene(load_scene(_scene_path(a.scene)), a.to, a.out)
    return f"{text}\n  wrote {a.out}"


def _cmd_verify(a: argparse.Namespace) -> tuple[str, int]:
    from .formats.files import claimed
    from .progress import task
    from .verification import CATALOGUE, run_catalogue, write_report
    from .verification import cases as _  # noqa: F401  (the catalogue)

    n = sum(c.quick or not a.quick for c in CATALOGUE)
    with claimed(a.out, fresh=False), task("verify", n, "cases") as bar:
        done = [0]

        def tick(c: Case) -> None:
            bar.update_to(done[0], c.name)
            done[0] += 1

        results = run_catalogue(quick=a.quick, progress=tick)
        bar.update_to(n)
        write_report(a.out, results, a.quick)
    failed = [r.case.name for r in results if not r.passed]
    text = (f"verify: {len(results) - len(failed)} of {len(results)} cases passed"
            + (f"; FAILED: {', '.join(failed)}" if failed else "") + f"; wrote {a.out}/verify.md")
    return text, EXIT_INCOMPLETE if failed else EXIT_OK


def _cmd_scenes(a: argparse.Namespace) -> str:
    from .scene.model import SCENES_DIR, shipped_scenes

    rows = shipped_scenes()
    width = max(len(n) for n, _ in rows)
    return "\n".join([f"shipped scenes ({SCENES_DIR}); run one with: tensfem run NAME --out DIR",
                      *(f"  {n:<{width}}  {d}" for n, d in rows)])


def _cmd_kinds(a: argparse.Namespace) -> str:
    from .scene.kinds import analysis_kinds

    kinds = analysis_kinds()
    width = max(len(n) for n in kinds)
    return "\n".join(["kinds of analysis ([analysis] type = NAME):",
                      *(f"  {n:<{width}}  {k.description}" + (f" [{', '.join(k.sections)}]" if k.sections else "")
                        for n, k in kinds.items())])


#: each command returns its report, or (report, exit code)
COMMANDS: dict[str, Callable[[argparse.Namespace], str | tuple[str, int]]] = {
    "sweep": _cmd_sweep, "scenes": _cmd_scenes, "kinds": _cmd_kinds, "run": _cmd_run, "analyze": _cmd_analyze,
    "convergence": _cmd_convergence, "stability": _cmd_stability, "prism": _cmd_prism,
    "two-string": _cmd_two_string, "fit": _cmd_fit, "statics-convergence": _cmd_statics_convergence,
    "demo": _cmd_demo, "verify": _cmd_verify, "export": _cmd_export}


def _logging(verbose: int) -> None:
    level = logging.DEBUG if verbose >= 2 else logging.INFO if verbose else logging.WARNING
    logging.basicConfig(level=level, format="%(name)s: %(message)s", force=True)
    # Dask's own loggers are levelled where Dask is imported (io/sweep.py): its import resets them


#: exit codes: 0 done, 1 a bug in tensfem, 2 bad input or an OS error, 3 a run that did not complete
EXIT_OK, EXIT_BUG, EXIT_INPUT, EXIT_INCOMPLETE = 0, 1, 2, 3


def _os_error(exc: OSError) -> str:
    where = f": {exc.filename}" if exc.filename else ""
    return f"{exc.strerror or exc}{where}"


def _claim(out: Path) -> None:
    """The output folder is a writable folder, or can be created, before any work starts (nothing is created
    here: rejected input leaves no folder behind)."""
    if out.exists() and not out.is_dir():
        raise ValidationError("--out", f"{out} exists and is not a folder")
    top = out.absolute()
    while not top.exists():
        top = top.parent
    if not top.is_dir():
        raise ValidationError("--out", f"cannot create {out}: {top} is not a folder")
    if not os.access(top, os.W_OK | os.X_OK):
        raise ValidationError("--out", f"{top} is not writable" if top == out.absolute() else
                              f"cannot create {out}: {top} is not writable")


def _quiet_numerics(verbose: int) -> contextlib.AbstractContextManager[object]:
    """numpy's overflow, invalid-value and division warnings off (unless -v): every solver checks its values for
    finiteness and stops with a message saying where and why; the warning printed beside that message would be a
    second, less clear report of the same fault (e.g. ``two-string --u-max 1e308``)."""
    import numpy as np

    return contextlib.nullcontext() if verbose else np.errstate(over="ignore", invalid="ignore", divide="ignore")


def _run_command(args: argparse.Namespace) -> int:
    """Run one command inside the error boundary: one line on stderr and an exit code for every failure a user can
    cause or meet (the traceback only with -v)."""
    name = args.command
    try:
        out = getattr(args, "out", None)
        if out is not None and "://" not in str(out):
            _claim(Path(out))
        with _quiet_numerics(args.verbose):
            result = COMMANDS[name](args)
        text, code = result if isinstance(result, tuple) else (result, EXIT_OK)
        print(text, flush=True)
        return code
    except TensfemError as exc:
        print(f"tensfem {name}: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print(f"tensfem {name}: interrupted; the files written so far are complete (written atomically), and a "
              "run with --checkpoint-every continues with --resume", file=sys.stderr)
        return EXIT_INCOMPLETE
    except BrokenPipeError:  # the reader went away (e.g. `| head`): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except OSError as exc:
        if args.verbose:
            raise
        print(f"tensfem {name}: error: {_os_error(exc)}", file=sys.stderr)
        return EXIT_INPUT
    except MemoryError:
        print(f"tensfem {name}: error: out of memory; try a smaller structure or fewer recorded fields",
              file=sys.stderr)
        return EXIT_INPUT
    except Exception as exc:
        if args.verbose:
            raise
        print(f"tensfem {name}: internal error ({type(exc).__name__}: {exc}); this is a bug in tensfem — rerun "
              "with -v for the traceback and report it", file=sys.stderr)
        return EXIT_BUG


def _terminate_as_interrupt() -> None:
    """SIGTERM (a batch system's stop) ends a run as Ctrl-C does: one line, exit 3, the last checkpoint kept."""
    import signal
    import threading

    def stop(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, stop)


def main(argv: Sequence[str] | None = None) -> int:
    from . import progress

    ap = _parser()
    args = ap.parse_args(argv)
    _logging(args.verbose)
    progress.configure("off" if args.quiet else "auto", quiet=args.quiet)
    _terminate_as_interrupt()
    try:
        with progress.logging_to_bar():
            code = _run_command(args)
    finally:
        progress.configure("off")
    _end_if_abandoned(code)
    return code


def _end_if_abandoned(code: int) -> None:
    """An interrupted command that left a dense decomposition running (:func:`tensfem.interrupt.interruptible`)
    ends here, its line printed and its files written: the interpreter's teardown would wait for LAPACK's threads
    to finish the abandoned call, tens of seconds for a large structure."""
    from .interrupt import abandoned

    if abandoned():
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)


if __name__ == "__main__":
    sys.exit(main())

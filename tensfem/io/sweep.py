"""``tensfem sweep``: the Cartesian product of scene settings as Dask tasks.

Every variant is validated before any work starts; each run writes into its own folder and a run whose
``summary.json`` exists is skipped, so re-running a sweep only does what is missing. A
``distributed.LocalCluster`` on this machine is used by default, an existing cluster when its scheduler address
is given.
"""

from __future__ import annotations

import copy
import itertools
import logging
import math
import re
import tomllib
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ValidationError
from ..progress import task
from .extras import require
from .files import write_csv, write_json
from .report import axis_label
from .scene import parse_scene

__all__ = ["parse_settings", "run_sweep"]


def _value(text: str) -> Any:
    t = text.strip()
    if t.lower() in ("true", "false"):
        return t.lower() == "true"
    try:
        return int(t)
    except ValueError:
        pass
    try:
        return float(t)
    except ValueError:
        return t


def parse_settings(items: Sequence[str]) -> list[tuple[str, str, list[Any]]]:
    """``section.key=v1,v2,…`` (or a deeper path, ``laws.prism.eps_cut=…``) → (section path, key, values)."""
    out = []
    for item in items:
        m = re.fullmatch(r"\s*([A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*)\.([A-Za-z_]\w*)\s*=\s*(.+)", item)
        if not m:
            raise ValidationError("--set", f"expected section.key=v1,v2,…, got {item!r}")
        values = [_value(v) for v in m.group(3).split(",") if v.strip()]
        if not values:
            raise ValidationError("--set", f"no values in {item!r}")
        out.append((m.group(1), m.group(2), values))
    return out


def _table(d: dict[str, Any], path: str) -> dict[str, Any]:
    """The (nested) table ``a.b`` of a scene mapping, created when missing."""
    for part in path.split("."):
        d = d.setdefault(part, {})
        if not isinstance(d, dict):
            raise ValidationError("--set", f"{path!r} is not a table of the scene")
    return d


def _slug(v: Any) -> str:
    return re.sub(r"[^A-Za-z0-9.+-]", "_", str(v)).replace(".", "p")


def _run_one(data: dict[str, Any], source: str, out: str) -> dict[str, Any]:
    """One variant (a top-level function, so that Dask workers can import it)."""
    from .runner import run_scene

    return run_scene(parse_scene(data, source), out, plots_enabled=False)


Variant = tuple[dict[str, Any], dict[str, Any], Path]  # swept values, scene data, run folder


def _load_base(scene_path: str | Path) -> tuple[Path, dict[str, Any]]:
    p = Path(scene_path)
    if not p.is_file():
        raise ValidationError(str(p), "does not exist")
    try:
        return p, tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ValidationError(str(p), f"not valid TOML: {exc}") from None


def _variants(p: Path, base: dict[str, Any], sets: list[tuple[str, str, list[Any]]], out: Path) -> list[Variant]:
    """Every combination of the swept values, each validated as a scene before any work starts."""
    variants = []
    for combo in itertools.product(*[vals for _, _, vals in sets]):
        d = copy.deepcopy(base)
        name = []
        for (sec, key, _), val in zip(sets, combo, strict=True):
            _table(d, sec)[key] = val
            name.append(f"{sec}.{key}={_slug(val)}")
        parse_scene(d, f"{p} [{', '.join(name)}]")
        folder = out / ("run_" + "_".join(f"{key}-{_slug(val)}" for (_, key, _), val in zip(sets, combo,
                                                                                              strict=True)))
        variants.append((dict(zip([f"{s}.{k}" for s, k, _ in sets], combo, strict=True)), d, folder))
    return variants


def _run_variants(p: Path, todo: list[Variant], scheduler: str | None, n_workers: int,
                  progress: Callable[[int, int, str], None] | None) -> None:
    from distributed import Client, LocalCluster, as_completed

    # Dask configures its own loggers on import (INFO); keep them to warnings unless tensfem logs at INFO (-v)
    verbose = logging.getLogger("tensfem").getEffectiveLevel() <= logging.INFO
    for name in ("distributed", "distributed.scheduler", "distributed.nanny", "distributed.core",
                 "distributed.http.proxy", "distributed.worker"):
        logging.getLogger(name).setLevel(logging.INFO if verbose else logging.ERROR)
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.INFO if verbose else logging.ERROR)
        client = Client(cluster)
    try:
        futures = {client.submit(_run_one, d, str(p), str(f), pure=False): f for _, d, f in todo}
        with task(f"sweep {p.stem}", len(todo), "runs") as bar:
            for i, fut in enumerate(as_completed(futures), 1):
                fut.result()  # re-raises a worker's error here
                bar.advance(1, futures[fut].name)
                if progress:
                    progress(i, len(todo), futures[fut].name)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


#: axis labels of the scene settings most often swept (others are shown by their key)
SETTING_LABELS = {"impact.v0": "impact speed v0 [m/s]", "integrator.dt": "time step dt [s]",
                  "integrator.safety": "time step / critical step", "integrator.t_end": "end time [s]",
                  "structure.prestrain": "cable prestrain", "structure.precompression": "precompression ε0",
                  "structure.disc_mass": "disc mass [kg]", "structure.cols": "columns", "structure.rows": "rows",
                  "structure.nx": "cells along x"}


def _rows(variants: list[Variant]) -> list[dict[str, Any]]:
    import json

    rows = []
    for params, _, f in variants:
        s = json.loads((f / "summary.json").read_text())
        row = dict(params)
        row.update({k: v for k, v in s.items() if isinstance(v, (int, float)) and not isinstance(v, bool)})
        row["folder"] = f.name
        rows.append(row)
    return rows


def _plot(p: Path, base: dict[str, Any], variants: list[Variant], rows: list[dict[str, Any]], xname: str, yk: str,
          out: Path, nesterenko_n: float | None, info: dict[str, Any]) -> None:
    if not all(isinstance(r[xname], (int, float)) for r in rows):
        return
    x = np.array([r[xname] for r in rows], dtype=float)
    order = np.argsort(x)
    y = np.array([r.get(yk, float("nan")) for r in rows], dtype=float)
    series = [(x[order], y[order], "o-", f"tensfem ({yk})")]
    if xname == "impact.v0" and (yk.endswith("speed_mean_m_per_s") or yk == "wave_speed_m_per_s"):
        over, series_n = _nesterenko_overlay(base, variants, x, y, nesterenko_n)
        info["nesterenko"] = over
        series += series_n
    from . import plots

    plots.plot_xy(series, out / "sweep.png", SETTING_LABELS.get(xname, xname), axis_label(yk),
                  f"{p.name} swept over {xname} ({len(rows)} runs)")


def run_sweep(scene_path: str | Path, settings: Sequence[str], out: str | Path, scheduler: str | None = None,
              n_workers: int = 2, plot_key: str | None = None,
              progress: Callable[[int, int, str], None] | None = None,
              nesterenko_n: float | None = None) -> list[dict[str, Any]]:
    """Run the Cartesian product of ``settings`` ("section.key=v1,v2,…") of a scene as Dask tasks.

    Writes ``results.csv``, ``sweep.json`` and, for one numeric swept parameter, ``sweep.png``: the plotted
    summary value against it. When that value is a wave speed and the parameter the impact speed, the plot adds
    the Nesterenko scaling V ∝ v0^((n−1)/(n+1)) (``nesterenko_n``; default n = 3, the cubic law of the
    two-string interlock, for lattices, and the chain's own per-run V_s prediction for chains) and a power-law
    fit with the n it implies; both go to ``sweep.json`` under "nesterenko".
    """
    if nesterenko_n is not None and not (math.isfinite(nesterenko_n) and nesterenko_n > 1):
        raise ValidationError("--nesterenko-n", f"must be a number > 1, got {nesterenko_n!r}")
    p, base = _load_base(scene_path)
    sets = parse_settings(settings)
    require("distributed", "tensfem sweep (Dask)")
    out = Path(out)
    variants = _variants(p, base, sets, out)
    todo = [v for v in variants if not (v[2] / "summary.json").exists()]
    if todo:
        _run_variants(p, todo, scheduler, n_workers, progress)
    rows = _rows(variants)
    keys = list(dict.fromkeys(k for r in rows for k in r))
    write_csv(out / "results.csv", {k: [r.get(k, float("nan")) for r in rows] for k in keys},
              comment=f"sweep of {p} over {', '.join(s + '.' + k for s, k, _ in sets)}; SI units")
    yk = plot_key or next((k for k in ("ccw_speed_mean_m_per_s", "wave_speed_m_per_s") if k in keys), None)
    info: dict[str, Any] = {"scene": str(p), "settings": list(settings), "runs": rows}
    if yk and len(sets) == 1:
        _plot(p, base, variants, rows, f"{sets[0][0]}.{sets[0][1]}", yk, out, nesterenko_n, info)
    write_json(out / "sweep.json", info)
    return rows


def _nesterenko_overlay(base: Mapping[str, Any], variants: Sequence[tuple[Any, Any, Path]], x: np.ndarray,
                        y: np.ndarray, n_given: float | None
                        ) -> tuple[dict[str, Any], list[tuple[np.ndarray, np.ndarray, str, str]]]:
    """Power-law fit of the speeds and the Nesterenko scaling through the fastest run (see :func:`run_sweep`)."""
    import json

    from ..analysis.nesterenko import exponent_from_speed_slope, speed_exponent

    ok = np.isfinite(y) & (y > 0) & (x > 0)
    over: dict[str, Any] = {}
    series: list[tuple[np.ndarray, np.ndarray, str, str]] = []
    grid = np.linspace(x[ok].min(), x[ok].max(), 50) if ok.sum() >= 2 else np.array([])
    if ok.sum() >= 2:
        beta, logA = np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)
        over["fit"] = {"exponent": float(beta), "prefactor": float(np.exp(logA))}
        try:
            over["fit"]["implied_n"] = exponent_from_speed_slope(float(beta))
        except ValidationError:
            over["fit"]["implied_n"] = None
        n_txt = f", n = {over['fit']['implied_n']:.2f}" if over["fit"]["implied_n"] else ""
        series.append((grid, np.exp(logA) * grid ** beta, "k:", f"fit V ∝ v0^{beta:.3f}{n_txt}"))
    st = base.get("structure", {})
    kind = st.get("builder") if isinstance(st, dict) else None
    if kind == "chain" and n_given is None:
        pred = []
        for _, _, folder in variants:
            ns = json.loads((folder / "summary.json").read_text()).get("nesterenko", {})
            wr = [w for w in ns.get("windows", []) if w.get("wave_range") and "V_s_m_per_s" in w]
            pred.append(wr[0]["V_s_m_per_s"] if wr else float("nan"))
        pr = np.array(pred)
        over["chain_prediction_m_per_s"] = [float(v) for v in pr]
        order = np.argsort(x)
        series.append((x[order], pr[order], "s--", "Nesterenko V_s (fit on the wave's strain range)"))
    elif ok.any():
        n = 3.0 if n_given is None else float(n_given)
        beta_n = speed_exponent(n)
        i = int(np.argmax(np.where(ok, x, -np.inf)))
        over["scaling"] = {"n": n, "exponent": beta_n, "anchor": [float(x[i]), float(y[i])],
                           "n_source": "given" if n_given is not None else "cubic two-string law (paper Sect. 2.2)"}
        if grid.size:
            series.append((grid, y[i] * (grid / x[i]) ** beta_n, "--",
                           f"Nesterenko V ∝ v0^{beta_n:.3f} (n = {n:g}) through the fastest run"))
    return over, series

"""``tensfem sweep``: the Cartesian product of scene settings as Dask tasks.

Every variant is validated before any work starts and keyed by its content (the sha256 of its scene and the
tensfem version), which also names its folder, so two variants never share one. Each task runs its scene in a
scratch folder of its worker, copies the run into the output store (a local folder or an fsspec URL: the workers
need no disk in common with the client) and returns its summary — or its error — to the client, which builds
``results.csv``, ``sweep.json`` and the plot from what came back. A variant whose folder in the store holds a
``done.json`` with its key is reused; runs of an earlier version of the scene are reported as stale and run
again under the new key; a failing variant is a failed row while the others complete.

A ``distributed.LocalCluster`` on this machine is used by default (``n_workers``, ``threads_per_worker``,
``memory_limit``), an existing cluster when its scheduler address is given. Each task carries its expected memory
and time (estimated from the structure and the step count before the run) as Dask annotations, and on the local
cluster its memory as a worker resource, so two large runs do not share a small worker.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import logging
import math
import os
import re
import tempfile
from collections.abc import Callable, Hashable, Mapping, Sequence
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..documents import Document, Value
from ..errors import ValidationError
from ..formats.files import claimed, write_csv, write_json
from ..formats.store import Store

if TYPE_CHECKING:
    from distributed import Client, LocalCluster
from ..progress import task
from ..reports.markdown import axis_label
from ..runs.extras import require
from ..scene.model import Scene, parse_scene, read_scene_data

__all__ = ["Cluster", "Variant", "content_key", "parse_settings", "run_sweep"]

log = logging.getLogger(__name__)


def _value(text: str) -> bool | int | float | str:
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


#: the most variants one sweep takes (a 1000 × 1000 product ran for ever, issue 34)
MAX_VARIANTS = 10_000
#: local worker threads allowed per core (``--workers 100`` on two cores never finished starting)
LOCAL_OVERSUBSCRIPTION = 4


def parse_settings(items: Sequence[str]) -> list[tuple[str, str, list[Value]]]:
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
    n = math.prod(len(v) for _, _, v in out)
    if n > MAX_VARIANTS:  # (before the duplicates: a list too long is refused at once)
        raise ValidationError("--set", f"the product has {n} variants, above the {MAX_VARIANTS} one sweep takes; "
                                       "split it into several sweeps")
    for section, key, values in out:
        seen: set[tuple[str, Hashable]] = set()
        for v in values:
            if _identity(v) in seen:
                raise ValidationError("--set", f"{section}.{key} lists {v!r} twice (two rows of one run)")
            seen.add(_identity(v))
    return out


def _identity(v: Value) -> tuple[str, Hashable]:
    """What makes two swept values one (1 and 1.0 are one value; True is not 1)."""
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return ("number", float(v))
    return (type(v).__name__, v if isinstance(v, (str, bool, int, float)) else repr(v))


def _table(d: Document, path: str) -> Document:
    """The (nested) table ``a.b`` of a scene mapping, created when missing."""
    for part in path.split("."):
        d = d.setdefault(part, {})
        if not isinstance(d, dict):
            raise ValidationError("--set", f"{path!r} is not a table of the scene")
    return d


def _slug(v: Value) -> str:
    return re.sub(r"[^A-Za-z0-9.+-]", "_", str(v)).replace(".", "p")


@dataclass
class Variant:
    """One combination of the swept values: its scene data, content key and folder in the store."""

    params: Document
    data: Document
    key: str
    folder: str
    source: str
    estimate: dict[str, float] = field(default_factory=dict)


def content_key(data: Mapping[str, Value]) -> str:
    """sha256 of the scene (canonical JSON) and the tensfem version: equal keys, equal runs."""
    from .. import __version__

    text = json.dumps({"scene": data, "tensfem": __version__}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _load_base(scene_path: str | Path) -> tuple[Path, Document]:
    """The scene's data, a structure file relative to the scene made absolute: the variants are parsed without the
    scene's folder (a sweep from another folder refused what ``run`` accepts, issue 34)."""
    p = Path(scene_path)
    data = read_scene_data(p)
    st = data.get("structure")
    if isinstance(st, dict) and isinstance(st.get("file"), str) and not Path(st["file"]).is_absolute():
        st["file"] = str((p.parent / st["file"]).resolve())
    return p, data


def _variants(p: Path, base: Document, sets: list[tuple[str, str, list[Value]]]) -> list[Variant]:
    """Every combination of the swept values, each validated as a scene before any work starts."""
    variants = []
    for combo in itertools.product(*[vals for _, _, vals in sets]):
        d = copy.deepcopy(base)
        name = []
        for (sec, key, _), val in zip(sets, combo, strict=True):
            _table(d, sec)[key] = val
            name.append(f"{sec}.{key}={val!r}")
        source = f"{p} [{', '.join(name)}]"
        scene = parse_scene(d, source)
        key = content_key(d)
        folder = "run_" + "_".join(f"{k}-{_slug(v)}" for (_, k, _), v in zip(sets, combo, strict=True)) + \
            f"_{key[:10]}"
        variants.append(Variant(dict(zip([f"{s}.{k}" for s, k, _ in sets], combo, strict=True)), d, key, folder,
                                source, _estimate(scene)))
    return variants


def _estimate(scene: Scene) -> dict[str, float]:
    """Expected memory [bytes] and time [s] of a run, from its kind's estimate (before the run); 0 (no constraint
    on the scheduler) when the kind gives none."""
    from ..scene.compose import compose

    if scene.kind.estimate is None:
        return {"memory": 0.0, "seconds": 0.0}
    return dict(scene.kind.resolve("estimate")(compose(scene)))


def _run_variant(data: Document, source: str, store_url: str, folder: str, key: str) -> Document:
    """One variant on a worker (a top-level function, so that Dask workers can import it): run in a scratch
    folder, copy the run into the store, mark it done with its key; returns the summary, or the error."""
    from ..runs.runner import run_scene

    with tempfile.TemporaryDirectory(prefix="tensfem-run-") as tmp:
        try:
            summary = dict(run_scene(parse_scene(data, source), tmp, plots_enabled=False).summary)
        except Exception as exc:  # a failed variant is a result: it becomes a failed row
            return {"status": "failed", "error": f"{type(exc).__name__}: {exc}", "summary": {}}
        store = Store(store_url)
        store.put_folder(Path(tmp), folder)
        store.write_bytes(f"{folder}/done.json", json.dumps({"key": key, "status": summary["status"]}).encode())
    return {"status": "ok" if summary.get("status", 0) == 0 else "incomplete", "error": "", "summary": summary}


def _quiet_dask() -> bool:
    """Dask configures its own loggers on import (INFO); keep them to errors unless tensfem logs at INFO (-v)."""
    verbose = logging.getLogger("tensfem").getEffectiveLevel() <= logging.INFO
    for name in ("distributed", "distributed.scheduler", "distributed.nanny", "distributed.core",
                 "distributed.http.proxy", "distributed.worker"):
        logging.getLogger(name).setLevel(logging.INFO if verbose else logging.ERROR)
    return verbose


@dataclass(frozen=True)
class Cluster:
    """Where the tasks run: an existing scheduler, or a LocalCluster of this size."""

    scheduler: str | None = None
    n_workers: int = 2
    threads_per_worker: int = 1
    memory_limit: str | float | None = None
    processes: bool = True


def _client(cl: Cluster) -> tuple[Client, LocalCluster | None, float | None]:
    from dask.utils import parse_bytes
    from distributed import Client, LocalCluster

    verbose = _quiet_dask()
    if cl.scheduler:
        try:
            return Client(cl.scheduler, timeout="10s"), None, None
        except (ValueError, OSError, TimeoutError) as exc:
            raise ValidationError("--scheduler", f"cannot reach a Dask scheduler at {cl.scheduler!r} within 10 s "
                                                 f"({type(exc).__name__}: {exc})") from None
    try:
        limit = (parse_bytes(cl.memory_limit) if isinstance(cl.memory_limit, str) else cl.memory_limit)
    except ValueError:
        raise ValidationError("--memory-limit", f"cannot read {cl.memory_limit!r} as a size; give e.g. 4GB or "
                                                "500MB") from None
    kw: dict[str, float] = {"memory_limit": limit} if limit else {}
    cluster = LocalCluster(n_workers=cl.n_workers, threads_per_worker=cl.threads_per_worker, processes=cl.processes,
                           dashboard_address=None, silence_logs=logging.INFO if verbose else logging.ERROR,
                           resources={"memory": float(limit)} if limit else None, **kw)
    return Client(cluster), cluster, float(limit) if limit else None


def _run_variants(p: Path, todo: list[Variant], store: Store, cl: Cluster,
                  progress: Callable[[int, int, str], None] | None) -> dict[str, Document]:
    """Submit every variant, collect what comes back (keyed by folder)."""
    import dask
    from distributed import as_completed

    environ = dict(os.environ)  # a Nanny sets its workers' variables in this process's environment before spawning
    client, cluster, limit = _client(cl)
    results: dict[str, Document] = {}
    try:
        futures = {}
        for v in todo:
            res = {"resources": {"memory": min(v.estimate["memory"], limit)}} if limit else {}
            with dask.annotate(expected_memory=v.estimate["memory"], expected_seconds=v.estimate["seconds"]):
                fut = client.submit(_run_variant, v.data, v.source, store.url, v.folder, v.key, pure=False,
                                    key=f"tensfem-{v.folder}", **res)
            futures[fut] = v
        with task(f"sweep {p.stem}", len(todo), "runs") as bar:
            for i, fut in enumerate(as_completed(futures), 1):
                v = futures[fut]
                try:
                    results[v.folder] = fut.result()
                except Exception as exc:  # the worker itself failed (killed, lost): a failed row
                    results[v.folder] = {"status": "failed", "error": f"{type(exc).__name__}: {exc}", "summary": {}}
                bar.advance(1, f"{v.folder}: {results[v.folder]['status']}")
                if progress:
                    progress(i, len(todo), v.folder)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
        _restore(environ)
    return results


def _restore(environ: dict[str, str]) -> None:
    """Put this process's environment back as it was before the cluster: Dask's Nanny leaves its workers' settings
    in it (OMP_NUM_THREADS=1, MKL_NUM_THREADS=1, OPENBLAS_NUM_THREADS=1, PYTHONHASHSEED, MALLOC_TRIM_THRESHOLD_;
    dask/distributed#6749), so that every process started after a sweep (a run, a notebook's next subprocess)
    would take one BLAS thread and a fixed hash seed."""
    for key in set(os.environ) - set(environ):
        del os.environ[key]
    for key, value in environ.items():
        if os.environ.get(key) != value:
            os.environ[key] = value


def _done(store: Store, variants: list[Variant]) -> tuple[dict[str, Document], list[str]]:
    """Variants already complete in the store (their done.json carries their key), and stale folders: runs of the
    same swept values under another key (an edited scene or another tensfem version)."""
    done: dict[str, Document] = {}
    mine = {v.folder for v in variants}
    existing = store.folders()
    stale = sorted(f for f in existing if f not in mine and any(f.rsplit("_", 1)[0] == v.folder.rsplit("_", 1)[0]
                                                                 for v in variants))
    for v in variants:
        if v.folder in existing:
            mark = store.read_json(f"{v.folder}/done.json")
            summary = store.read_json(f"{v.folder}/summary.json")
            if mark and mark.get("key") == v.key and summary is not None:
                done[v.folder] = {"status": "ok" if summary.get("status", 0) == 0 else "incomplete",
                                  "error": "", "summary": summary, "reused": True}
    return done, stale


def _rows(variants: list[Variant], results: Mapping[str, Mapping[str, Value]]) -> list[Document]:
    rows = []
    for v in variants:
        r = results[v.folder]
        row: Document = dict(v.params)
        row["run_status"] = r["status"]
        row.update({k: val for k, val in r["summary"].items() if isinstance(val, (int, float))
                    and not isinstance(val, bool)})
        row["folder"] = v.folder
        row["error"] = r["error"]
        rows.append(row)
    return rows


#: axis labels of the scene settings most often swept (others are shown by their key)
SETTING_LABELS = {"impact.v0": "impact speed v0 [m/s]", "integrator.dt": "time step dt [s]",
                  "integrator.safety": "time step / critical step", "integrator.t_end": "end time [s]",
                  "structure.prestrain": "cable prestrain", "structure.precompression": "precompression ε0",
                  "structure.disc_mass": "disc mass [kg]", "structure.cols": "columns", "structure.rows": "rows",
                  "structure.nx": "cells along x"}


def _plot(p: Path, base: Document, summaries: list[Mapping[str, Value]], rows: list[Document], xname: str,
          yk: str, out: Path, nesterenko_n: float | None, info: Document) -> None:
    if not all(isinstance(r[xname], (int, float)) for r in rows):
        return
    x = np.array([r[xname] for r in rows], dtype=float)
    order = np.argsort(x)
    y = np.array([r.get(yk, float("nan")) for r in rows], dtype=float)
    series = [(x[order], y[order], "o-", f"tensfem ({yk})")]
    if xname == "impact.v0" and (yk.endswith("speed_mean_m_per_s") or yk == "wave_speed_m_per_s"):
        over, series_n = _nesterenko_overlay(base, summaries, x, y, nesterenko_n)
        info["nesterenko"] = over
        series += series_n
    from ..reports import plots

    plots.plot_xy(series, out / "sweep.png", SETTING_LABELS.get(xname, xname), axis_label(yk),
                  f"{p.name} swept over {xname} ({len(rows)} runs)")


def run_sweep(scene_path: str | Path, settings: Sequence[str], out: str | Path, scheduler: str | None = None,
              n_workers: int = 2, plot_key: str | None = None,
              progress: Callable[[int, int, str], None] | None = None,
              nesterenko_n: float | None = None, threads_per_worker: int = 1,
              memory_limit: str | float | None = None, processes: bool = True) -> list[Document]:
    """Run the Cartesian product of ``settings`` ("section.key=v1,v2,…") of a scene as Dask tasks into ``out``
    (a folder or an fsspec URL); see the module docstring.

    Writes ``results.csv`` (one row per variant: the swept values, ``run_status`` ok / incomplete / failed, the
    numeric summary values, the folder and any error), ``sweep.json`` and, for one numeric swept parameter,
    ``sweep.png``: the plotted summary value against it. When that value is a wave speed and the parameter the
    impact speed, the plot adds the Nesterenko scaling V ∝ v0^((n−1)/(n+1)) (``nesterenko_n``; default n = 3, the
    cubic law of the two-string interlock, for lattices, and the chain's own per-run V_s prediction for chains)
    and a power-law fit with the n it implies; both go to ``sweep.json`` under "nesterenko".
    """
    if nesterenko_n is not None and not (math.isfinite(nesterenko_n) and nesterenko_n > 1):
        raise ValidationError("--nesterenko-n", f"must be a number > 1, got {nesterenko_n!r}")
    for name, val in (("--workers", n_workers), ("--threads-per-worker", threads_per_worker)):
        if not isinstance(val, int) or val < 1:
            raise ValidationError(name, f"must be an integer ≥ 1, got {val!r}")
    cores = os.cpu_count() or 1
    if scheduler is None and n_workers * threads_per_worker > LOCAL_OVERSUBSCRIPTION * cores:
        raise ValidationError("--workers", f"{n_workers} local workers × {threads_per_worker} threads on {cores} "
                                           f"cores; at most {LOCAL_OVERSUBSCRIPTION * cores} threads here (give "
                                           "--scheduler for a cluster)")
    p, base = _load_base(scene_path)
    sets = parse_settings(settings)
    require("distributed", "tensfem sweep (Dask)")
    variants = _variants(p, base, sets)
    store = Store(out)
    local = store.local
    # a local store is owned by the sweep while it lasts, as a run owns its folder (issue 34: two sweeps, or a
    # sweep and a run, into one folder lost results.csv); its earlier runs' folders are kept (fresh=False)
    with claimed(local, fresh=False) if local is not None else nullcontext():
        return _sweep(p, base, sets, settings, variants, store, scheduler, n_workers, threads_per_worker,
                      memory_limit, processes, progress, plot_key, nesterenko_n)


def _sweep(p: Path, base: Document, sets: list[tuple[str, str, list[Value]]], settings: Sequence[str],
           variants: list[Variant], store: Store, scheduler: str | None, n_workers: int, threads_per_worker: int,
           memory_limit: str | float | None, processes: bool, progress: Callable[[int, int, str], None] | None,
           plot_key: str | None, nesterenko_n: float | None) -> list[Document]:
    results, stale = _done(store, variants)
    for f in stale:
        log.warning("sweep: %s is a run of an earlier scene or tensfem version; its values are run again", f)
    todo = [v for v in variants if v.folder not in results]
    if todo:
        results.update(_run_variants(p, todo, store, Cluster(scheduler, n_workers, threads_per_worker, memory_limit,
                                                             processes), progress))
    rows = _rows(variants, results)
    info: Document = {"scene": str(p), "settings": list(settings), "store": store.url, "runs": rows,
                            "reused": sorted(f for f, r in results.items() if r.get("reused")), "stale": stale,
                            "failed": [r["folder"] for r in rows if r["run_status"] == "failed"],
                            "estimates": {v.folder: v.estimate for v in variants}}
    _write_results(p, sets, rows, variants, results, base, store, info, plot_key, nesterenko_n)
    return rows


def _write_results(p: Path, sets: list[tuple[str, str, list[Value]]], rows: list[Document],
                   variants: list[Variant], results: Mapping[str, Mapping[str, Value]], base: Document,
                   store: Store, info: Document, plot_key: str | None, nesterenko_n: float | None) -> None:
    """results.csv, the plot and sweep.json, made in a scratch folder and copied into the store."""
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with tempfile.TemporaryDirectory(prefix="tensfem-sweep-") as tmp:
        out = Path(tmp)
        write_csv(out / "results.csv", {k: [r.get(k, float("nan")) for r in rows] for k in keys},
                  comment=f"sweep of {p} over {', '.join(s + '.' + k for s, k, _ in sets)}; SI units")
        yk = plot_key or next((k for k in ("ccw_speed_mean_m_per_s", "wave_speed_m_per_s") if k in keys), None)
        unknown = _missing(plot_key, keys, rows)
        if yk and len(sets) == 1 and not unknown:
            _plot_if_any(p, base, rows, variants, results, f"{sets[0][0]}.{sets[0][1]}", yk, out, nesterenko_n,
                         info)
        write_json(out / "sweep.json", info)
        store.put_folder(out)
    if unknown:  # the runs and results.csv are kept; an empty plot of a value no run has is not drawn
        _refuse_plot_key(str(plot_key), keys, rows)


def _missing(plot_key: str | None, keys: list[str], rows: list[Document]) -> bool:
    """Whether ``--plot`` names a value that no run which did not fail has."""
    return plot_key is not None and plot_key not in keys and any(r["run_status"] != "failed" for r in rows)


def _refuse_plot_key(plot_key: str, keys: list[str], rows: list[Document]) -> None:
    """``--plot`` named a value no run's summary has: say which numbers there are."""
    ok = [r for r in rows if r["run_status"] != "failed"]
    numeric = [k for k in keys
               if all(isinstance(r.get(k), (int, float)) and not isinstance(r.get(k), bool) for r in ok)]
    raise ValidationError("--plot", f"no run's summary has {plot_key!r}, so sweep.png is not drawn (results.csv is "
                          f"written); its numbers: {', '.join(numeric[:12])}{' …' if len(numeric) > 12 else ''}")


def _plot_if_any(p: Path, base: Document, rows: list[Document], variants: list[Variant],
                 results: Mapping[str, Mapping[str, Value]], xkey: str, yk: str, out: Path, nesterenko_n: float | None,
                 info: Document) -> None:
    """The sweep's plot over the runs that did not fail (none when all failed)."""
    ok = [r for r in rows if r["run_status"] != "failed"]
    if ok:
        summaries = [results[v.folder]["summary"] for v in variants if results[v.folder]["status"] != "failed"]
        _plot(p, base, summaries, ok, xkey, yk, out, nesterenko_n, info)


def _nesterenko_overlay(base: Mapping[str, Value], summaries: Sequence[Mapping[str, Value]], x: np.ndarray,
                        y: np.ndarray, n_given: float | None
                        ) -> tuple[Document, list[tuple[np.ndarray, np.ndarray, str, str]]]:
    """Power-law fit of the speeds and the Nesterenko scaling through the fastest run (see :func:`run_sweep`)."""
    ok = np.isfinite(y) & (y > 0) & (x > 0)
    over: Document = {}
    series: list[tuple[np.ndarray, np.ndarray, str, str]] = []
    grid = np.linspace(x[ok].min(), x[ok].max(), 50) if ok.sum() >= 2 else np.array([])
    if ok.sum() >= 2:
        over["fit"], line = _power_fit(x[ok], y[ok], grid)
        series.append(line)
    st = base.get("structure", {})
    kind = st.get("builder") if isinstance(st, dict) else None
    if kind == "chain" and n_given is None:
        pr = _chain_prediction(summaries)
        over["chain_prediction_m_per_s"] = [float(v) for v in pr]
        order = np.argsort(x)
        series.append((x[order], pr[order], "s--", "Nesterenko V_s (fit on the wave's strain range)"))
    elif ok.any():
        over["scaling"], lines = _scaling_through_fastest(x, y, ok, grid, n_given)
        series.extend(lines)
    return over, series


def _power_fit(x: np.ndarray, y: np.ndarray, grid: np.ndarray
               ) -> tuple[Document, tuple[np.ndarray, np.ndarray, str, str]]:
    """V = A v0^β by least squares in log-log, the n it implies, and the fitted line over ``grid``."""
    from ..analysis.nesterenko import exponent_from_speed_slope

    beta, logA = np.polyfit(np.log(x), np.log(y), 1)
    fit: Document = {"exponent": float(beta), "prefactor": float(np.exp(logA))}
    try:
        fit["implied_n"] = exponent_from_speed_slope(float(beta))
    except ValidationError:
        fit["implied_n"] = None
    n_txt = f", n = {fit['implied_n']:.2f}" if fit["implied_n"] else ""
    return fit, (grid, np.exp(logA) * grid ** beta, "k:", f"fit V ∝ v0^{beta:.3f}{n_txt}")


def _chain_prediction(summaries: Sequence[Mapping[str, Value]]) -> np.ndarray:
    """Each chain run's Nesterenko V_s from its first window fitted on the wave's strain range (NaN if none)."""
    pred = []
    for summary in summaries:
        ns = summary.get("nesterenko", {})
        wr = [w for w in ns.get("windows", []) if w.get("wave_range") and "V_s_m_per_s" in w]
        pred.append(wr[0]["V_s_m_per_s"] if wr else float("nan"))
    return np.array(pred)


def _scaling_through_fastest(x: np.ndarray, y: np.ndarray, ok: np.ndarray, grid: np.ndarray, n_given: float | None
                             ) -> tuple[Document, list[tuple[np.ndarray, np.ndarray, str, str]]]:
    """The Nesterenko exponent for n (given, else the cubic law's 3) through the run with the largest v0."""
    from ..analysis.nesterenko import speed_exponent

    n = 3.0 if n_given is None else float(n_given)
    beta_n = speed_exponent(n)
    i = int(np.argmax(np.where(ok, x, -np.inf)))
    scaling = {"n": n, "exponent": beta_n, "anchor": [float(x[i]), float(y[i])],
               "n_source": "given" if n_given is not None else "cubic two-string law (paper Sect. 2.2)"}
    lines = [(grid, y[i] * (grid / x[i]) ** beta_n, "--",
              f"Nesterenko V ∝ v0^{beta_n:.3f} (n = {n:g}) through the fastest run")] if grid.size else []
    return scaling, lines

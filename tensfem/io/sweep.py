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
import re
import tomllib
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ..errors import ValidationError
from .files import write_csv, write_json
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
    """``section.key=v1,v2,…`` → (section, key, values)."""
    out = []
    for item in items:
        m = re.fullmatch(r"\s*([A-Za-z_]\w*)\.([A-Za-z_]\w*)\s*=\s*(.+)", item)
        if not m:
            raise ValidationError("--set", f"expected section.key=v1,v2,…, got {item!r}")
        values = [_value(v) for v in m.group(3).split(",") if v.strip()]
        if not values:
            raise ValidationError("--set", f"no values in {item!r}")
        out.append((m.group(1), m.group(2), values))
    return out


def _slug(v: Any) -> str:
    return re.sub(r"[^A-Za-z0-9.+-]", "_", str(v)).replace(".", "p")


def _run_one(data: dict[str, Any], source: str, out: str) -> dict[str, Any]:
    """One variant (a top-level function, so that Dask workers can import it)."""
    from .runner import run_scene

    return run_scene(parse_scene(data, source), out, plots_enabled=False)


def run_sweep(scene_path: str | Path, settings: Sequence[str], out: str | Path, scheduler: str | None = None,
              n_workers: int = 2, plot_key: str | None = None,
              progress: Callable[[int, int, str], None] | None = None) -> list[dict[str, Any]]:
    p = Path(scene_path)
    if not p.is_file():
        raise ValidationError(str(p), "does not exist")
    try:
        base = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ValidationError(str(p), f"not valid TOML: {exc}") from None
    sets = parse_settings(settings)
    out = Path(out)
    variants = []
    for combo in itertools.product(*[vals for _, _, vals in sets]):
        d = copy.deepcopy(base)
        name = []
        for (sec, key, _), val in zip(sets, combo, strict=True):
            d.setdefault(sec, {})[key] = val
            name.append(f"{sec}.{key}={_slug(val)}")
        parse_scene(d, f"{p} [{', '.join(name)}]")  # validate every variant before any work
        folder = out / ("run_" + "_".join(f"{key}-{_slug(val)}" for (_, key, _), val in zip(sets, combo,
                                                                                              strict=True)))
        variants.append((dict(zip([f"{s}.{k}" for s, k, _ in sets], combo, strict=True)), d, folder))
    todo = [(params, d, f) for params, d, f in variants if not (f / "summary.json").exists()]
    if todo:
        from distributed import Client, LocalCluster, as_completed

        cluster = None
        if scheduler:
            client = Client(scheduler)
        else:
            cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=None,
                                   silence_logs=logging.WARNING)
            client = Client(cluster)
        try:
            futures = {client.submit(_run_one, d, str(p), str(f), pure=False): f for _, d, f in todo}
            for i, fut in enumerate(as_completed(futures), 1):
                fut.result()  # re-raises a worker's error here
                if progress:
                    progress(i, len(todo), futures[fut].name)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    import json

    rows = []
    for params, _, f in variants:
        s = json.loads((f / "summary.json").read_text())
        row = dict(params)
        row.update({k: v for k, v in s.items() if isinstance(v, (int, float)) and not isinstance(v, bool)})
        row["folder"] = f.name
        rows.append(row)
    keys = list(dict.fromkeys(k for r in rows for k in r))
    write_csv(out / "results.csv", {k: [r.get(k, float("nan")) for r in rows] for k in keys},
              comment=f"sweep of {p} over {', '.join(s + '.' + k for s, k, _ in sets)}; SI units")
    write_json(out / "sweep.json", {"scene": str(p), "settings": list(settings), "runs": rows})
    yk = plot_key or next((k for k in ("ccw_speed_mean_m_per_s", "wave_speed_m_per_s") if k in keys), None)
    if yk and len(sets) == 1:
        from . import plots

        x = [r[f"{sets[0][0]}.{sets[0][1]}"] for r in rows]
        y = [r.get(yk, float("nan")) for r in rows]
        if all(isinstance(v, (int, float)) for v in x):
            import numpy as np

            order = np.argsort(x)
            plots.plot_xy([(np.array(x)[order], np.array(y)[order], "o-", yk)], out / "sweep.png",
                          f"{sets[0][0]}.{sets[0][1]}", yk, f"sweep of {p.name}")
    return rows

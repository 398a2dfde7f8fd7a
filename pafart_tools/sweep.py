"""`sweep`: logs × models × parameter grids, one replay per run, on Dask (``dask.distributed``).

Every run is an ordinary ``replay`` into ``DIR/<log>-<model>[-<name>=<value>...]``; the table
``DIR/sweep.csv`` (and ``.parquet`` with pyarrow) has one row per run, in the order of the
plan whatever order the workers finish in. On a cluster of your own, the workers read the logs
and write the bundles at the same absolute paths as this process: a shared file system.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from .atomic import remove_stale_partials, write_text_atomic
from .bundle import file_sha256, json_safe, load_bundles
from .errors import ConfigError, PafartError
from .logio import open_log
from .models import create_model, model_parameters, model_spec
from .tables import write_table

__all__ = ["SWEEP_TABLE", "Run", "parse_grid", "plan_sweep", "sweep"]

SWEEP_TABLE = "sweep.csv"
SWEEP_INFO = "sweep.json"  # what was swept: the report draws metrics against it


@dataclass(frozen=True)
class Run:
    log: Path
    model: str
    swept: dict[str, Any] = field(default_factory=dict)  # this run's values of the grid
    settings: dict[str, Any] = field(default_factory=dict)  # every parameter set
    params: dict[str, Any] = field(default_factory=dict)  # as info.json will record them

    @property
    def name(self) -> str:
        parts = [Path(self.log).stem, self.model,
                 *(f"{k}={_text(v)}" for k, v in sorted(self.swept.items()))]
        return re.sub(r"[^A-Za-z0-9._=+-]", "_", "-".join(parts))


def _text(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def parse_grid(items: Iterable[str]) -> dict[str, list[str]]:
    """``name=v1,v2,...`` strings into name → values (texts, parsed by each model)."""
    grid: dict[str, list[str]] = {}
    for item in items:
        name, sep, values = item.partition("=")
        name = name.strip()
        if not sep or not name or not values.strip():
            raise ConfigError(f"--grid {item!r}: write name=v1,v2,...")
        if name in grid:
            raise ConfigError(f"--grid {name}: given twice")
        grid[name] = [v.strip() for v in values.split(",") if v.strip()]
        if len(grid[name]) != len(set(grid[name])):
            raise ConfigError(f"--grid {name}: a value is repeated")
    return grid


def _parameters_of(model: str) -> set[str] | None:
    parameters = model_spec(model).parameters
    return None if parameters is None else set(parameters)


def plan_sweep(logs: Sequence[str | Path], models: Sequence[str],
               grid: Mapping[str, Sequence[Any]] | None = None,
               settings: Mapping[str, Any] | None = None) -> list[Run]:
    """Every run, in order: log, then model, then the grid's values. A parameter applies to
    the models that have it (a model without it runs once); one that no model has, an unknown
    model, a missing log or a value a model refuses are refused here, before anything runs."""
    grid, settings = dict(grid or {}), dict(settings or {})
    if not logs or not models:
        raise ConfigError("a sweep needs at least one log and one --model")
    if len(set(models)) != len(models):
        raise ConfigError("a --model is given twice")
    known = {m: _parameters_of(m) for m in models}
    for name in [*grid, *settings]:
        if not any(p is None or name in p for p in known.values()):
            raise ConfigError(f"{name}: not a parameter of {', '.join(models)} "
                              "(`pafart models -v` lists them)")
    paths = [Path(log).resolve() for log in logs]
    bounds = {}
    for path in paths:
        with open_log(path) as reader:  # refuses what is not a readable pafart log
            bounds[path] = reader.metadata.get("world_bounds") or [0.0, 0.0, 1.0, 1.0]
    runs = []
    for path in paths:
        for model in models:
            own = [k for k in grid if known[model] is None or k in known[model]]
            fixed = {k: v for k, v in settings.items() if known[model] is None
                     or k in known[model]}
            for values in itertools.product(*(grid[k] for k in own)):
                swept = dict(zip(own, values, strict=True))
                given = {**fixed, **swept}
                built = create_model(model, bounds[path], given)  # refuse a bad value now
                runs.append(Run(path, model, swept, given, model_parameters(built, given)))
    names = [r.name for r in runs]
    if len(set(names)) != len(names):
        raise ConfigError("two logs of one name would share bundle names; rename one")
    return runs


def _replay_run(log: str, bundle: str, model: str, settings: dict[str, Any]) -> dict[str, Any]:
    """One run on a worker: the bundle, or the error in one line (never an exception)."""
    import socket

    from .replay import replay

    if not Path(log).is_file():
        return {"status": "failed", "error": f"{log}: not visible on worker "
                f"{socket.gethostname()}; the workers must see the logs at the same path"}
    try:
        replay(log, bundle, model=model, settings=settings)
    except PafartError as exc:
        return {"status": "failed", "error": str(exc).splitlines()[0][:300]}
    except Exception as exc:  # a run's failure is its row, not the sweep's
        return {"status": "failed", "error": f"{type(exc).__name__}: {exc}"[:300]}
    return {"status": "ok", "error": ""}


def _done_before(run: Run, bundle: Path, log_sha: str) -> bool:
    """--resume: the bundle exists, from the same log (sha256), model and parameters (every
    one, as info.json records them: a changed default runs again)."""
    try:
        info = json.loads((bundle / "info.json").read_text())
        (bundle / "summary.json").stat()
    except (OSError, ValueError):
        return False
    return (info.get("log_sha256") == log_sha and info.get("model") == run.model
            and info.get("params") == json.loads(json.dumps(json_safe(run.params))))


def _client(workers: int | None, scheduler: str | None):
    from dask.distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout="10s"), None
        except OSError as exc:
            raise ConfigError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=":0")
    return Client(cluster), cluster


def sweep(logs: Sequence[str | Path], models: Sequence[str], output: str | Path,
          grid: Mapping[str, Sequence[Any]] | None = None,
          settings: Mapping[str, Any] | None = None, *, client=None,
          workers: int | None = None, scheduler: str | None = None, resume: bool = False,
          progress: Callable[[int, int], None] | None = None) -> pd.DataFrame:
    """Run the sweep and return its table (also written to ``output/sweep.csv``): one row per
    run with ``log``, ``model``, one column per swept parameter, ``status`` (ok, failed),
    ``error``, ``resumed``, ``bundle`` and every summary metric.

    ``client``: a ``dask.distributed.Client`` of your own; else one to ``scheduler``
    (``tcp://host:8786``), else a ``LocalCluster`` of ``workers`` processes (default: one per
    CPU). ``resume`` keeps runs whose bundle holds the same log, model and parameters.
    """
    runs = plan_sweep(logs, models, grid, settings)
    output = Path(output).resolve()
    created = not output.exists()
    try:
        output.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{output}: cannot write here: {exc.strerror or exc}") from None
    shas = {run.log: file_sha256(run.log) for run in runs}
    outcome: dict[int, dict[str, Any]] = {}
    todo = []
    for k, run in enumerate(runs):
        if resume and _done_before(run, output / run.name, shas[run.log]):
            outcome[k] = {"status": "ok", "error": "", "resumed": True}
        else:
            todo.append(k)
    done = len(outcome)
    if progress is not None:
        progress(done, len(runs))
    if todo:
        from dask.distributed import as_completed

        try:
            own, cluster = (client, None) if client is not None else _client(workers, scheduler)
        except BaseException:  # no scheduler there: leave no empty directory behind
            if created and not any(output.iterdir()):
                output.rmdir()
            raise
        futures = {}
        try:
            futures = {own.submit(_replay_run, str(runs[k].log), str(output / runs[k].name),
                                  runs[k].model, runs[k].settings, pure=False): k for k in todo}
            for future in as_completed(futures):
                k = futures[future]
                try:
                    outcome[k] = {**future.result(), "resumed": False}
                except Exception as exc:  # a lost worker fails its run only
                    outcome[k] = {"status": "failed", "error": f"{type(exc).__name__}: {exc}"
                                  [:300], "resumed": False}
                done += 1
                if progress is not None:
                    progress(done, len(runs))
        except BaseException:  # Ctrl-C, SIGTERM: nothing more starts; finished bundles stay
            own.cancel(list(futures))
            raise
        finally:
            if client is None:
                own.close()
                if cluster is not None:
                    cluster.close()
            for run in runs:  # the partials of runs whose worker was stopped mid-replay
                remove_stale_partials(output / run.name)
    table = _table(runs, outcome, output, list(grid or {}))
    write_table(table, output / SWEEP_TABLE)
    with contextlib.suppress(ConfigError):  # no pyarrow: the CSV is the table
        write_table(table, output / "sweep.parquet")
    write_text_atomic(output / SWEEP_INFO, json.dumps({"swept": list(grid or {}),
                                                       "runs": len(runs)}, indent=1) + "\n")
    return table


def _table(runs: list[Run], outcome: dict[int, dict[str, Any]], output: Path,
           swept: list[str]) -> pd.DataFrame:
    rows = []
    for k, run in enumerate(runs):
        rows.append({"log": run.log.stem, "model": run.model,
                     **{name: run.swept.get(name) for name in swept}, **outcome[k],
                     "bundle": str(output / run.name)})
    plan = pd.DataFrame(rows)
    for name in swept:  # numbers where every value is one (texts came from the command line)
        numbers = pd.to_numeric(plan[name], errors="coerce")
        if numbers.notna().sum() == plan[name].notna().sum():
            plan[name] = numbers
    ok = [r["bundle"] for r in rows if r["status"] == "ok"]
    if not ok:
        return plan
    metrics = load_bundles(ok)
    keep = ["bundle", *[c for c in metrics.columns
                        if c not in plan.columns and c not in ("label", "log_sha256")]]
    return plan.merge(metrics[keep], on="bundle", how="left")

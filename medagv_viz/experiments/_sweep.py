"""Parameter sweeps: the paper's experiment over weights x maps x seeds x dynamic obstacles x
planners, run on a Dask cluster, one Parquet row per run, resumable.

A run is one driven simulation as in `compare` (`run_one`). Runs travel in batches (one Dask
task each, so that scheduler overhead stays small next to ~0.1 s runs); finished batches land
as Parquet part files beside the output at once, and the parts are merged into the output
atomically when the sweep ends or is interrupted. A rerun skips every run whose parameters
are already in the output or its parts.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import math
import os
import signal
import threading
import time
import tomllib
import typing
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from medagv_viz.experiments._compare import (
    PLANNERS,
    DynamicSchedule,
    Readings,
    paper_like_ward,
    simulate_run,
)
from medagv_viz.planning import warm_up
from medagv_viz.simulation import SimConfig
from medagv_viz.ward import PlannerDefaults, Ward, WardFormatError, literal_choices, load_ward

if typing.TYPE_CHECKING:
    from distributed import Client

WEIGHTS = ("a", "b", "c", "d")
# Model settings a spec may list besides the weights, and where each one goes.
_PLANNER_SETTINGS = ("threat", "threat_margin", "turn", "diagonal", "cost_form", "heuristic")
_READINGS = ("threat", "turn", "cost_form", "heuristic")  # what compare's Readings override
_SIM_SETTINGS = ("smoothing", "pedestrians")
SETTINGS = _PLANNER_SETTINGS + _SIM_SETTINGS
RESULT_COLUMNS = (
    "reached",
    "sim_time",
    "length_m",
    "heading_change_deg",
    "turns",
    "threat_exposure",
    "min_clearance_obstacles_m",
    "replans",
    "replan_ms_total",
    "replan_ms_max",
    "trajectory_sha256",
)
_SPEC_KEYS = ("maps", "random_maps", "seeds", "planners", "dynamic", "until", "weights")
_FORMAT = "medagv-sweep/1"


class SpecError(ValueError):
    """A bad sweep spec or output; one line naming the file and the key."""


# ---------------------------------------------------------------------------------- the spec


@dataclass(frozen=True)
class SweepSpec:
    """A parsed, validated sweep spec: the product of its lists is the run grid.

    `weights` holds the swept weights only (omitted ones keep each map's value); `settings`
    the other swept model settings, in `SETTINGS` order. Maps are named as in the spec
    (bundled name or path) or `random-SEED` for generated paper-like maps.
    """

    path: Path
    maps: tuple[str, ...]
    random_maps: int
    seeds: tuple[int, ...]
    planners: tuple[str, ...]
    dynamic: tuple[int, ...]
    until: float
    weights: dict[str, tuple[float, ...]] = field(default_factory=dict)
    settings: dict[str, tuple[Any, ...]] = field(default_factory=dict)

    @property
    def map_names(self) -> tuple[str, ...]:
        return self.maps + tuple(f"random-{i}" for i in range(self.random_maps))

    @property
    def param_columns(self) -> tuple[str, ...]:
        return ("map", "seed", "planner", "dynamic", *WEIGHTS, *self.settings)


def _setting_choices(name: str) -> tuple[Any, ...] | None:
    """The values a model setting allows (None: a number)."""
    owner = PlannerDefaults if name in _PLANNER_SETTINGS else SimConfig
    choices = literal_choices(owner).get(name)
    return None if choices is None else tuple(c for c in choices if c is not None)


def _has_setting(name: str) -> bool:
    owner = PlannerDefaults if name in _PLANNER_SETTINGS else SimConfig
    return name in {f.name for f in dataclasses.fields(owner)}


def _as_list(where: str, value: Any, example: str) -> list[Any]:
    values = value if isinstance(value, list) else [value]
    if not values:
        raise SpecError(f"{where}: the list is empty; give at least one value, e.g. {example}")
    return values


def _ints(where: str, value: Any, example: str, low: int = 0) -> tuple[int, ...]:
    values = _as_list(where, value, example)
    if any(isinstance(v, bool) or not isinstance(v, int) or v < low for v in values):
        raise SpecError(f"{where}: expected integers >= {low}, e.g. {example}")
    return tuple(dict.fromkeys(values))


def _floats(where: str, value: Any, example: str, low: float, strict: bool) -> tuple[float, ...]:
    values = _as_list(where, value, example)
    ok = all(
        isinstance(v, int | float)
        and not isinstance(v, bool)
        and math.isfinite(v)
        and (v > low if strict else v >= low)
        for v in values
    )
    if not ok:
        bound = f"> {low:g}" if strict else f">= {low:g}"
        raise SpecError(f"{where}: expected finite numbers {bound}, e.g. {example}")
    return tuple(dict.fromkeys(float(v) for v in values))


def _strings(where: str, value: Any, choices: tuple[Any, ...] | None, example: str) -> tuple:
    values = _as_list(where, value, example)
    if any(not isinstance(v, str) for v in values):
        raise SpecError(f"{where}: expected strings, e.g. {example}")
    if choices is not None:
        bad = [v for v in values if v not in choices]
        if bad:
            raise SpecError(f"{where}: {bad[0]!r} is not one of {', '.join(map(str, choices))}")
    return tuple(dict.fromkeys(values))


def load_spec(path: str | os.PathLike[str]) -> SweepSpec:
    """Read and validate a sweep spec (TOML); errors name the file and the key."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SpecError(f"{path}: file: not found; check the path") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError(f"{path}: file: cannot read ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{path}: not valid TOML: {exc}") from None
    return parse_spec(doc, path)


def parse_spec(doc: dict[str, Any], path: Path) -> SweepSpec:
    """Validate a spec's parsed TOML (see `load_spec`)."""
    extra = sorted(set(doc) - {"sweep"})
    if "sweep" not in doc or not isinstance(doc["sweep"], dict):
        raise SpecError(f"{path}: sweep: missing [sweep] table; see the README's sweep section")
    if extra:
        raise SpecError(f"{path}: {extra[0]}: unknown table; everything goes under [sweep]")
    sweep = doc["sweep"]
    known = _SPEC_KEYS + SETTINGS
    for key in sweep:
        if key not in known:
            raise SpecError(f"{path}: sweep.{key}: unknown key; known keys: {', '.join(known)}")

    def where(key: str) -> str:
        return f"{path}: sweep.{key}"

    given = sweep.get("maps", [])
    maps = _strings(where("maps"), given, None, 'maps = ["paper_100"]') if given != [] else ()
    random_maps = sweep.get("random_maps", 0)
    if isinstance(random_maps, bool) or not isinstance(random_maps, int) or random_maps < 0:
        raise SpecError(f"{where('random_maps')}: expected an integer >= 0, e.g. random_maps = 2")
    if not maps and not random_maps:
        raise SpecError(
            f'{where("maps")}: no maps; give maps = ["paper_100"] and/or random_maps = N'
        )
    for key in ("seeds", "planners", "dynamic"):
        if key not in sweep:
            raise SpecError(f"{where(key)}: missing; e.g. {_EXAMPLES[key]}")
    seeds = _ints(where("seeds"), sweep["seeds"], _EXAMPLES["seeds"])
    planners = _strings(where("planners"), sweep["planners"], PLANNERS, _EXAMPLES["planners"])
    dynamic = _ints(where("dynamic"), sweep["dynamic"], _EXAMPLES["dynamic"])
    until = sweep.get("until", 600.0)
    if isinstance(until, bool) or not isinstance(until, int | float) or not 0 < until < math.inf:
        raise SpecError(f"{where('until')}: expected sim seconds > 0, e.g. until = 600")
    weights_doc = sweep.get("weights", {})
    if not isinstance(weights_doc, dict):
        raise SpecError(f"{where('weights')}: expected a table [sweep.weights] with a, b, c, d")
    weights: dict[str, tuple[float, ...]] = {}
    for key in weights_doc:
        if key not in WEIGHTS:
            raise SpecError(f"{where('weights.' + key)}: unknown weight; expected a, b, c or d")
    for key in WEIGHTS:  # in a, b, c, d order whatever the file's order
        if key in weights_doc:
            weights[key] = _floats(
                where("weights." + key), weights_doc[key], f"{key} = [0.5, 1.0]", 0.0, key == "a"
            )
    settings: dict[str, tuple[Any, ...]] = {}
    for key in SETTINGS:
        if key not in sweep:
            continue
        if not _has_setting(key):
            raise SpecError(f"{where(key)}: this version of medagv-viz has no {key} setting")
        choices = _setting_choices(key)
        if choices is None:
            settings[key] = _floats(where(key), sweep[key], f"{key} = [1.0, 2.0]", 0.0, False)
        else:
            example = f"{key} = [{', '.join(repr(c) for c in choices)}]".replace("'", '"')
            settings[key] = _strings(where(key), sweep[key], choices, example)
    return SweepSpec(
        path=path,
        maps=maps,
        random_maps=random_maps,
        seeds=seeds,
        planners=planners,
        dynamic=dynamic,
        until=float(until),
        weights=weights,
        settings=settings,
    )


_EXAMPLES = {
    "seeds": "seeds = [0, 1]",
    "planners": 'planners = ["improved", "traditional"]',
    "dynamic": "dynamic = [0, 2]",
}


def load_maps(spec: SweepSpec) -> dict[str, Ward]:
    """The spec's wards by column name; a map that fails to load names the spec key."""
    wards: dict[str, Ward] = {}
    for i, name in enumerate(spec.maps):
        try:
            wards[name] = load_ward(name)
        except WardFormatError as exc:
            raise SpecError(f"{spec.path}: sweep.maps[{i}] {name!r}: {exc}") from None
    for i in range(spec.random_maps):
        wards[f"random-{i}"] = paper_like_ward(i)
    most = max(spec.dynamic)
    for name, ward in wards.items():
        available = min(len(ward.dynamic_obstacles), len(DynamicSchedule().times))
        if most > available:
            raise SpecError(
                f"{spec.path}: sweep.dynamic: {most} dynamic obstacles asked for, but map "
                f"{name!r} has {available}"
            )
    return wards


# ---------------------------------------------------------------------------------- the grid


def run_grid(spec: SweepSpec, wards: dict[str, Ward]) -> list[dict[str, Any]]:
    """Every run's parameters (the row's parameter columns), maps outermost.

    Weights the spec does not sweep take the map's value, so every row says which weights
    its run used.
    """
    runs: list[dict[str, Any]] = []
    for name in spec.map_names:
        base = dict(zip(WEIGHTS, wards[name].planner.weights, strict=True))
        axes: list[tuple[str, tuple[Any, ...]]] = [
            ("seed", spec.seeds),
            ("planner", spec.planners),
            ("dynamic", spec.dynamic),
            *((w, spec.weights.get(w, (base[w],))) for w in WEIGHTS),
            *spec.settings.items(),
        ]
        for combo in itertools.product(*(values for _, values in axes)):
            runs.append({"map": name, **{k: v for (k, _), v in zip(axes, combo, strict=True)}})
    return runs


def run_key(run: dict[str, Any], columns: tuple[str, ...]) -> tuple[Any, ...]:
    """A run's identity: its parameter values (floats as floats, so 1 and 1.0 agree)."""
    return tuple(float(run[c]) if isinstance(run[c], float) else run[c] for c in columns)


def same_simulation(run: dict[str, Any], columns: tuple[str, ...]) -> tuple[Any, ...]:
    """A key shared by runs that simulate exactly the same thing: the traditional preset
    ignores c, d and the cost form (`CostModel.preset`), so its runs that differ only there
    are simulated once and the row is copied (the same `trajectory_sha256`)."""
    if run["planner"] == "traditional":
        run = {**run, "c": 0.0, "d": 0.0}
        if "cost_form" in run:
            run["cost_form"] = "edge"
    return run_key(run, columns)


# ---------------------------------------------------------------------------------- one run


def run_one(ward: Ward, run: dict[str, Any], until: float) -> dict[str, Any]:
    """One driven simulation as in `compare` (dynamic obstacles placed on the planner's own
    path, metrics on compare's evaluation field), with the run's weights and settings."""
    a, b, c, d = (float(run[w]) for w in WEIGHTS)
    planner = replace(
        ward.planner,
        weights=(a, b, c, d),
        **{k: run[k] for k in _PLANNER_SETTINGS if k in run},
    )
    readings = Readings(**{k: getattr(planner, k) for k in _READINGS})
    done = simulate_run(
        replace(ward, planner=planner),
        run["planner"],
        int(run["dynamic"]),
        seed=int(run["seed"]),
        until=until,
        smoothing=run.get("smoothing", SimConfig.smoothing),
        readings=readings,
        config={k: run[k] for k in _SIM_SETTINGS if k in run and k != "smoothing"},
    )
    row, outcome = done.row, done.outcome
    return {
        **run,
        **{k: row[k] for k in RESULT_COLUMNS if k in row},
        "min_clearance_obstacles_m": outcome.min_clearance_obstacles_m,
        "trajectory_sha256": outcome.trajectory_sha256,
    }


def run_batch(
    ward: Ward, runs: list[dict[str, Any]], until: float
) -> list[tuple[dict[str, Any], float]]:
    """One Dask task: several runs on one map, each with its compute time (s)."""
    warm_up_once()
    out = []
    for run in runs:
        t0 = time.perf_counter()
        row = run_one(ward, run, until)
        out.append((row, time.perf_counter() - t0))
    return out


@functools.cache
def warm_up_once() -> None:
    """Load the numba kernels once per process, outside any run's measured time."""
    warm_up()


# ---------------------------------------------------------------------------------- the store


def _schema(spec: SweepSpec) -> Any:
    import pyarrow as pa

    types: dict[str, Any] = {
        "map": pa.string(),
        "seed": pa.int64(),
        "planner": pa.string(),
        "dynamic": pa.int64(),
        **dict.fromkeys(WEIGHTS, pa.float64()),
    }
    for key in spec.settings:
        types[key] = pa.float64() if _setting_choices(key) is None else pa.string()
    types.update(
        reached=pa.bool_(),
        sim_time=pa.float64(),
        length_m=pa.float64(),
        heading_change_deg=pa.float64(),
        turns=pa.int64(),
        threat_exposure=pa.float64(),
        min_clearance_obstacles_m=pa.float64(),
        replans=pa.int64(),
        replan_ms_total=pa.float64(),
        replan_ms_max=pa.float64(),
        trajectory_sha256=pa.string(),
    )
    meta = {"format": _FORMAT, "until": spec.until, "columns": list(spec.param_columns)}
    return pa.schema(list(types.items()), metadata={"medagv_sweep": json.dumps(meta)})


class ResultStore:
    """The output file plus a `.parts` directory of finished batches not yet merged into it.

    Every write is atomic (a temporary file renamed into place), so an interrupted or killed
    sweep leaves only whole files; merging rewrites the output atomically, drops duplicate
    runs (the first one wins) and removes the parts.
    """

    def __init__(self, out: Path, spec: SweepSpec, schema: Any, order: list[tuple]) -> None:
        self.out = out
        self.parts = out.with_name(out.name + ".parts")
        self.spec = spec
        self.schema = schema
        self.columns = spec.param_columns
        self._order = {key: i for i, key in enumerate(order)}

    def _files(self) -> list[Path]:
        files = [self.out] if self.out.is_file() else []
        if self.parts.is_dir():
            files += sorted(self.parts.glob("part-*.parquet"))
        return files

    def _read(self, path: Path) -> Any:
        import pyarrow.parquet as pq

        try:
            table = pq.read_table(path)
        except Exception as exc:  # pyarrow raises several types for a non-Parquet file
            raise SpecError(
                f"{path}: not a readable Parquet file ({exc}); use another --out"
            ) from None
        raw = (table.schema.metadata or {}).get(b"medagv_sweep")
        meta = json.loads(raw) if raw else {}
        if meta.get("format") != _FORMAT:
            raise SpecError(f"{path}: not a medagv-viz sweep output; use another --out")
        if meta["until"] != self.spec.until:
            raise SpecError(
                f"{self.spec.path}: sweep.until: {path} holds runs with until = "
                f"{meta['until']:g}, the spec says {self.spec.until:g}; use another --out"
            )
        if tuple(meta["columns"]) != self.columns:
            raise SpecError(
                f"{self.spec.path}: sweep: {path} holds runs swept over "
                f"{', '.join(meta['columns'])}, the spec sweeps {', '.join(self.columns)}; "
                "use another --out"
            )
        return table.cast(self.schema)

    def rows(self) -> list[dict[str, Any]]:
        """Every stored run, each once, in grid order (runs outside the grid last)."""
        seen: dict[tuple, dict[str, Any]] = {}
        for path in self._files():
            for row in self._read(path).to_pylist():
                seen.setdefault(run_key(row, self.columns), row)
        last = len(self._order)
        return sorted(seen.values(), key=lambda r: self._order.get(run_key(r, self.columns), last))

    def write_part(self, rows: list[dict[str, Any]]) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        if not rows:
            return
        self.parts.mkdir(parents=True, exist_ok=True)
        name = f"part-{time.time_ns():020d}-{os.getpid()}.parquet"
        tmp = self.parts / (name + ".tmp")
        pq.write_table(pa.Table.from_pylist(rows, schema=self.schema), tmp)
        os.replace(tmp, self.parts / name)

    def merge(self) -> int:
        """Fold the parts into the output; returns the number of runs stored."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        if not self.parts.is_dir():
            return len(self.rows()) if self.out.is_file() else 0
        rows = self.rows()
        tmp = self.out.with_name(self.out.name + ".tmp")
        pq.write_table(pa.Table.from_pylist(rows, schema=self.schema), tmp)
        os.replace(tmp, self.out)
        for part in self.parts.glob("part-*"):
            part.unlink()
        self.parts.rmdir()
        return len(rows)


# ---------------------------------------------------------------------------------- Dask


@contextmanager
def open_client(scheduler: str | None = None, workers: int | None = None) -> Iterator[Client]:
    """A client of an existing cluster (`tcp://HOST:PORT`), or of a local cluster of
    `workers` single-threaded processes (default: one per core) bound to 127.0.0.1."""
    import logging

    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout=10)
        except OSError as exc:
            raise SpecError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        with client:
            yield client
        return
    n = workers or os.cpu_count() or 1
    warm_up_once()  # compile (first time) here, once: the workers then load numba's cache
    with _workers_ignore_sigint():
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=logging.CRITICAL,
        )
    with cluster, Client(cluster) as client:
        yield client


@contextmanager
def _workers_ignore_sigint() -> Iterator[None]:
    """Start worker processes with SIGINT ignored (inherited through exec): Ctrl+C in a
    terminal reaches the whole process group, and only this process should handle it, by
    storing the finished runs and shutting the cluster down."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@dataclass
class SweepSummary:
    """What a sweep did, and how well the cluster was used.

    `ran` counts the rows made now, `simulated` the simulations behind them (equivalent runs
    share one, see `same_simulation`). `overhead` is 1 - (summed per-simulation compute
    time) / (wall time x worker threads): the share of the cluster's time not spent
    simulating (scheduling, transfer, idle tails).
    """

    total: int
    skipped: int
    ran: int
    simulated: int
    stored: int
    workers: int
    batch: int
    wall_s: float
    compute_s: float
    interrupted: bool

    @property
    def runs_per_s(self) -> float:
        """Simulations per second of wall time."""
        return self.simulated / self.wall_s if self.wall_s > 0 else 0.0

    @property
    def overhead(self) -> float:
        capacity = self.wall_s * self.workers
        return 1.0 - self.compute_s / capacity if capacity > 0 else 0.0


@dataclass
class SweepPlan:
    """The runs of a spec still missing from an output."""

    wards: dict[str, Ward]
    store: ResultStore
    total: int
    todo: list[dict[str, Any]]

    @property
    def skipped(self) -> int:
        return self.total - len(self.todo)


def plan_sweep(
    spec: SweepSpec, out: str | os.PathLike[str], wards: dict[str, Ward] | None = None
) -> SweepPlan:
    """Read what `out` (and its parts) already holds; the rest of the grid is to do."""
    wards = wards if wards is not None else load_maps(spec)
    grid = run_grid(spec, wards)
    columns = spec.param_columns
    keys = [run_key(r, columns) for r in grid]
    store = ResultStore(Path(out), spec, _schema(spec), keys)
    done = {run_key(r, columns) for r in store.rows()}
    todo = [r for r, k in zip(grid, keys, strict=True) if k not in done]
    return SweepPlan(wards, store, len(grid), todo)


def batch_size(pending: int, workers: int) -> int:
    """Runs per task: about sixteen tasks per worker, so that the last ones leave little
    idle tail, and at most 25 runs (a task costs the scheduler a few ms, a run 0.05-0.5 s)."""
    return max(1, min(25, math.ceil(pending / (16 * max(workers, 1)))))


def run_sweep(
    spec: SweepSpec,
    out: str | os.PathLike[str],
    client: Client,
    *,
    wards: dict[str, Ward] | None = None,
    batch: int | None = None,
    limit: int | None = None,
    on_start: Callable[[int, int], None] | None = None,
    on_progress: Callable[[int], None] | None = None,
) -> SweepSummary:
    """Run the spec's runs missing from `out` on `client`; rows are kept as batches finish.

    `limit` caps the runs started this time (the rest are left for a later resume).
    `on_start(skipped, todo)` is called once, `on_progress(n)` after each finished batch of n.
    On KeyboardInterrupt the finished runs are stored and the summary says `interrupted`.
    """
    from distributed import as_completed

    plan = plan_sweep(spec, out, wards)
    store, todo, skipped = plan.store, plan.todo, plan.skipped
    if limit is not None:
        todo = todo[:limit]
    wards = plan.wards
    threads = sum(w["nthreads"] for w in client.scheduler_info()["workers"].values()) or 1
    size = batch or batch_size(len({same_simulation(r, spec.param_columns) for r in todo}), threads)
    from medagv_viz.experiments._sweep_worker import WarmKernels

    client.register_plugin(WarmKernels(), name=WarmKernels.name)
    # The scheduler unpickles task graphs: let it import medagv-viz (~4 s) before timing.
    client.submit(batch_size, 1, 1, pure=False).result()
    if on_start:
        on_start(skipped, len(todo))

    t0 = time.perf_counter()
    compute = 0.0
    ran = simulated = 0
    interrupted = False
    futures = []
    pending: list[dict[str, Any]] = []
    columns = spec.param_columns
    copies: dict[tuple, list[dict[str, Any]]] = {}
    for run in todo:
        copies.setdefault(same_simulation(run, columns), []).append(run)
    simulate = [group[0] for group in copies.values()]
    try:
        needed = {r["map"] for r in simulate}
        shared = client.scatter({m: wards[m] for m in needed}, broadcast=True) if needed else {}
        for name in spec.map_names:
            runs = [r for r in simulate if r["map"] == name]
            for i in range(0, len(runs), size):
                futures.append(
                    client.submit(
                        run_batch, shared[name], runs[i : i + size], spec.until, pure=False
                    )
                )
        last_write = -math.inf  # the first finished batch lands at once
        for future in as_completed(futures):
            results = future.result()
            future.release()
            made = [
                {**row, **{c: run[c] for c in columns}}
                for row, _ in results
                for run in copies[same_simulation(row, columns)]
            ]
            pending += made
            compute += sum(s for _, s in results)
            simulated += len(results)
            ran += len(made)
            if time.monotonic() - last_write >= 1.0:  # bound the number of part files
                store.write_part(pending)
                pending, last_write = [], time.monotonic()
            if on_progress:
                on_progress(len(made))
    except KeyboardInterrupt:
        interrupted = True
        client.cancel(futures)
    finally:  # whatever stopped the sweep, keep every finished run
        store.write_part(pending)
        wall = time.perf_counter() - t0
        stored = store.merge()
    return SweepSummary(
        total=plan.total,
        skipped=skipped,
        ran=ran,
        simulated=simulated,
        stored=stored,
        workers=threads,
        batch=size,
        wall_s=wall,
        compute_s=compute,
        interrupted=interrupted,
    )

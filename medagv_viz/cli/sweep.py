"""`medagv-viz sweep`: run a spec's parameter grid on a Dask cluster into a Parquet file, with a
progress bar; a rerun resumes."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from medagv_viz.cli._common import UsageError

if TYPE_CHECKING:
    from medagv_viz.experiments import SweepSpec
    from medagv_viz.ward import Ward


def add_sweep_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="parameter sweep (weights x maps x seeds x dynamic x planners) on a Dask cluster",
        description="Run every combination a SPEC.toml lists, one driven simulation as in "
        "`compare` each, on a Dask cluster; one Parquet row per run. A rerun with the same "
        "spec and --out skips the runs already stored; Ctrl+C keeps every finished run.",
    )
    p.add_argument("spec", metavar="SPEC.toml")
    p.add_argument("--out", required=True, metavar="RESULTS.parquet")
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="an existing Dask scheduler, e.g. tcp://HOST:8786 (the scheduler and its workers "
        "need medagv-viz installed)",
    )
    where.add_argument(
        "--workers", type=int, metavar="N", help="local worker processes (default: one per core)"
    )
    p.add_argument("--batch", type=int, metavar="N", help="runs per Dask task (default: automatic)")
    p.add_argument(
        "--limit", type=int, metavar="N", help="start at most N runs now; resume the rest later"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(run=run_sweep_command)


def run_sweep_command(args: argparse.Namespace) -> int:
    from medagv_viz.experiments import SpecError, load_maps, load_spec, plan_sweep

    for option in ("workers", "batch", "limit"):
        value = getattr(args, option)
        if value is not None and value < 1:
            raise UsageError(f"--{option} {value}: expected a whole number >= 1")
    try:
        import distributed  # noqa: F401
        import pyarrow  # noqa: F401
    except ImportError as exc:
        raise UsageError(
            f'sweep needs the sweep extra ({exc.name} is missing): pip install "medagv-viz[sweep]"'
        ) from None
    try:
        spec = load_spec(args.spec)
        wards = load_maps(spec)
        plan = plan_sweep(spec, args.out, wards)
        if not plan.todo:  # nothing to do: no cluster to start
            print(f"all {plan.total} runs already stored in {args.out}; nothing to do")
            return 0
        return _sweep(args, spec, wards)
    except SpecError as exc:
        raise UsageError(str(exc)) from None


def _sweep(args: argparse.Namespace, spec: SweepSpec, wards: dict[str, Ward]) -> int:
    from tqdm import tqdm

    from medagv_viz.experiments import open_client, run_sweep

    bar: tqdm | None = None

    def on_start(skipped: int, todo: int) -> None:
        nonlocal bar
        if skipped:
            print(f"{skipped} runs already in {args.out}: skipped", file=sys.stderr)
        if not args.no_progress:
            bar = tqdm(total=todo, unit="run", desc="sweep", file=sys.stderr, smoothing=0.1)

    def on_progress(n: int) -> None:
        if bar is not None:
            bar.update(n)

    with open_client(args.scheduler, args.workers) as client:
        summary = run_sweep(
            spec,
            args.out,
            client,
            wards=wards,
            batch=args.batch,
            limit=args.limit,
            on_start=on_start,
            on_progress=on_progress,
        )
        if bar is not None:
            bar.close()
    print(
        f"{summary.stored} of {summary.total} runs stored in {args.out} "
        f"({summary.ran} run now, {summary.skipped} skipped)"
    )
    if summary.simulated:
        print(
            f"{summary.simulated} simulations ({summary.ran} rows) in {summary.wall_s:.1f} s "
            f"on {summary.workers} workers, {summary.batch} per task: "
            f"{summary.runs_per_s:.2f} simulations/s; compute {summary.compute_s:.1f} s, "
            f"scheduler overhead {100 * summary.overhead:.1f}%"
        )
    if summary.interrupted:
        print("interrupted: every finished run is stored; rerun the same command to resume")
        return 130
    return 0

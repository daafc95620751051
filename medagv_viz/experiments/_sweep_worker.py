"""The Dask worker plugin of sweeps, apart so that importing experiments needs no Dask."""

from __future__ import annotations

import asyncio
from typing import Any

from distributed.diagnostics.plugin import WorkerPlugin

from medagv_viz.experiments._sweep import warm_up_once


class WarmKernels(WorkerPlugin):
    """Warm the numba kernels on every worker as it joins, in the worker's own task executor
    (off its event loop, and shut down with it), so that no run pays for loading (or
    compiling) them."""

    name = "medagv-viz-warm-kernels"

    async def setup(self, worker: Any) -> None:
        executor = worker.executors["default"]
        await asyncio.get_running_loop().run_in_executor(executor, warm_up_once)

"""A raw viser websocket client for tests: connects as a browser would (same subprotocol), drains
what the server sends, and can send any GUI message, including values no GUI would allow
(NaN, 1e9), and time websocket pings (the server's event loop answers them). Also a playing
`LiveApp` on the paper map watched by one such client (`watched_app`)."""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import msgspec.msgpack
import viser
import zstandard
from websockets.asyncio.client import ClientConnection, connect

from medagv_viz.app import LiveApp
from medagv_viz.simulation import SimConfig
from medagv_viz.ward import load_ward


class RawClient:
    """One websocket connection to a viser server on 127.0.0.1:`port`, run on its own thread."""

    def __init__(self, port: int) -> None:
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, daemon=True)
        self._thread.start()
        self._ws: ClientConnection = self._run(self._connect(port))
        self.received = 0  # websocket frames received so far
        self.notifications: list[dict[str, Any]] = []  # NotificationShowMessage fields
        # viser counts a client as connected once it reports its camera, as a browser does
        self.send(
            {
                "type": "ViewerCameraMessage",
                "wxyz": (1.0, 0.0, 0.0, 0.0),
                "position": (0.0, 0.0, 10.0),
                "fov": 0.9,
                "near": 0.01,
                "far": 1000.0,
                "image_height": 720,
                "image_width": 1280,
                "look_at": (0.0, 0.0, 0.0),
                "up_direction": (0.0, 0.0, 1.0),
            }
        )
        self._drain = asyncio.run_coroutine_threadsafe(self._receive(), self._loop)

    def _run(self, coroutine: Any, timeout: float = 30.0) -> Any:
        return asyncio.run_coroutine_threadsafe(coroutine, self._loop).result(timeout)

    async def _connect(self, port: int) -> ClientConnection:
        return await connect(
            f"ws://127.0.0.1:{port}",
            subprotocols=[f"viser-v{viser.__version__}"],  # type: ignore[list-item]
            max_size=None,
            compression=None,
        )

    async def _receive(self) -> None:
        try:
            async for frame in self._ws:
                self.received += 1
                if isinstance(frame, bytes):
                    self._read(frame)
        except Exception:  # noqa: BLE001 - the connection closed
            return

    def _read(self, frame: bytes) -> None:
        """Keep the notifications of one frame: [8 B size][8 B zstd size][zstd msgpack]..."""
        size = int.from_bytes(frame[8:16], "little")
        inner = zstandard.ZstdDecompressor().decompress(
            frame[16 : 16 + size], max_output_size=int.from_bytes(frame[:8], "little")
        )
        for message in msgspec.msgpack.decode(inner)["messages"]:
            if message.get("type") == "NotificationShowMessage":
                self.notifications.append(message)

    def send(self, message: dict[str, Any]) -> None:
        """Send one message as msgpack, e.g. {"type": "GuiUpdateMessage", ...}."""
        self._run(self._ws.send(msgspec.msgpack.encode(message)))

    def set_gui_value(self, handle: Any, value: Any) -> None:
        """What a browser sends when the user changes a GUI input (any value at all)."""
        self.send(
            {"type": "GuiUpdateMessage", "uuid": handle._impl.uuid, "updates": {"value": value}}
        )

    def ping_ms(self) -> float:
        """One websocket ping's round trip, in ms (answered by the server's event loop)."""

        async def ping() -> float:
            t0 = time.perf_counter()
            waiter = await self._ws.ping()
            await waiter
            return (time.perf_counter() - t0) * 1e3

        return float(self._run(ping()))

    def close(self) -> None:
        try:
            self._run(self._ws.close(), timeout=5.0)
        finally:
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(timeout=5.0)


def settle(app: LiveApp, ticks: int = 3) -> None:
    """Wait until the sim thread has run `ticks` more ticks: work queued before is done, and
    (playing at speed >= 1) an edit submitted before has met a step, which applies it."""
    for _ in range(ticks):
        done = threading.Event()
        app.run_in_sim_thread(done.set)
        assert done.wait(60.0), "the simulation thread stopped"


def wait_for(condition: Callable[[], object], seconds: float = 20.0) -> bool:
    """Poll `condition` until it holds (True) or `seconds` pass (its last answer)."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(0.02)
    return bool(condition())


@contextmanager
def watched_app(record_dir: Path, **options: Any) -> Iterator[tuple[LiveApp, RawClient]]:
    """A playing app on the paper map (seed 1) with one websocket client connected, so that
    time runs; `options` go to `LiveApp`."""
    ward = load_ward("paper_100")
    config = SimConfig(seed=1, preset=ward.planner.preset, planner=ward.planner)
    app = LiveApp(
        ward, port=0, config=config, record_dir=record_dir, record_on_start=False, **options
    )
    app.start()
    client: RawClient | None = None
    try:
        assert app.ready.wait(180), "the planner did not get ready"
        client = RawClient(app.port)
        assert wait_for(lambda: len(app.server.get_clients()) == 1)
        settle(app)
        yield app, client
    finally:
        if client is not None:
            client.close()
        app.stop()

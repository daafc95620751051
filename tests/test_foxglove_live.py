"""`serve --foxglove PORT`: the live run on a Foxglove WebSocket server, read by a plain
WebSocket client speaking the Foxglove protocol (advertise, subscribe, message data)."""

from __future__ import annotations

import json
import socket
import struct
import time
from pathlib import Path

import pytest
from websockets.sync.client import connect
from websockets.sync.connection import Connection
from websockets.typing import Subprotocol

from medagv_viz.app import LiveApp
from medagv_viz.cli import main
from medagv_viz.simulation import SimConfig
from medagv_viz.ward import bundled_maps_dir, load_ward

MESSAGE_DATA = 0x01  # the binary opcode of a message on a subscribed channel


def _advertised(ws: Connection, timeout: float = 10.0) -> dict[str, dict]:
    """Read the server's text messages until the channels are advertised."""
    channels: dict[str, dict] = {}
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and "/metrics" not in channels:
        message = ws.recv(timeout=deadline - time.monotonic())
        if isinstance(message, str):
            data = json.loads(message)
            if data.get("op") == "advertise":
                channels.update({c["topic"]: c for c in data["channels"]})
    return channels


def test_the_live_run_is_advertised_and_streamed_to_foxglove(tmp_path: Path) -> None:
    app = LiveApp(
        load_ward(bundled_maps_dir() / "hospital_ward.toml"),
        port=0,
        config=SimConfig(seed=0),
        record_dir=tmp_path,
        autoplay=True,
        record_on_start=False,
        foxglove_port=0,
    )
    assert app.foxglove is not None
    app.start()
    try:
        assert app.ready.wait(120), "the planner did not get ready"
        url = f"ws://127.0.0.1:{app.foxglove.port}"
        with connect(url, subprotocols=[Subprotocol("foxglove.sdk.v1")], open_timeout=10) as ws:
            channels = _advertised(ws)
            schemas = {topic: c["schemaName"] for topic, c in channels.items()}
            assert schemas["/map"] == "foxglove.Grid"
            assert schemas["/scene/pedestrians"] == "foxglove.SceneUpdate"
            assert schemas["/tf"] == "foxglove.FrameTransforms"
            assert schemas["/metrics"] == "medagv_viz.Metrics"
            subscriptions = [
                {"id": 1, "channelId": channels["/metrics"]["id"]},
                {"id": 2, "channelId": channels["/map"]["id"]},
            ]
            ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
            metrics: list[dict] = []
            maps = 0
            deadline = time.monotonic() + 30.0
            while time.monotonic() < deadline and (len(metrics) < 20 or maps == 0):
                message = ws.recv(timeout=deadline - time.monotonic())
                if isinstance(message, bytes) and message[0] == MESSAGE_DATA:
                    sub, _log_time = struct.unpack_from("<IQ", message, 1)
                    if sub == 1:
                        metrics.append(json.loads(message[13:]))
                    else:
                        maps += 1  # re-sent every 2 s for viewers who join late
        times = [m["time"] for m in metrics]
        assert len(times) >= 20 and maps >= 1
        assert times == sorted(times) and times[-1] > times[0], "the run moves on"
    finally:
        app.stop()
    port = app.foxglove.port
    with socket.socket() as probe:  # the server is gone once the app stops
        assert probe.connect_ex(("127.0.0.1", port)) != 0


def test_serve_rejects_a_busy_foxglove_port_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        assert main(["serve", "--port", "0", "--foxglove", str(port)]) == 2
    err = capsys.readouterr().err
    assert f"--foxglove {port}: port {port}" in err and "busy" in err and "--foxglove N" in err
    assert err.count("\n") == 1


@pytest.mark.parametrize("value", ["70000", "-1"])
def test_serve_rejects_an_impossible_foxglove_port(
    capsys: pytest.CaptureFixture[str], value: str
) -> None:
    assert main(["serve", f"--foxglove={value}"]) == 2
    assert "--foxglove" in capsys.readouterr().err

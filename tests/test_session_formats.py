"""One session-log format, whoever writes it: the live app's Record button (pressed before or
after the edits, driven through the app's command API without a browser) and
`simulate --record` write the same lines, carry the edit batch, and replay to the recorded hash."""

from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import Any

import pytest

from medagv_viz.app import LiveApp
from medagv_viz.cli import main
from medagv_viz.sessions import Replayer, load_session
from medagv_viz.simulation import AddObstacle, AddPedestrian, MovePedestrian, SimConfig
from medagv_viz.ward import Ward, bundled_maps_dir, load_ward

MAPS = bundled_maps_dir()
SEED = 2


def _settle(app: LiveApp) -> None:
    """Wait until the sim thread has run two ticks: queued commands and edits are applied."""
    for _ in range(2):
        done = threading.Event()
        app.run_in_sim_thread(done.set)
        assert done.wait(30.0), "the simulation thread stopped"


def _steps(app: LiveApp, n: int) -> None:
    for _ in range(n):
        app.run_in_sim_thread(app.step_once)
    _settle(app)


def _record_live(ward: Ward, directory: Path, record_first: bool) -> tuple[Path, str]:
    """Edits in three batches over two steps, recorded from the start or back-filled."""
    config = SimConfig(seed=SEED, preset=ward.planner.preset, planner=ward.planner)
    app = LiveApp(
        ward,
        port=0,
        config=config,
        record_dir=directory,
        autoplay=False,
        record_on_start=record_first,
    )
    app.start()
    try:
        assert app.ready.wait(120), "the planner did not get ready"
        assert (app.recording is not None) == record_first
        assert app.simulation is not None
        path = app.simulation.result.points
        x, y = (float(v) for v in path[len(path) // 3])
        assert app.submit(AddObstacle(x, y, 2.0))
        _settle(app)
        _steps(app, 30)
        px, py = (float(v) for v in path[len(path) // 2])
        assert app.submit(AddPedestrian(px, py, name="visitor"))
        _settle(app)
        assert app.submit(MovePedestrian("visitor", px + 1.0, py))  # a second batch, same step
        _settle(app)
        _steps(app, 30)
        if not record_first:
            app.run_in_sim_thread(app.toggle_recording)
        _steps(app, 10)
        app.run_in_sim_thread(app.toggle_recording)
        _settle(app)
        assert app.recording is None
        sha = app.simulation.outcome().trajectory_sha256
    finally:
        app.stop()
    (log,) = directory.glob("*.jsonl")
    return log, sha


def _shape(obj: Any) -> Any:
    """The structure of a JSON value: keys in order, scalar types (numbers as one type, with
    null for the non-finite ones, as `Outcome.as_dict` writes them)."""
    if isinstance(obj, dict):
        return [(k, _shape(v)) for k, v in obj.items()]
    if isinstance(obj, list):
        return [_shape(v) for v in obj]
    number = obj is None or (isinstance(obj, int | float) and not isinstance(obj, bool))
    return "number" if number else type(obj).__name__


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, str]]:
    ward = load_ward(MAPS / "paper_100.toml")
    root = tmp_path_factory.mktemp("formats")
    before = _record_live(ward, root / "before", record_first=True)
    after = _record_live(ward, root / "after", record_first=False)
    assert main(
        ["simulate", "--map", str(MAPS / "paper_100.toml"), "--seed", str(SEED), "--until", "3"]
        + ["--record", str(root / "cli"), "--json"]
    ) in (0, 1)
    (cli,) = (root / "cli").glob("*.jsonl")
    return {"before": before, "after": after, "cli": (cli, "")}


def _lines(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_record_before_and_after_the_edits_write_the_same_log(
    logs: dict[str, tuple[Path, str]],
) -> None:
    before, after = (_lines(logs[k][0]) for k in ("before", "after"))
    for lines in (before, after):
        lines[0].pop("created")
        for key in ("replan_ms_total", "replan_ms_max"):  # wall-clock timings
            lines[-1]["outcome"].pop(key)
    assert before == after  # the back-fill writes what live logging wrote, line for line
    edits = [line for line in before if line["type"] == "edit"]
    assert [(e["step"], e["batch"], e["edit"]["type"]) for e in edits] == [
        (0, 0, "AddObstacle"),
        (30, 0, "AddPedestrian"),
        (30, 1, "MovePedestrian"),
    ]
    assert before[-1]["type"] == "end" and before[-1]["steps"] == 70


def test_live_and_cli_logs_share_one_format(logs: dict[str, tuple[Path, str]]) -> None:
    live, cli = _lines(logs["before"][0]), _lines(logs["cli"][0])
    assert _shape(live[0]) == _shape(cli[0]) and live[0]["config"] == cli[0]["config"]
    assert _shape(live[-1]) == _shape(cli[-1])
    edit_shapes = {json.dumps(_shape(line), default=str) for line in live[1:-1]}
    assert len(edit_shapes) == 3  # same line keys; the edits' own fields differ by type
    assert {tuple(k for k, _ in _shape(line)) for line in live[1:-1]} == {
        ("type", "step", "batch", "time", "edit")
    }


@pytest.mark.parametrize("which", ["before", "after", "cli"])
def test_every_log_replays_to_its_recorded_hash(
    logs: dict[str, tuple[Path, str]], which: str
) -> None:
    path, live_sha = logs[which]
    session = load_session(path)
    assert session.end_outcome is not None
    recorded = session.end_outcome["trajectory_sha256"]
    assert Replayer(session).run().trajectory_sha256 == recorded
    if live_sha:
        assert recorded == live_sha
    if which != "cli":
        assert recorded == logs["before"][1]  # both orders recorded the same run

"""Session logs: record, replay bit for bit, never overwrite, reject bad files clearly."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from medagv_viz.cli import main
from medagv_viz.sessions import (
    Replayer,
    SessionFormatError,
    SessionRecorder,
    load_session,
    unique_stem,
)
from medagv_viz.simulation import AddObstacle, AddPedestrian, MovePedestrian, SimConfig
from medagv_viz.ward import bundled_maps_dir, load_ward

MAPS = bundled_maps_dir()


@pytest.fixture
def recorded(tmp_path: Path) -> tuple[Path, str]:
    """A 40 s paper-map session with an obstacle, a person and a drag, applied mid-run."""
    ward = load_ward(MAPS / "paper_100.toml")
    recorder = SessionRecorder.create(tmp_path, ward, SimConfig(seed=3))
    sim = recorder.simulation
    for step in range(800):
        if step == 100:
            sim.submit(AddObstacle(40.0, 45.0, 2.0))
        if step == 150:
            sim.submit(AddPedestrian(50.0, 52.0, name="visitor"))
        if 200 <= step < 220:
            sim.submit(MovePedestrian("visitor", 50.0 + 0.1 * (step - 200), 52.0))
        if step == 300:
            sim.apply_pending()  # a paused edit batch, as the browser makes them
        sim.step()
    path = recorder.close(sim.outcome())
    return path, sim.outcome().trajectory_sha256


def test_replay_reproduces_the_hash(recorded: tuple[Path, str]) -> None:
    path, sha = recorded
    session = load_session(path)
    assert len(session.edits) == 22 and session.end_steps == 800
    assert Replayer(session).run().trajectory_sha256 == sha


def test_replay_cli_prints_the_same_hash(
    recorded: tuple[Path, str], capsys: pytest.CaptureFixture[str]
) -> None:
    path, sha = recorded
    assert main(["replay", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["trajectory_sha256"] == sha and out["matches_recording"] is True


def test_a_crash_leaves_a_replayable_prefix(recorded: tuple[Path, str], tmp_path: Path) -> None:
    path, _ = recorded
    lines = path.read_text().splitlines(keepends=True)
    prefix = tmp_path / "crashed.jsonl.part"
    prefix.write_text("".join(lines[:5]))  # header and four edits, no end line
    session = load_session(prefix)
    assert len(session.edits) == 4 and session.end_steps is None
    Replayer(session).run(until=20.0)


def test_names_never_collide(tmp_path: Path) -> None:
    first = unique_stem(tmp_path)
    first.with_suffix(".jsonl").write_text("x")
    second = unique_stem(tmp_path)
    assert second != first and not any(tmp_path.glob(second.name + ".*"))


@pytest.mark.parametrize(
    "mutate, message",
    [
        (
            lambda ls: (
                ls[:1] + ['{"type": "edit", "step": 1, "batch": 0, "edit": {"type": "Nope"}}\n']
            ),
            r":2: bad edit: unknown edit type 'Nope'",
        ),
        (lambda ls: ls[:1] + ["not json\n"], r":2: not valid JSON"),
        (lambda ls: ls[:-1] + [ls[-1][: len(ls[-1]) // 2]], r"cut off"),
        (lambda ls: ls[1:], r":1: expected the 'session' header line first"),
        (lambda ls: [ls[0].replace('"version":1', '"version":9')], r":1: version 9"),
        (lambda ls: [ls[0], ls[2], ls[1]], r"never decrease"),
        (lambda ls: ls + [ls[1]], r"nothing may follow the 'end' line"),
        (lambda ls: [], r"empty file"),
    ],
)
def test_bad_logs_are_rejected_with_file_and_line(
    recorded: tuple[Path, str],
    tmp_path: Path,
    mutate: Callable[[list[str]], list[str]],
    message: str,
) -> None:
    path, _ = recorded
    bad = tmp_path / "bad.jsonl"
    bad.write_text("".join(mutate(path.read_text().splitlines(keepends=True))))
    with pytest.raises(SessionFormatError, match=message) as info:
        load_session(bad)
    assert str(info.value).startswith(str(bad)) and "\n" not in str(info.value)


def test_a_changed_map_is_refused(tmp_path: Path) -> None:
    map_copy = tmp_path / "paper.toml"
    shutil.copy(MAPS / "paper_100.toml", map_copy)
    recorder = SessionRecorder.create(tmp_path, load_ward(map_copy), SimConfig())
    recorder.simulation.step()
    path = recorder.close(recorder.simulation.outcome())
    map_copy.write_text(map_copy.read_text() + "\n# edited\n")
    with pytest.raises(SessionFormatError, match="changed since it was recorded"):
        load_session(path)


def test_replay_cli_reports_a_bad_file_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "x.jsonl"
    bad.write_text("{}\n")
    assert main(["replay", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(bad) in err

"""Every option list has one source (medagv_viz.ward's Literal types): the CLI's choices, the
panel's dropdowns, TOML validation, edits and session-log validation all offer the same values."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest
import viser

from medagv_viz.app._panel import build_panel
from medagv_viz.cli import build_parser
from medagv_viz.sessions import SessionFormatError, SessionRecorder, load_session
from medagv_viz.simulation import SimConfig, edit_from_dict
from medagv_viz.ward import (
    PEDESTRIAN_MODES,
    PRESETS,
    SMOOTHING_METHODS,
    SMOOTHINGS,
    THREAT_MODELS,
    TURN_MODELS,
    PlannerDefaults,
    WardFormatError,
    bundled_maps_dir,
    load_ward,
)

MAPS = bundled_maps_dir()


def _choices(parser: argparse.ArgumentParser, command: str, option: str) -> tuple[str, ...]:
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    action = next(a for a in sub.choices[command]._actions if option in a.option_strings)
    return tuple(action.choices)


def test_cli_choices_are_the_literals() -> None:
    parser = build_parser()
    for command in ("simulate", "serve"):
        assert _choices(parser, command, "--planner") == PRESETS
        assert _choices(parser, command, "--threat") == THREAT_MODELS
        assert _choices(parser, command, "--turn") == TURN_MODELS
    assert _choices(parser, "simulate", "--smoothing") == SMOOTHINGS
    assert _choices(parser, "plan", "--smoothing") == SMOOTHING_METHODS
    assert (*SMOOTHING_METHODS, "none") == SMOOTHINGS


def test_panel_dropdowns_are_the_literals() -> None:
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        panel = build_panel(server, [], None, PlannerDefaults())
        assert tuple(panel.preset.options) == PRESETS
        assert tuple(panel.threat.options) == THREAT_MODELS
        assert tuple(panel.turn.options) == TURN_MODELS
    finally:
        server.stop()


@pytest.mark.parametrize(
    "key, line, values",
    [
        ("preset", 'preset = "bogus"', PRESETS),
        ("threat", 'threat = "bogus"', THREAT_MODELS),
        ("turn", 'turn = "bogus"', TURN_MODELS),
    ],
)
def test_toml_names_the_same_values(
    tmp_path: Path, key: str, line: str, values: tuple[str, ...]
) -> None:
    text = (MAPS / "paper_100.toml").read_text()
    assert f"\n{key} = " in text
    start = text.index(f"\n{key} = ") + 1
    end = text.index("\n", start)
    bad = tmp_path / "bad.toml"
    bad.write_text(text[:start] + line + text[end:])
    with pytest.raises(WardFormatError) as info:
        load_ward(bad)
    assert all(v in str(info.value) for v in values)


def test_pedestrian_modes_and_edits_use_the_literals() -> None:
    with pytest.raises(ValueError, match="mode 'flying' is not one of"):
        edit_from_dict({"type": "AddPedestrian", "x": 1.0, "y": 1.0, "mode": "flying"})
    for mode in PEDESTRIAN_MODES:
        edit_from_dict({"type": "AddPedestrian", "x": 1.0, "y": 1.0, "mode": mode})
    with pytest.raises(ValueError, match="preset 'dijkstra' is not one of"):
        edit_from_dict({"type": "SetPlanner", "preset": "dijkstra"})


@pytest.mark.parametrize(
    "path, value", [(("smoothing",), "bezier"), (("preset",), "bogus"), (("planner", "turn"), "x")]
)
def test_session_header_options_are_checked(
    tmp_path: Path, path: tuple[str, ...], value: str
) -> None:
    ward = load_ward(MAPS / "paper_100.toml")
    recorder = SessionRecorder.create(tmp_path, ward, SimConfig(planner=ward.planner))
    log = recorder.close(recorder.simulation.outcome())
    lines = log.read_text().splitlines(keepends=True)
    header = json.loads(lines[0])
    target = header["config"]
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    log.write_text(json.dumps(header) + "\n" + "".join(lines[1:]))
    with pytest.raises(SessionFormatError, match=rf":1: config.*{path[-1]} '{value}' is not one"):
        load_session(log)

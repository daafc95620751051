"""The control panel: its widgets, built once on the shared `server.gui`.

The panel only holds handles; `LiveApp` wires their callbacks, so that what a button does
is read in one place.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import viser
import viser.uplot

from medagv_viz.ward import CROWD_MODELS, PRESETS, THREAT_MODELS, TURN_MODELS, PlannerDefaults

LAYERS = {
    "Walls": "walls",
    "Obstacles": "obstacles",
    "Inflation halos": "inflation",
    "Pedestrians": "pedestrians",
    "Conservative discs": "conservative",
    "Raw path": "raw_path",
    "Smoothed path": "smoothed_path",
    "Wavefront": "wavefront",
    "Places": "places",
    "Goal": "goal",
    "Threat heat map": "threat",
}

WAVEFRONT_HOLD = {"until the next replan": math.inf, "3 s": 3.0, "10 s": 10.0}
"""How long a replan's wavefront stays before it fades."""


@dataclass
class Panel:
    status: viser.GuiMarkdownHandle
    play: viser.GuiButtonHandle
    step: viser.GuiButtonHandle
    reset: viser.GuiButtonHandle
    speed: viser.GuiSliderHandle
    pedestrians: viser.GuiDropdownHandle
    radius: viser.GuiSliderHandle
    preset: viser.GuiDropdownHandle
    weights: tuple[viser.GuiNumberHandle, ...]
    threat: viser.GuiDropdownHandle
    turn: viser.GuiDropdownHandle
    apply_planner: viser.GuiButtonHandle
    layers: dict[str, viser.GuiCheckboxHandle]
    replay_wavefront: viser.GuiButtonHandle
    wavefront_hold: viser.GuiDropdownHandle
    metrics: viser.GuiMarkdownHandle
    plot: viser.GuiUplotHandle
    map_picker: viser.GuiDropdownHandle
    record: viser.GuiButtonHandle
    recording_status: viser.GuiMarkdownHandle


def build_panel(
    server: viser.ViserServer,
    maps: list[Path],
    current: Path | None,
    defaults: PlannerDefaults,
    crowd: str = CROWD_MODELS[0],
) -> Panel:
    gui = server.gui
    gui.configure_theme(control_width="medium")
    status = gui.add_markdown("**Starting...**")
    with gui.add_folder("Run"):
        play = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE)
        step = gui.add_button("Step", icon=viser.Icon.PLAYER_TRACK_NEXT)
        reset = gui.add_button("Reset", icon=viser.Icon.REFRESH)
        speed = gui.add_slider("Speed (x)", min=0.25, max=8.0, step=0.25, initial_value=1.0)
        # the crowd model of the run: a change restarts it (oblivious: never yield; social:
        # social force)
        pedestrians = gui.add_dropdown("Pedestrians", CROWD_MODELS, initial_value=crowd)
        replay_wavefront = gui.add_button("Slow-motion wavefront", icon=viser.Icon.WAVE_SINE)
        wavefront_hold = gui.add_dropdown(
            "Wavefront stays", tuple(WAVEFRONT_HOLD), initial_value=next(iter(WAVEFRONT_HOLD))
        )
    with gui.add_folder("Edit"):
        radius = gui.add_slider(
            "Obstacle radius (m)", min=0.2, max=5.0, step=0.1, initial_value=0.8
        )
    with gui.add_folder("Planner"):
        preset = gui.add_dropdown("Preset", PRESETS, initial_value=defaults.preset)
        labels = ("a (cost so far)", "b (heuristic)", "c (turn)", "d (threat)")
        weights = tuple(
            gui.add_number(label, initial_value=float(value), min=0.0, step=0.1)
            for label, value in zip(labels, defaults.weights, strict=True)
        )
        threat = gui.add_dropdown("Threat model", THREAT_MODELS, initial_value=defaults.threat)
        turn = gui.add_dropdown("Turn model", TURN_MODELS, initial_value=defaults.turn)
        apply_planner = gui.add_button("Apply planner settings")
    with gui.add_folder("Layers", expand_by_default=False):
        layers = {
            label: gui.add_checkbox(label, initial_value=label != "Threat heat map")
            for label in LAYERS
        }
    with gui.add_folder("Metrics"):
        metrics = gui.add_markdown("")
        plot = gui.add_uplot(
            data=(np.zeros(1), np.zeros(1), np.zeros(1)),
            series=(
                viser.uplot.Series(label="sim time (s)"),
                viser.uplot.Series(label="replan ms", stroke="#d9480f", width=2, scale="ms"),
                viser.uplot.Series(
                    label="heading change (deg)", stroke="#1971c2", width=2, scale="deg"
                ),
            ),
            scales={"x": {"time": False}, "ms": {"auto": True}, "deg": {"auto": True}},
            axes=(
                viser.uplot.Axis(),
                viser.uplot.Axis(scale="ms", label="ms"),
                viser.uplot.Axis(scale="deg", side=1, label="deg"),
            ),
            aspect=1.6,
        )
    with gui.add_folder("Session"):
        names = [p.name for p in maps] or ["(no maps found)"]
        map_picker = gui.add_dropdown(
            "Map",
            names,
            initial_value=current.name if current and current.name in names else names[0],
        )
        record = gui.add_button("Record", icon=viser.Icon.PLAYER_RECORD)
        recording_status = gui.add_markdown("")
    return Panel(
        status=status,
        play=play,
        step=step,
        reset=reset,
        speed=speed,
        pedestrians=pedestrians,
        radius=radius,
        preset=preset,
        weights=weights,
        threat=threat,
        turn=turn,
        apply_planner=apply_planner,
        layers=layers,
        replay_wavefront=replay_wavefront,
        wavefront_hold=wavefront_hold,
        metrics=metrics,
        plot=plot,
        map_picker=map_picker,
        record=record,
        recording_status=recording_status,
    )

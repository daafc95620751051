"""The Planner folder shows what the planner plans with (server side, no browser): the
simulation, given the panel's edit, must plan with exactly the weights the boxes show."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import replace

import pytest
import viser

from medagv_viz.app._panel import build_panel
from medagv_viz.app._planner_panel import PlannerPanel
from medagv_viz.simulation import SimConfig, Simulation
from medagv_viz.ward import bundled_maps_dir, load_ward

MAPS = bundled_maps_dir()


@pytest.fixture
def server() -> Iterator[viser.ViserServer]:
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield server
    server.stop()


def _boxes(panel: PlannerPanel) -> tuple[float, ...]:
    return tuple(float(w.value) for w in panel.weights)


def test_preset_and_map_switch_show_the_weights_in_use(server: viser.ViserServer) -> None:
    hospital, paper = load_ward(MAPS / "hospital_ward.toml"), load_ward(MAPS / "paper_100.toml")
    paper = replace(paper, planner=replace(paper.planner, weights=(1.0, 2.0, 0.25, 3.0)))
    p = build_panel(server, [], None, hospital.planner)
    panel = PlannerPanel(p.preset, p.weights, p.threat, p.turn, p.apply_planner)
    panel.show("improved", hospital.planner)
    assert _boxes(panel) == hospital.planner.weights
    assert panel.edit() is None and p.apply_planner.disabled  # nothing to apply

    p.preset.value = "traditional"  # type: ignore[misc]
    panel._preset_changed(None)  # what the dropdown's update callback does
    edit = panel.edit()
    assert edit is not None and not p.apply_planner.disabled
    assert p.apply_planner.label.startswith("Apply changed")
    assert [w.disabled for w in p.weights] == [False, False, True, True]
    sim = Simulation(hospital, SimConfig(seed=0))
    sim.submit(edit)
    sim.apply_pending()
    model = sim.model
    a, b = hospital.planner.weights[:2]
    assert (model.a, model.b, model.c, model.d) == _boxes(panel) == (a, b, 0.0, 0.0)
    panel.applied(edit)
    assert panel.edit() is None

    p.preset.value = "improved"  # back: the map's own c and d return
    panel._preset_changed(None)
    assert _boxes(panel) == hospital.planner.weights

    panel.show("improved", paper.planner)  # a map switch
    assert _boxes(panel) == paper.planner.weights != hospital.planner.weights
    assert panel.edit() is None
    p.weights[2].value = 2.0
    panel._mark()
    edit = panel.edit()
    assert edit is not None and edit.weights == (1.0, 2.0, 2.0, 3.0)

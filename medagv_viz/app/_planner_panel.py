"""The Planner folder, kept truthful: it shows the weights the planner plans with, follows the
preset and the map, and marks edits not yet applied.

A preset may override the map's weights ("traditional" plans with c = d = 0): the boxes show
the weights in use and lock the overridden ones, while the map's own values are kept for the
presets that use them. Apply is enabled only when something differs from what is in use.
"""

from __future__ import annotations

import math
import threading
from dataclasses import replace

import viser

from medagv_viz.planning import CostModel
from medagv_viz.simulation import MAX_WEIGHT, EditRefused, SetPlanner
from medagv_viz.ward import PRESETS, PlannerDefaults

_APPLY = "Apply planner settings"
_APPLY_CHANGED = "Apply changed planner settings"


def planned_weights(preset: str, defaults: PlannerDefaults) -> tuple[float, float, float, float]:
    """(a, b, c, d) that a preset plans with, given the map's (or the user's) defaults."""
    model = CostModel.preset(preset, defaults)  # type: ignore[arg-type]
    return (model.a, model.b, model.c, model.d)


def check_weights(weights: tuple[float, ...]) -> None:
    """Raise EditRefused unless (a, b, c, d) are finite, within [0, MAX_WEIGHT], and a > 0."""
    names = ("a (cost so far)", "b (heuristic)", "c (turn)", "d (threat)")
    for name, value in zip(names, weights, strict=True):
        if not (math.isfinite(value) and 0 <= value <= MAX_WEIGHT):
            raise EditRefused(f"{name} must be a number in [0, {MAX_WEIGHT:g}], got {value:g}")
    if not weights[0] > 0:
        raise EditRefused(f"a (cost so far) must be > 0 (it scales every step), got {weights[0]:g}")


def _locked(preset: str) -> tuple[bool, ...]:
    """Which of (a, b, c, d) the preset fixes, whatever the map says."""
    probe = (2.0, 3.0, 5.0, 7.0)
    planned = planned_weights(preset, PlannerDefaults(weights=probe))
    return tuple(p != q for p, q in zip(planned, probe, strict=True))


class PlannerPanel:
    """Binds the Planner folder's widgets to the settings in use."""

    def __init__(
        self,
        preset: viser.GuiDropdownHandle,
        weights: tuple[viser.GuiNumberHandle, ...],
        threat: viser.GuiDropdownHandle,
        turn: viser.GuiDropdownHandle,
        apply: viser.GuiButtonHandle,
    ) -> None:
        self.preset, self.weights, self.threat, self.turn, self.apply = (
            preset,
            weights,
            threat,
            turn,
            apply,
        )
        self._lock = threading.RLock()
        self._in_use: tuple[str, PlannerDefaults] = (str(preset.value), PlannerDefaults())
        self._showing = False  # set while the panel writes its own widgets
        self._filled_for = str(preset.value)  # the preset the weight boxes show
        preset.on_update(self._preset_changed)
        for widget in (*weights, threat, turn):
            widget.on_update(lambda _event: self._mark())

    def in_use(self) -> tuple[str, PlannerDefaults]:
        with self._lock:
            return self._in_use

    def show(self, preset: str, defaults: PlannerDefaults) -> None:
        """The planner now plans with `preset` over `defaults`: show exactly that."""
        with self._lock:
            self._in_use = (preset, defaults)
            self._showing = True
            try:
                self.preset.value = preset  # type: ignore[misc]
                self.threat.value = defaults.threat  # type: ignore[misc]
                self.turn.value = defaults.turn  # type: ignore[misc]
                self._fill(preset, defaults)
            finally:
                self._showing = False
            self._mark()

    def applied(self, edit: SetPlanner) -> None:
        """The simulation applied a planner edit (from any browser)."""
        with self._lock:
            _, defaults = self._in_use
            self.show(edit.preset, _merged(defaults, edit))

    def edit(self) -> SetPlanner | None:
        """The edit that makes the planner match the panel, or None if it already does.

        Raises EditRefused for values the planner cannot use (a = 0, negative, NaN, huge,
        an unknown preset or model: the GUI's limits are advice, a websocket client can send
        anything), after putting the values in use back into the panel.
        """
        with self._lock:
            try:
                check_weights(tuple(float(box.value) for box in self.weights))
                preset, defaults = self._chosen()
                if (preset, defaults) == self._in_use:
                    return None
                return SetPlanner(preset, defaults.weights, defaults.threat, defaults.turn)  # type: ignore[arg-type]
            except ValueError as exc:  # EditRefused, or the map's settings refusing a value
                self.show(*self._in_use)
                raise EditRefused(f"{exc}; the panel shows the settings in use") from None

    def _chosen(self) -> tuple[str, PlannerDefaults]:
        """What the widgets ask for; a locked weight keeps the value the map gives it."""
        preset = str(self.preset.value)
        _, defaults = self._in_use
        locked = _locked(self._filled_for)
        weights = tuple(
            kept if lock else float(box.value)
            for box, kept, lock in zip(self.weights, defaults.weights, locked, strict=True)
        )
        chosen = replace(
            defaults,
            weights=weights,  # type: ignore[arg-type]
            threat=str(self.threat.value),  # type: ignore[arg-type]
            turn=str(self.turn.value),  # type: ignore[arg-type]
        )
        return preset, chosen

    def _fill(self, preset: str, defaults: PlannerDefaults) -> None:
        self._filled_for = preset
        for box, value, lock in zip(
            self.weights, planned_weights(preset, defaults), _locked(preset), strict=True
        ):
            box.value = float(value)  # type: ignore[misc]
            box.disabled = lock

    def _preset_changed(self, _event: object) -> None:
        """Show the weights the newly chosen preset would plan with."""
        with self._lock:
            if self._showing:
                return
            if self.preset.value not in PRESETS:  # sent by hand: guard_choice puts one back
                return
            _, defaults = self._chosen()
            self._showing = True
            try:
                self._fill(str(self.preset.value), defaults)
            finally:
                self._showing = False
            self._mark()

    def _mark(self) -> None:
        with self._lock:
            if self._showing:
                return
            try:
                dirty = self._chosen() != self._in_use
            except ValueError:  # a value the planner cannot use: Apply will say why
                dirty = True
            self.apply.label = _APPLY_CHANGED if dirty else _APPLY
            self.apply.color = "orange" if dirty else None
            self.apply.disabled = not dirty


def _merged(defaults: PlannerDefaults, edit: SetPlanner) -> PlannerDefaults:
    """The defaults after a planner edit, as the simulation merges them."""
    if edit.weights is not None:
        defaults = replace(defaults, weights=tuple(edit.weights))  # type: ignore[arg-type]
    if edit.threat is not None:
        defaults = replace(defaults, threat=edit.threat)
    if edit.turn is not None:
        defaults = replace(defaults, turn=edit.turn)
    return defaults

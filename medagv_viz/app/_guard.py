"""Fault containment and server-side input checks for the live app.

The simulation thread is the one thing the live view cannot lose: an unexpected exception in
it is logged with its traceback, shown once as a red notification in every browser, and the
loop goes on (as viser's own callback pool does). Values arrive from browsers as whatever a
websocket client sends: the GUI's min/max are advice, so each value is checked here again.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable
from typing import Any, Literal

import viser
from viser._messages import GuiUpdateMessage

log = logging.getLogger("medagv_viz.app")

Notify = Callable[[str, str, Literal["red"]], None]
"""`notify(title, body, "red")`: tell every browser."""


class Faults:
    """Contains exceptions raised by the simulation thread's work; see `guard`."""

    def __init__(self, notify: Notify) -> None:
        self._notify = notify
        self._shown: set[tuple[str, str, str]] = set()
        self._lock = threading.Lock()
        self.count = 0  # faults contained so far

    def guard(self, what: str, action: Callable[[], None]) -> bool:
        """Run `action`; on an exception log its traceback, tell the browsers (once per
        distinct fault, so a fault that recurs every tick does not flood them) and return
        False, so that the caller's loop goes on."""
        try:
            action()
            return True
        except Exception as exc:
            self.contain(what, exc)
            return False

    def contain(self, what: str, exc: Exception) -> None:
        log.error("medagv-viz: %s failed; the simulation goes on", what, exc_info=exc)
        key = (what, type(exc).__name__, str(exc))
        with self._lock:
            self.count += 1
            new = key not in self._shown
            if new:
                self._shown.add(key)
        if new:
            try:
                self._notify(
                    "Internal error",
                    f"{what} failed ({type(exc).__name__}: {exc}). The simulation goes on; "
                    "the traceback is in the terminal.",
                    "red",
                )
            except Exception:  # noqa: BLE001 - telling the browsers must not fail the loop
                log.exception("medagv-viz: could not notify the browsers")


def in_range(value: object, low: float, high: float) -> float | None:
    """`value` as a float if it is a finite number within [low, high], else None."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    number = float(value)
    return number if math.isfinite(number) and low <= number <= high else None


def clamped(value: object, low: float, high: float, fallback: float) -> float:
    """`value` clamped into [low, high]; `fallback` for a value that is not a number (NaN)."""
    if isinstance(value, bool) or not isinstance(value, int | float) or math.isnan(value):
        return fallback
    return min(max(float(value), low), high)


Refuse = Callable[[viser.ClientHandle | None, str, str], None]
"""`refuse(client, title, body)`: tell the browser that sent a refused value (everyone if None)."""


def guard_slider(
    handle: viser.GuiSliderHandle, low: float, high: float, notify: Refuse
) -> Callable[[], float]:
    """Keep a slider's value a finite number within [low, high] on the server.

    A refused value (NaN, 1e9, a string) is replaced by the value in use (the nearest bound
    for an out-of-range number, the last good value for one that is not a number) and the
    browser that sent it is told. Returns a reader that is always safe to use, even in the
    moment between a bad value arriving and this check replacing it.
    """
    last = [clamped(handle.value, low, high, low)]

    @handle.on_update
    def _(event: viser.GuiEvent) -> None:
        value = handle.value
        good = in_range(value, low, high)
        if good is not None:
            last[0] = good
            return
        fixed = clamped(value, low, high, last[0])
        last[0] = fixed
        handle.value = fixed  # type: ignore[misc]
        notify(
            event.client,
            f"{handle.label}: value refused",
            f"{value!r} is outside [{low:g}, {high:g}]; using {fixed:g}.",
        )

    def read() -> float:
        return clamped(handle.value, low, high, last[0])

    return read


def guard_choice(handle: viser.GuiDropdownHandle, notify: Refuse) -> Callable[[], str]:
    """Keep a dropdown's value one of its options on the server.

    viser turns whatever a websocket client sends into a string (NaN becomes "nan"), so any
    value may arrive. One that is not an option is replaced by the last good one and the
    browser that sent it is told. Returns a reader that is always an option, even in the
    moment before this check replaces a bad value (callbacks run concurrently).
    """
    first = str(handle.value)
    last = [first if first in handle.options else str(handle.options[0])]

    @handle.on_update
    def _(event: viser.GuiEvent) -> None:
        value = handle.value
        if value in handle.options:
            last[0] = str(value)
            return
        handle.value = last[0]  # type: ignore[misc]
        notify(
            event.client,
            f"{handle.label}: value refused",
            f"{str(value)[:60]!r} is not one of its options; using {last[0]!r}.",
        )

    def read() -> str:
        value = str(handle.value)
        return value if value in handle.options else last[0]

    return read


def accept_only_values(server: viser.ViserServer) -> None:
    """Let browsers change only widgets' values.

    viser 1.1.1 copies every field a `GuiUpdateMessage` names onto the widget's internal
    state (`viser/_gui_api.py`, `_handle_gui_updates`): a websocket client sending
    `{"update_cb": []}` removes a widget's callbacks (these checks with them), `{"gui_api": 1}`
    makes every later write to it fail. viser's own client only ever sends `value`, so the
    server's and each browser's update handlers are wrapped to drop anything else.
    """
    _wrap_gui_updates(server.gui, say=True)  # every browser's messages reach this one too

    @server.on_client_connect
    async def _(client: viser.ClientHandle) -> None:  # async: runs before its first message
        _wrap_gui_updates(client.gui, say=False)


def _wrap_gui_updates(gui: Any, say: bool) -> None:
    handlers = gui._websock_interface._incoming_handlers.get(GuiUpdateMessage, [])
    handlers[:] = [_only_values(handler, say) for handler in handlers]


def _only_values(handler: Callable[..., Any], say: bool) -> Callable[..., Any]:
    async def only_values(client_id: int, message: GuiUpdateMessage) -> None:
        others = set(message.updates) - {"value"}
        if not others:
            await handler(client_id, message)
        elif say:
            log.warning("medagv-viz: dropped a browser's update of %s", ", ".join(sorted(others)))

    return only_values

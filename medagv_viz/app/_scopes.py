"""Where a layer is drawn: the shared scene and each browser's own copy of it.

World state is shared, the view is per browser: layers whose look a browser may set itself
(opacity) are drawn once in the shared scene (what recordings capture) and once more on the
scene of every connected browser, which viser shows in place of the shared node of the same
name. Every browser has its copy from its connection on, so which variant a browser sees
never switches back and forth (viser 1.1.1 sends a browser's own messages and the shared ones
through two independent queues: a copy made or removed later races the shared updates).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterable, Iterator
from contextlib import AbstractContextManager
from dataclasses import dataclass

import viser

ScopeKey = int | None
"""None for the shared scene, else a browser's client id."""


@dataclass
class Scope:
    """One place a layer is drawn, with that place's opacity (0-1) per layer."""

    key: ScopeKey
    scene: viser.SceneApi
    atomic: Callable[[], AbstractContextManager[None]]
    opacity: dict[str, float]
    client: viser.ClientHandle | None = None


def shared_scope(server: viser.ViserServer, opacity: dict[str, float]) -> Scope:
    return Scope(None, server.scene, server.atomic, opacity)


def client_scope(client: viser.ClientHandle, opacity: dict[str, float]) -> Scope:
    return Scope(client.client_id, client.scene, client.atomic, opacity, client)


@contextlib.contextmanager
def atomic_all(scopes: Iterable[Scope]) -> Iterator[None]:
    """Group one update's messages in every scope (each scope has its own queue)."""
    with contextlib.ExitStack() as stack:
        for scope in scopes:
            stack.enter_context(scope.atomic())
        yield

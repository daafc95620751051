"""Demo recordings of the live view: the session log, a `.viser` scene recording and a
self-contained HTML player, written under one fresh name that never overwrites another."""

from __future__ import annotations

import base64
import os
import tempfile
from pathlib import Path

import viser

from medagv_viz.sessions import Session, SessionLog, unique_stem
from medagv_viz.simulation import Outcome, SimConfig, Simulation
from medagv_viz.ward import Ward

_EMBED_MARK = 'window.__VISER_EMBED_DATA__="'


def write_atomically(path: Path, data: bytes) -> None:
    """Write to a temporary file beside `path`, then rename: readers never see half a file."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class Recording:
    """One recording in progress: edits go to the session log as they are applied, scene
    messages to viser's serializer; `frame(dt)` advances the recording's clock.

    The session log always replays from step 0 (it starts with the edits made before the
    Record button was pressed); the `.viser` scene recording shows from the press onwards.
    """

    def __init__(
        self,
        server: viser.ViserServer,
        directory: Path,
        ward: Ward,
        config: SimConfig,
        simulation: Simulation,
        branch_of: Session | None = None,
    ) -> None:
        self.stem = unique_stem(directory)
        self.log = SessionLog(
            self.stem, ward, config, parent=str(branch_of.path) if branch_of else None
        )
        # The log replays from the start: it repeats every edit applied before it began.
        for step, batch, edit in simulation.applied:
            self.log.write_edit(step, batch, step * config.dt, edit)
        self._simulation = simulation
        simulation.listeners.append(self.log.on_event)
        self._serializer = server.get_scene_serializer()

    def frame(self, dt: float) -> None:
        self._serializer.insert_sleep(dt)

    def finish(self, outcome: Outcome) -> list[Path]:
        """Close the log and write the `.viser` and `.html` files; returns the paths."""
        self._simulation.listeners.remove(self.log.on_event)
        log_path = self.log.close(self._simulation.steps, outcome)
        viser_path = self.stem.with_suffix(".viser")
        html_path = self.stem.with_suffix(".html")
        # The serializer may be read once; its HTML player embeds the .viser bytes in base64.
        html = self._serializer.as_html()
        embedded = html.split(_EMBED_MARK, 1)[1].split('"', 1)[0]
        write_atomically(viser_path, base64.b64decode(embedded))
        write_atomically(html_path, html.encode("utf-8"))
        return [log_path, viser_path, html_path]

"""Demo recordings of the live view: the session log, a `.viser` scene recording and a
self-contained HTML player, written under one fresh name that never overwrites another."""

from __future__ import annotations

import base64
import os
import tempfile
from pathlib import Path

import viser

from medagv_viz.sessions import RunSeries, Session, SessionRecorder, report_html, with_report
from medagv_viz.simulation import Outcome, Simulation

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
    """One recording in progress: the session log follows the simulation's event stream (see
    `SessionRecorder.attach`), scene messages go to viser's serializer; `frame(dt)` advances
    the recording's clock and samples the run for the plot beside the HTML player.

    The session log always replays from step 0 (it starts with the edits made before the
    Record button was pressed); the `.viser` scene recording shows from the press onwards.
    """

    def __init__(
        self,
        server: viser.ViserServer,
        directory: Path,
        simulation: Simulation,
        branch_of: Session | None = None,
    ) -> None:
        parent = str(branch_of.path) if branch_of else None
        self._recorder = SessionRecorder.attach(directory, simulation, parent)
        self.stem = self._recorder.stem
        self._serializer = server.get_scene_serializer()
        self._series = RunSeries(simulation)
        self._title = f"{simulation.ward.name}: {self.stem.name}"

    def frame(self, dt: float) -> None:
        self._serializer.insert_sleep(dt)
        self._series.sample()

    def finish(self, outcome: Outcome) -> list[Path]:
        """Close the log and write the `.viser` and `.html` files (the player with the run's
        metrics and plot beside the scene); returns the paths."""
        log_path = self._recorder.close(outcome)
        viser_path = self.stem.with_suffix(".viser")
        html_path = self.stem.with_suffix(".html")
        # The serializer may be read once; its HTML player embeds the .viser bytes in base64.
        html = self._serializer.as_html()
        embedded = html.split(_EMBED_MARK, 1)[1].split('"', 1)[0]
        write_atomically(viser_path, base64.b64decode(embedded))
        page = with_report(html, report_html(outcome, self._series, self._title))
        write_atomically(html_path, page.encode("utf-8"))
        return [log_path, viser_path, html_path]

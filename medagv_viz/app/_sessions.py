"""Recording and replay take-over in the live app: the Record button, `--record`, and the
moment a user edits a `--replay` and branches a new recording off it. Runs on the simulation
thread (through `LiveApp.run_in_sim_thread`)."""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

from medagv_viz.app._recording import Recording
from medagv_viz.sessions import export_commands

if TYPE_CHECKING:
    from medagv_viz.app._live import LiveApp

log = logging.getLogger(__name__)


class SessionControl:
    """The recording in progress (if any) of one `LiveApp`, started, finished or branched."""

    def __init__(self, app: LiveApp, record_on_start: bool) -> None:
        self.app = app
        self.recording: Recording | None = None
        self.record_on_start = record_on_start

    def toggle(self) -> None:
        if self.recording is None:
            self.start()
        else:
            self.finish()

    def start(self) -> None:
        app = self.app
        assert app.simulation is not None
        if app.ward.source is None:
            app.notify("Cannot record", "Only maps loaded from a file can be recorded.", "red")
            return
        self.recording = Recording(app.server, app.record_dir, app.simulation)
        app.panel.record.label = "Stop recording"
        app.panel.recording_status.content = f"Recording **{self.recording.stem.name}**"

    def finish(self) -> None:
        app = self.app
        assert self.recording is not None and app.simulation is not None
        paths = self.recording.finish(app.simulation.outcome())
        self.recording = None
        app.panel.record.label = "Record"
        names = ", ".join(p.name for p in paths)
        commands = export_commands(paths[0])
        app.panel.recording_status.content = f"Saved {names} in {paths[0].parent}. " + (
            "Export (Foxglove MCAP, video, ROS 2 bag): " + "; ".join(f"`{c}`" for c in commands)
        )
        app.notify("Recording saved", f"{names} in {paths[0].parent}. Export: {commands[0]}")
        log.info("recorded %s", ", ".join(map(str, paths)))

    def take_over(self) -> None:
        """The user edits a replay: stop feeding the log and branch a new recording."""
        app = self.app
        replayer = app.replayer
        session = app.replay_session
        if replayer is None or app.simulation is None or session is None:
            return
        replayer.take_over()
        app.replayer = None
        app.replay_session = None
        self.recording = Recording(
            app.server, session.path.parent, app.simulation, branch_of=session
        )
        app.panel.recording_status.content = f"Branched into **{self.recording.stem.name}**"
        app.panel.status.content = app.status_text()
        app.notify("Took over", f"Your edits branch into {self.recording.stem.name}.jsonl")

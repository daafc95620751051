"""Session logs: the map, the configuration, the seed and every applied edit with its step and
batch, in JSON Lines, flushed line by line so that a crash leaves a replayable prefix.

One writer (`SessionLog`, fed by the simulation's event stream, back-filled with the edits made
before recording began), one reader (`load_session`), one format, whoever records: the
`simulate --record` command, the Record button, or a replay taken over by the user.

A log is written to `NAME.jsonl.part` and renamed to `NAME.jsonl` when the session ends.
Replaying it re-runs the simulation headless and reproduces the trajectory bit for bit.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from medagv_viz.simulation import (
    Edit,
    EditApplied,
    Event,
    Outcome,
    SimConfig,
    Simulation,
    Subscriber,
    Subscription,
    edit_from_dict,
    edit_to_dict,
)
from medagv_viz.ward import PlannerDefaults, Ward, literal_choices, load_ward

FORMAT_VERSION = 1


class SessionFormatError(ValueError):
    """A session log that cannot be replayed; the message names the file and the line."""


def file_sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def unique_stem(directory: Path, prefix: str = "session") -> Path:
    """A fresh `DIR/prefix-YYYYmmdd-HHMMSS[-N]` that no earlier recording uses in any form."""
    directory.mkdir(parents=True, exist_ok=True)
    base = f"{prefix}-{time.strftime('%Y%m%d-%H%M%S')}"
    n = 0
    while True:
        stem = directory / (base if n == 0 else f"{base}-{n}")
        if not any(directory.glob(stem.name + ".*")):
            return stem
        n += 1


def _config_to_dict(config: SimConfig) -> dict[str, Any]:
    return dataclasses.asdict(config)


def _check_choices(cls: type, data: dict[str, Any], where: str) -> None:
    """Option fields hold one of their allowed values (the same lists the CLI offers)."""
    for name, allowed in literal_choices(cls).items():
        if name in data and data[name] not in allowed:
            raise SessionFormatError(
                f"{where}: {name} {data[name]!r} is not one of "
                f"{', '.join(repr(v) for v in allowed)}"
            )


def _config_from_dict(data: dict[str, Any], where: str) -> SimConfig:
    data = dict(data)
    _check_choices(SimConfig, data, f"{where} config")
    planner = data.get("planner")
    if planner is not None:
        planner = dict(planner)
        _check_choices(PlannerDefaults, planner, f"{where} config.planner")
        planner["weights"] = tuple(planner["weights"])
        data["planner"] = PlannerDefaults(**planner)
    # settings that later versions dropped (e.g. "patience": people no longer yield) are
    # ignored, so that older logs still replay
    known = {f.name for f in dataclasses.fields(SimConfig)}
    return SimConfig(**{k: v for k, v in data.items() if k in known})


class SessionLog:
    """Appends one JSON object per line and flushes it, so that nothing written is lost."""

    def __init__(self, stem: Path, ward: Ward, config: SimConfig, parent: str | None = None):
        if ward.source is None:
            raise ValueError("a session can only be recorded for a ward loaded from a file")
        self.stem = stem
        self.part = stem.with_suffix(".jsonl.part")
        self.path = stem.with_suffix(".jsonl")
        self._file: IO[str] | None = open(self.part, "x", encoding="utf-8")  # noqa: SIM115
        self._subscription: Subscription | None = None
        self._write(
            {
                "type": "session",
                "version": FORMAT_VERSION,
                "map": str(Path(ward.source).resolve()),
                "map_sha256": file_sha256(Path(ward.source)),
                "config": _config_to_dict(config),
                "parent": parent,
                "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            }
        )

    def _write(self, obj: dict[str, Any]) -> None:
        assert self._file is not None, "the session log is closed"
        self._file.write(json.dumps(obj, separators=(",", ":")) + "\n")
        self._file.flush()

    def follow(self, simulation: Simulation) -> None:
        """Log every edit the simulation has applied and will apply, from step 0 on."""
        assert self._subscription is None, "a session log follows one simulation"
        self._subscription = simulation.subscribe(self._on_event, past_edits=True)

    def _on_event(self, event: Event) -> None:
        if isinstance(event, EditApplied):
            self._write(
                {
                    "type": "edit",
                    "step": event.step,
                    "batch": event.batch,
                    "time": event.time,
                    "edit": edit_to_dict(event.edit),
                }
            )

    def close(self, steps: int, outcome: Outcome) -> Path:
        """Write the end record and give the log its final name (atomically)."""
        if self._subscription is not None:
            self._subscription.close()
            self._subscription = None
        self._write({"type": "end", "steps": steps, "outcome": outcome.as_dict()})
        assert self._file is not None
        os.fsync(self._file.fileno())
        self._file.close()
        self._file = None
        os.replace(self.part, self.path)
        return self.path


@dataclass(frozen=True)
class Session:
    """A parsed session log: what to build and which edits to apply before which steps."""

    path: Path
    map_path: Path
    config: SimConfig
    edits: tuple[tuple[int, int, Edit], ...]  # (step, batch within the step, edit)
    end_steps: int | None
    end_outcome: dict[str, Any] | None
    parent: str | None

    def load_ward(self) -> Ward:
        return load_ward(self.map_path)


def _lines(path: Path) -> Iterator[tuple[int, str, bool]]:
    with open(path, encoding="utf-8") as f:
        for number, line in enumerate(f, start=1):
            yield number, line, line.endswith("\n")


def load_session(path: str | os.PathLike[str]) -> Session:
    """Parse and check a session log; every problem is one line naming file and line."""
    path = Path(path)
    if not path.exists():
        raise SessionFormatError(f"{path}: file not found")
    header: dict[str, Any] | None = None
    edits: list[tuple[int, int, Edit]] = []
    end: dict[str, Any] | None = None
    last = (-1, -1)
    for number, text, complete in _lines(path):
        where = f"{path}:{number}"
        if not text.strip():
            continue
        try:
            obj = json.loads(text)
        except json.JSONDecodeError as exc:
            if not complete:
                raise SessionFormatError(
                    f"{where}: the last line is cut off (the recording stopped mid-line); "
                    f"delete that line to replay the rest"
                ) from None
            raise SessionFormatError(f"{where}: not valid JSON ({exc.msg})") from None
        if not isinstance(obj, dict) or "type" not in obj:
            raise SessionFormatError(f"{where}: expected a JSON object with a 'type' field")
        kind = obj["type"]
        if header is None:
            if kind != "session":
                raise SessionFormatError(f"{where}: expected the 'session' header line first")
            if obj.get("version") != FORMAT_VERSION:
                raise SessionFormatError(
                    f"{where}: version {obj.get('version')!r} is not supported "
                    f"(this medagv-viz reads version {FORMAT_VERSION})"
                )
            header = obj
            continue
        if end is not None:
            raise SessionFormatError(f"{where}: nothing may follow the 'end' line")
        if kind == "edit":
            step, batch = obj.get("step"), obj.get("batch")
            if not isinstance(step, int) or not isinstance(batch, int) or (step, batch) < last:
                raise SessionFormatError(
                    f"{where}: 'step' and 'batch' must be integers that never decrease, "
                    f"got {step!r}, {batch!r}"
                )
            try:
                edit = edit_from_dict(obj.get("edit") or {})
            except (ValueError, TypeError) as exc:
                raise SessionFormatError(f"{where}: bad edit: {exc}") from None
            edits.append((step, batch, edit))
            last = (step, batch)
        elif kind == "end":
            if not isinstance(obj.get("steps"), int):
                raise SessionFormatError(f"{where}: the 'end' line needs an integer 'steps'")
            end = obj
        else:
            raise SessionFormatError(f"{where}: unknown line type {kind!r}")
    if header is None:
        raise SessionFormatError(f"{path}: empty file; expected a 'session' header line")
    try:
        config = _config_from_dict(header["config"], f"{path}:1:")
        map_path = Path(header["map"])
    except (KeyError, TypeError) as exc:
        raise SessionFormatError(f"{path}:1: bad session header: {exc}") from None
    if not map_path.exists():
        raise SessionFormatError(f"{path}:1: the recorded map {map_path} no longer exists")
    if header.get("map_sha256") and file_sha256(map_path) != header["map_sha256"]:
        raise SessionFormatError(
            f"{path}:1: the map {map_path} changed since it was recorded; replay needs the "
            f"same file"
        )
    return Session(
        path=path,
        map_path=map_path,
        config=config,
        edits=tuple(edits),
        end_steps=end["steps"] if end else None,
        end_outcome=end.get("outcome") if end else None,
        parent=header.get("parent"),
    )


class Replayer:
    """Feeds a session's edits into a fresh simulation at the recorded steps."""

    def __init__(self, session: Session, subscribers: Iterable[Subscriber] = ()) -> None:
        self.session = session
        self.simulation = Simulation(session.load_ward(), session.config, subscribers)
        self._next = 0

    @property
    def finished(self) -> bool:
        end = self.session.end_steps
        sim = self.simulation
        if end is not None:
            return sim.steps >= end
        return self._next >= len(self.session.edits) and sim.mode == "done"

    def step(self) -> None:
        """Apply this step's recorded edit batches, each as it was applied, then step."""
        edits = self.session.edits
        sim = self.simulation
        while self._next < len(edits) and edits[self._next][0] <= sim.steps:
            batch = edits[self._next][1]
            while (
                self._next < len(edits)
                and edits[self._next][0] <= sim.steps
                and edits[self._next][1] == batch
            ):
                sim.submit(edits[self._next][2], check=False)
                self._next += 1
            sim.apply_pending()
        sim.step()

    def take_over(self) -> None:
        """Stop feeding recorded edits: from here on the user steers."""
        self._next = len(self.session.edits)

    def run(self, until: float = 3600.0) -> Outcome:
        while not self.finished and self.simulation.time < until - 1e-9:
            self.step()
        return self.simulation.outcome()


class SessionRecorder:
    """A simulation and the session log that follows it, under a fresh name in a directory.

    `create` starts a new simulation (`simulate --record`); `attach` records one already
    running (the Record button, a replay taken over), back-filling the edits made so far.
    """

    def __init__(self, log: SessionLog, simulation: Simulation) -> None:
        self.log = log
        self.simulation = simulation
        log.follow(simulation)

    @property
    def stem(self) -> Path:
        return self.log.stem

    @classmethod
    def create(
        cls, directory: str | os.PathLike[str], ward: Ward, config: SimConfig
    ) -> SessionRecorder:
        return cls.attach(directory, Simulation(ward, config))

    @classmethod
    def attach(
        cls,
        directory: str | os.PathLike[str],
        simulation: Simulation,
        parent: str | None = None,
    ) -> SessionRecorder:
        stem = unique_stem(Path(directory))
        return cls(SessionLog(stem, simulation.ward, simulation.config, parent), simulation)

    def run(self, until: float) -> Outcome:
        return self.simulation.run(until)

    def close(self, outcome: Outcome) -> Path:
        return self.log.close(self.simulation.steps, outcome)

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
import tempfile
import time
from collections.abc import Iterable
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
from medagv_viz.ward import PlannerDefaults, Ward, WardFormatError, literal_choices, load_ward

FORMAT_VERSION = 1


MAX_LOG_BYTES = 512 * 1024 * 1024  # a session log is text; beyond this it is not one


class SessionFormatError(ValueError):
    """A session log that cannot be replayed; the message names the file and the line."""


class RecordingError(ValueError):
    """A recording that cannot be written where asked (a file, no permission, no room)."""


def check_record_dir(path: str | os.PathLike[str]) -> Path:
    """The directory recordings go to: created if missing, and proven writable now, so that a
    bad `--record` is one line before anything runs, not a crash at the first write."""
    if str(path).strip() == "":
        raise RecordingError("empty path; pass a directory, e.g. --record recordings")
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise RecordingError("is a file, not a directory; pass a directory for the recordings")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise RecordingError(f"cannot write recordings there ({reason})") from None
    return folder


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
            raise ValueError(
                f"{where}.{name} {data[name]!r} is not one of {', '.join(repr(v) for v in allowed)}"
            )


def _config_from_dict(data: Any) -> SimConfig:
    """A `SimConfig` from a log's header; ValueError names the field that is wrong."""
    if not isinstance(data, dict):
        raise ValueError(f"'config' must be an object, got {_short(data)}")
    data = dict(data)
    _check_choices(SimConfig, data, "config")
    planner = data.get("planner")
    if planner is not None:
        if not isinstance(planner, dict):
            raise ValueError(f"'config.planner' must be an object or null, got {_short(planner)}")
        planner = dict(planner)
        _check_choices(PlannerDefaults, planner, "config.planner")
        if isinstance(planner.get("weights"), list):
            planner["weights"] = tuple(planner["weights"])
        try:
            data["planner"] = PlannerDefaults(**planner)
        except TypeError as exc:
            raise ValueError(f"config.planner: {_unexpected(exc)}") from None
        except ValueError as exc:
            raise ValueError(f"config.planner.{exc}") from None
    # settings that later versions dropped (e.g. "patience": people no longer yield) are
    # ignored, so that older logs still replay
    known = {f.name for f in dataclasses.fields(SimConfig)}
    try:
        return SimConfig(**{k: v for k, v in data.items() if k in known})
    except TypeError as exc:
        raise ValueError(f"config: {_unexpected(exc)}") from None
    except ValueError as exc:
        raise ValueError(f"config.{exc}") from None


def _unexpected(exc: TypeError) -> str:
    """`__init__() got an unexpected keyword argument 'x'` as `unknown field 'x'`."""
    text = str(exc)
    if "unexpected keyword argument" in text:
        return "unknown field " + text.rsplit(" ", 1)[-1]
    return text.split("() ", 1)[-1]


def _short(value: Any) -> str:
    text = json.dumps(value, default=str)
    return text if len(text) <= 60 else text[:57] + "..."


def _refuse_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a number JSON allows")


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
        """The recorded map; a map that no longer loads is this log's error, line 1."""
        try:
            return load_ward(self.map_path)
        except WardFormatError as exc:
            raise SessionFormatError(
                f"{self.path}:1: the recorded map does not load: {exc}"
            ) from None


def _read_lines(path: Path) -> list[str]:
    """The log's lines; a directory, a binary file (a `.viser` scene recording passed by
    mistake) or an unreadable file is one line naming it."""
    if path.is_dir():
        raise SessionFormatError(f"{path}: is a directory; expected a session-....jsonl file")
    try:
        size = path.stat().st_size
        if size > MAX_LOG_BYTES:
            raise SessionFormatError(
                f"{path}: {size:,} bytes; a session log is at most {MAX_LOG_BYTES:,} bytes"
            )
        data = path.read_bytes()
    except OSError as exc:
        raise SessionFormatError(f"{path}: cannot read ({exc.strerror})") from None
    hint = (
        " (a .viser file is a scene recording: open the .html player beside it; "
        "replay takes the session-....jsonl)"
        if path.suffix == ".viser"
        else ""
    )
    if b"\0" in data[:65536]:
        raise SessionFormatError(f"{path}: binary data, not a session log{hint}")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SessionFormatError(
            f"{path}: not UTF-8 text at byte {exc.start}, not a session log{hint}"
        ) from None
    return text.splitlines(keepends=True)


def _parse_line(text: str, where: str, complete: bool) -> Any:
    try:
        return json.loads(text, parse_constant=_refuse_constant)
    except json.JSONDecodeError as exc:
        if not complete:
            raise SessionFormatError(
                f"{where}: the last line is cut off (the recording stopped mid-line); "
                f"delete that line to replay the rest"
            ) from None
        raise SessionFormatError(f"{where}: not valid JSON ({exc.msg})") from None
    except RecursionError:
        raise SessionFormatError(f"{where}: JSON nested too deeply to be a session line") from None
    except ValueError as exc:
        raise SessionFormatError(f"{where}: not valid JSON ({exc})") from None


def _step_number(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and 0 <= value < 2**62


def load_session(path: str | os.PathLike[str]) -> Session:
    """Parse and check a session log; every problem is one line naming file and line."""
    path = Path(path)
    if not path.exists():
        raise SessionFormatError(f"{path}: file not found")
    header: dict[str, Any] | None = None
    edits: list[tuple[int, int, Edit]] = []
    end: dict[str, Any] | None = None
    last = (-1, -1)
    for number, text in enumerate(_read_lines(path), start=1):
        where = f"{path}:{number}"
        if not text.strip():
            continue
        obj = _parse_line(text, where, text.endswith("\n"))
        if not isinstance(obj, dict) or "type" not in obj:
            raise SessionFormatError(f"{where}: expected a JSON object with a 'type' field")
        kind = obj["type"]
        if header is None:
            if kind != "session":
                raise SessionFormatError(f"{where}: expected the 'session' header line first")
            if obj.get("version") != FORMAT_VERSION or isinstance(obj.get("version"), bool):
                raise SessionFormatError(
                    f"{where}: version {_short(obj.get('version'))} is not supported "
                    f"(this medagv-viz reads version {FORMAT_VERSION})"
                )
            header = obj
            continue
        if end is not None:
            raise SessionFormatError(f"{where}: nothing may follow the 'end' line")
        if kind == "edit":
            step: Any = obj.get("step")
            batch: Any = obj.get("batch")
            if not (_step_number(step) and _step_number(batch)) or (step, batch) < last:
                raise SessionFormatError(
                    f"{where}: 'step' and 'batch' must be whole numbers >= 0 that never "
                    f"decrease, got {_short(step)}, {_short(batch)}"
                )
            try:
                edit = edit_from_dict(obj.get("edit"))  # type: ignore[arg-type]
            except (ValueError, TypeError) as exc:
                raise SessionFormatError(f"{where}: bad edit: {exc}") from None
            edits.append((step, batch, edit))
            last = (step, batch)
        elif kind == "end":
            if not _step_number(obj.get("steps")):
                raise SessionFormatError(f"{where}: the 'end' line needs a whole number 'steps'")
            if not isinstance(obj.get("outcome", {}), dict | None):
                raise SessionFormatError(f"{where}: the 'end' line's 'outcome' must be an object")
            end = obj
        else:
            raise SessionFormatError(f"{where}: unknown line type {_short(kind)}")
    if header is None:
        raise SessionFormatError(f"{path}: empty file; expected a 'session' header line")
    if not isinstance(header.get("map"), str) or not header["map"]:
        raise SessionFormatError(f"{path}:1: bad session header: 'map' must be a file path")
    if not isinstance(header.get("map_sha256"), str | None):
        raise SessionFormatError(f"{path}:1: bad session header: 'map_sha256' must be a string")
    if not isinstance(header.get("parent"), str | None):
        raise SessionFormatError(f"{path}:1: bad session header: 'parent' must be a path or null")
    try:
        config = _config_from_dict(header.get("config"))
    except ValueError as exc:
        raise SessionFormatError(f"{path}:1: {exc}") from None
    map_path = Path(header["map"])
    if not map_path.is_file():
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
        stem = unique_stem(check_record_dir(directory))
        return cls(SessionLog(stem, simulation.ward, simulation.config, parent), simulation)

    def run(self, until: float) -> Outcome:
        return self.simulation.run(until)

    def close(self, outcome: Outcome) -> Path:
        return self.log.close(self.simulation.steps, outcome)

"""Reading map files from disk: the one entry point that picks the format by suffix."""

from __future__ import annotations

import os
from pathlib import Path

from medagv_viz.ward._bundled import resolve_map
from medagv_viz.ward._model import Ward, WardFormatError
from medagv_viz.ward._movingai import Scenario, parse_movingai_map, parse_scenarios
from medagv_viz.ward._ros import parse_ros_map
from medagv_viz.ward._toml import parse_toml_ward

_PARSERS = {
    ".toml": parse_toml_ward,
    ".yaml": parse_ros_map,
    ".yml": parse_ros_map,
    ".map": parse_movingai_map,
}


def load_ward(path: str | os.PathLike[str]) -> Ward:
    """A ward from a project `.toml`, a ROS map_server `.yaml`/`.yml` or a MovingAI `.map`,
    or a bundled map by name (`paper_100`, `hospital_ward`)."""
    path = resolve_map(path)
    parse = _PARSERS.get(path.suffix.lower())
    if parse is None:
        raise WardFormatError(
            f"{path}: file name: unknown map format {path.suffix!r}; "
            "expected .toml (project), .yaml/.yml (ROS map_server) or .map (MovingAI)"
        )
    return parse(_read_text(path), path)


def load_scenarios(path: str | os.PathLike[str]) -> list[Scenario]:
    """The problems of a MovingAI `.scen` file, in file order."""
    path = Path(path)
    return parse_scenarios(_read_text(path), str(path))


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise WardFormatError(f"{path}: file: not found; check the path") from None
    except UnicodeDecodeError as exc:
        raise WardFormatError(f"{path}: file: not UTF-8 text ({exc.reason})") from exc
    except OSError as exc:
        raise WardFormatError(f"{path}: file: cannot read ({exc.strerror})") from exc

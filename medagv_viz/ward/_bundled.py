"""The maps that ship inside the package, found by name from any directory and any install."""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path

from medagv_viz.ward._model import WardFormatError

MAP_SUFFIXES = (".toml", ".yaml", ".yml", ".map")


def bundled_maps_dir() -> Path:
    """The folder of bundled maps (package data: present in a wheel as in a source tree)."""
    return Path(str(files("medagv_viz.ward").joinpath("maps")))


def bundled_maps() -> dict[str, Path]:
    """Bundled map names (file stems) and their files, sorted by name."""
    folder = bundled_maps_dir()
    found = {p.stem: p for p in folder.iterdir() if p.suffix in MAP_SUFFIXES and p.is_file()}
    return dict(sorted(found.items()))


def resolve_map(name_or_path: str | os.PathLike[str]) -> Path:
    """A map file from a path, or from a bundled map's name (`paper_100`, `hospital_ward`).

    A path that exists wins over a bundled name, so a local file called like a bundled map
    is still the one loaded.
    """
    path = Path(name_or_path)
    if path.exists() or path.suffix.lower() in MAP_SUFFIXES or len(path.parts) > 1:
        return path
    maps = bundled_maps()
    if str(name_or_path) in maps:
        return maps[str(name_or_path)]
    names = ", ".join(maps)
    raise WardFormatError(
        f"{name_or_path}: map: neither a file nor a bundled map; bundled maps: {names}"
    )

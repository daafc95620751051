"""`medagv-viz maps`: the maps that ship inside the package, usable by name with --map."""

from __future__ import annotations

import argparse
from typing import Any

from medagv_viz.cli._common import print_json
from medagv_viz.ward import bundled_maps, load_ward


def add_maps_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("maps", help="list the bundled maps (use them by name: --map NAME)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=run_maps)


def run_maps(args: argparse.Namespace) -> int:
    rows: list[dict[str, Any]] = []
    for name, path in bundled_maps().items():
        ward = load_ward(path)
        f = ward.frame
        rows.append(
            {
                "name": name,
                "file": str(path),
                "size_m": [f.width_m, f.height_m],
                "resolution_m": f.resolution,
                "cells": [f.cols, f.rows],
                "places": sorted(ward.places),
            }
        )
    if args.json:
        print_json({"maps": rows})
        return 0
    for r in rows:
        w, h = r["size_m"]
        print(
            f"{r['name']:<16} {w:g} x {h:g} m at {r['resolution_m']:g} m "
            f"({r['cells'][0]} x {r['cells'][1]} cells), places: {', '.join(r['places'])}"
        )
    print("use one by name, e.g. medagv-viz plan --map paper_100")
    return 0

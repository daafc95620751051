"""Regenerate `assets/agv.glb` from the trimesh model in `medagv_viz.app._assets`.

Run from the repo root: `python assets/make_agv.py`.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from medagv_viz.app._assets import AGV_GLB_PATH, build_agv_scene  # noqa: E402


def main() -> None:
    AGV_GLB_PATH.write_bytes(build_agv_scene().export(file_type="glb"))
    print(f"wrote {AGV_GLB_PATH} ({AGV_GLB_PATH.stat().st_size} bytes)")


if __name__ == "__main__":
    main()

"""Regenerate `medagv_viz/app/assets/agv.glb` from the trimesh model in `medagv_viz.app._assets`.

A development tool, not shipped: run from the repo root, `python tools/make_agv.py`.
"""

from __future__ import annotations

from medagv_viz.app._assets import AGV_GLB_PATH, build_agv_scene


def main() -> None:
    AGV_GLB_PATH.write_bytes(build_agv_scene().export(file_type="glb"))
    print(f"wrote {AGV_GLB_PATH} ({AGV_GLB_PATH.stat().st_size} bytes)")


if __name__ == "__main__":
    main()

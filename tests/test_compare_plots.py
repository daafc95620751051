"""compare --plot: one figure per dynamic count plus a summary, PNG and SVG, with content."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from medagv_viz.cli import main
from medagv_viz.experiments._compare_plots import COLOURS, STATIC


def _hex(colour: str) -> np.ndarray:
    return np.array([int(colour[i : i + 2], 16) for i in (1, 3, 5)])


def _pixels_near(image: np.ndarray, colour: str, tol: int = 40) -> int:
    return int((np.abs(image[..., :3].astype(int) - _hex(colour)).max(axis=2) < tol).sum())


def test_compare_plot_writes_a_figure_per_dynamic_count_and_a_summary(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "figs"
    code = main(["compare", "--dynamic", "0..1", "--until", "200", "--plot", str(out), "--json"])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    stems = ["compare_dynamic_0", "compare_dynamic_1", "compare_summary"]
    expected = {str(out / f"{s}.{ext}") for s in stems for ext in ("png", "svg")}
    assert set(data["figures"]) == expected
    assert {p.name for p in out.iterdir()} == {f"{s}.{e}" for s in stems for e in ("png", "svg")}
    for stem in stems:
        image = np.asarray(Image.open(out / f"{stem}.png").convert("RGB"))
        assert image.shape[0] > 300 and image.shape[1] > 300
        assert image.std() > 20  # not blank
        assert len(np.unique(image.reshape(-1, 3), axis=0)) > 50
        for planner in ("traditional", "improved", "astar"):  # every planner is drawn
            assert _pixels_near(image, COLOURS[planner]) > 200, (stem, planner)
        svg = ET.parse(out / f"{stem}.svg").getroot()
        assert sum(1 for e in svg.iter() if e.tag.endswith("path")) > 20
    for count in (0, 1):
        image = np.asarray(Image.open(out / f"compare_dynamic_{count}.png").convert("RGB"))
        assert _pixels_near(image, STATIC) > 5000  # the purple static circles
        dark = (image[..., :3].max(axis=2) < 60).sum()  # black dynamic circles (and text)
        assert dark > (3000 if count else 0)
    # one black dynamic circle per planner appears only in the 1-obstacle figure
    zero = np.asarray(Image.open(out / "compare_dynamic_0.png").convert("RGB"))
    one = np.asarray(Image.open(out / "compare_dynamic_1.png").convert("RGB"))
    assert (one[..., :3].max(axis=2) < 60).sum() > (zero[..., :3].max(axis=2) < 60).sum() + 1000

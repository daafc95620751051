"""A top-down video of a session, drawn with numpy and Pillow (no browser, no GPU) and encoded
by the ffmpeg that the imageio-ffmpeg wheel ships: H.264 MP4 or a palette-optimised GIF.

One video frame per simulation step by default (the session's rate, 1/dt), so a video plays
in real time; `fps` resamples (sample and hold). Sim time and the main metrics are written in
a band above the map.
"""

from __future__ import annotations

import math
from pathlib import Path

import imageio_ffmpeg
import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw, ImageFont

from medagv_viz.sessions._frames import COLORS, Frame, Progress, SessionRun
from medagv_viz.ward import Ward

MAX_SIDE_PX = 800  # the map is scaled to fit MAX_SIDE_PX x MAX_SIDE_PX
BAND_PX = 24  # the text band above the map
WAVE_FADE_S = 1.5  # a replan's wavefront fades out over this long
FREE_RGB = (236, 236, 232)


def _rgb(kind: str) -> tuple[int, int, int]:
    r, g, b, _ = COLORS[kind]
    return (round(r * 255), round(g * 255), round(b * 255))


def _even(n: int) -> int:
    return n + (n % 2)  # H.264 with 4:2:0 chroma needs even sides


class Renderer:
    """Draws frames of one ward: the static map once, the moving things per frame."""

    def __init__(self, ward: Ward) -> None:
        frame = ward.frame
        self.frame = frame
        self.scale = min(MAX_SIDE_PX / frame.width_m, MAX_SIDE_PX / frame.height_m)  # px / m
        self.map_w = max(1, round(frame.width_m * self.scale))
        self.map_h = max(1, round(frame.height_m * self.scale))
        self.size = (_even(self.map_w), _even(self.map_h + BAND_PX))
        grid = np.where(ward.occupied[::-1, :, None], _rgb("wall"), FREE_RGB).astype(np.uint8)
        background = Image.new("RGB", self.size, (255, 255, 255))
        background.paste(
            Image.fromarray(grid).resize((self.map_w, self.map_h), Image.Resampling.NEAREST),
            (0, BAND_PX),
        )
        self.background = background
        self.font = ImageFont.load_default(size=13)
        self.agv_radius = ward.agv.radius
        self.trail: list[tuple[float, float]] = []
        # (replan time, pixel columns, pixel rows, raised) of the latest wavefront
        self.wave: tuple[float, NDArray[np.int64], NDArray[np.int64], NDArray[np.bool_]] | None = (
            None
        )
        self.raw: list[tuple[float, float]] = []
        self.smooth: list[tuple[float, float]] = []

    def px(self, x: float, y: float) -> tuple[float, float]:
        ox, oy = self.frame.origin
        return ((x - ox) * self.scale, BAND_PX + self.map_h - (y - oy) * self.scale)

    def _circle(self, draw: ImageDraw.ImageDraw, x: float, y: float, r: float, kind: str) -> None:
        cx, cy = self.px(x, y)
        rp = max(r * self.scale, 1.5)
        draw.ellipse((cx - rp, cy - rp, cx + rp, cy + rp), fill=_rgb(kind))

    def _blend_wavefront(self, image: NDArray[np.uint8], t: float) -> None:
        if self.wave is None:
            return
        started, cols, rows, raised = self.wave
        alpha = 0.6 * (1.0 - (t - started) / WAVE_FADE_S)
        if alpha <= 0:
            self.wave = None
            return
        for mask, kind in ((~raised, "lowered"), (raised, "raised")):
            r, c = rows[mask], cols[mask]
            image[r, c] = ((1 - alpha) * image[r, c] + alpha * np.array(_rgb(kind))).astype(
                np.uint8
            )

    def update(self, f: Frame) -> None:
        """Take in what changed in this frame (new plan, new wavefront, the trail)."""
        self.trail.append(self.px(f.x, f.y))
        if f.plan is not None:
            self.raw = [self.px(x, y) for x, y in f.plan.raw_xy]
            self.smooth = [self.px(x, y) for x, y in f.plan.smooth_xy]
        if f.wavefronts:
            xy = np.concatenate([w.xy for w in f.wavefronts])
            raised = np.concatenate([w.raised for w in f.wavefronts])
            cols_px, rows_px = self.px(xy[:, 0], xy[:, 1])  # type: ignore[arg-type]
            cols = np.clip(np.asarray(cols_px).astype(np.int64), 0, self.size[0] - 1)
            rows = np.clip(np.asarray(rows_px).astype(np.int64), 0, self.size[1] - 1)
            self.wave = (f.time, cols, rows, raised)

    def render(self, f: Frame) -> NDArray[np.uint8]:
        """The RGB frame (height, width, 3) showing the world as of `f`."""
        image = np.array(self.background)
        self._blend_wavefront(image, f.time)
        canvas = Image.fromarray(image)
        draw = ImageDraw.Draw(canvas)
        for kind, circles in f.obstacles.items():
            for c in circles:
                self._circle(draw, c.x, c.y, c.radius, kind)
        if len(self.trail) > 1:
            draw.line(self.trail, fill=(150, 150, 150), width=1)
        if len(self.raw) > 1:
            draw.line(self.raw, fill=_rgb("raw"), width=1)
        if len(self.smooth) > 1:
            draw.line(self.smooth, fill=_rgb("smooth"), width=2)
        gx, gy = self.px(*f.goal)
        draw.line((gx - 6, gy - 6, gx + 6, gy + 6), fill=_rgb("goal"), width=2)
        draw.line((gx - 6, gy + 6, gx + 6, gy - 6), fill=_rgb("goal"), width=2)
        for p in f.pedestrians:
            self._circle(draw, p.x, p.y, p.radius, "pedestrian")
        self._circle(draw, f.x, f.y, self.agv_radius, "agv")
        ax, ay = self.px(f.x, f.y)
        reach = max(self.agv_radius * self.scale, 4.0)
        draw.line(
            (ax, ay, ax + reach * math.cos(f.yaw), ay - reach * math.sin(f.yaw)),
            fill=(255, 255, 255),
            width=2,
        )
        draw.text((6, 5), _caption(f), fill=(20, 20, 20), font=self.font)
        return np.asarray(canvas)


def _caption(f: Frame) -> str:
    m = f.metrics
    sep = m["min_separation_pedestrians_m"]
    parts = [
        f"t {f.time:6.2f} s",
        f"{f.mode}",
        f"v {f.speed:4.2f} m/s",
        f"{m['distance_m']:5.1f} m",
        f"replans {m['replans']} ({m['last_replan_ms']:.1f} ms)",
        f"e-stops {m['e_stops']}",
        f"min sep {sep:.2f} m" if sep is not None else "min sep -",
    ]
    return "   ".join(parts)


def write_video(
    run: SessionRun, path: Path, progress: Progress | None = None, fps: float | None = None
) -> int:
    """Render the run to `path` (.mp4: H.264; .gif); returns the number of video frames."""
    rate = fps if fps is not None else 1.0 / run.dt
    renderer = Renderer(run.ward)
    if path.suffix.lower() == ".gif":
        codec, pix_out = "gif", "pal8"
        # one palette for the whole clip; only the changed rectangle of each frame is stored
        palette = "palettegen=stats_mode=diff[p];[b][p]paletteuse=dither=none:diff_mode=rectangle"
        params = ["-vf", f"split[a][b];[a]{palette}"]
    else:
        codec, pix_out = "libx264", "yuv420p"
        params = ["-crf", "23", "-preset", "veryfast", "-movflags", "+faststart"]
    writer = imageio_ffmpeg.write_frames(
        str(path),
        renderer.size,
        fps=rate,
        codec=codec,
        pix_fmt_out=pix_out,
        quality=None,
        macro_block_size=1,
        output_params=params,
    )
    writer.send(None)
    count = 0
    try:
        for f in run.frames(progress):
            renderer.update(f)
            image = None
            while f.time >= count / rate - 1e-9:  # sample and hold to the video's rate
                image = image if image is not None else renderer.render(f).tobytes()
                writer.send(image)
                count += 1
    finally:
        writer.close()
    return count

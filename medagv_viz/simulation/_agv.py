"""AGV motion: a unicycle that follows a path with pure pursuit within its limits.

Frames follow REP-103 (x east, y north, yaw counter-clockwise, metres, seconds). Everything
here is plain numerics: no planner, no display, no randomness.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from medagv_viz.ward import AgvSpec

# Progress may advance by more than the distance driven when the AGV cuts a corner, so the
# projection searches this much past twice the lookahead (and one step's travel).
_SEARCH_MARGIN = 0.25


@dataclass(frozen=True, slots=True)
class AgvState:
    """The AGV's pose and motion: position (m), yaw (rad), speed (m/s, >= 0), yaw rate (rad/s)."""

    x: float
    y: float
    yaw: float
    speed: float = 0.0
    yaw_rate: float = 0.0

    @property
    def quaternion(self) -> tuple[float, float, float, float]:
        """Orientation in ROS field order (x, y, z, w) for a planar yaw."""
        half = 0.5 * self.yaw
        return (0.0, 0.0, math.sin(half), math.cos(half))


def predict_stop_distance(speed: float, max_accel: float) -> float:
    """Distance needed to stop from `speed` braking at `max_accel`: v² / (2a).

    `PathFollower` integrates with the mean speed of each step, so a soft stop
    (`speed_limit=0`) covers exactly this distance (plus at most a·dt²/8 in the last step).
    """
    if max_accel <= 0:
        raise ValueError(f"max_accel must be > 0, got {max_accel}")
    return speed * speed / (2.0 * max_accel)


class PathFollower:
    """Pure pursuit with a speed profile that honours an `AgvSpec`.

    The path is resampled at a uniform arc spacing, so that a dense smoothed path and a raw
    polyline with sharp corners are handled alike. The speed profile caps the speed by the
    curvature (v <= sqrt(lateral_accel / κ) and v <= max_yaw_rate / κ, κ averaged over
    `curvature_window` metres of path so that a sharp corner counts as the turn pure pursuit
    actually drives), and a braking envelope over the whole path ahead slows the AGV in time
    for every such cap and to a stop exactly at the end, never braking harder than max_accel.
    Heading errors above `turn_in_place` make the AGV stop and rotate until the error is below
    `resume_driving` (the hysteresis keeps it from dithering at the threshold).

    Progress along the path only moves forward and is searched near the last progress only,
    so a path that passes the same place twice is followed in order.
    """

    # The path being followed: declared here, (re)set by `clear()` (from __init__) and
    # `set_path()`, which replace the whole path state at once.
    _arc: NDArray[np.float64]
    _xy: NDArray[np.float64]
    _px: NDArray[np.float64]
    _py: NDArray[np.float64]
    _xs: list[float]
    _ys: list[float]
    _cap: list[float]
    _envelope: list[float]
    _n: int
    _ds: float
    _length: float
    _end_tangent: tuple[float, float]
    _s: float
    _turning: bool
    _last_speed: float
    _lookahead: tuple[float, float] | None

    def __init__(
        self,
        spec: AgvSpec,
        lateral_accel: float = 0.5,
        *,
        lookahead_time: float = 0.8,
        min_lookahead: float = 0.3,
        max_lookahead: float = 1.5,
        curvature_window: float = 0.6,
        turn_in_place: float = math.radians(60.0),
        resume_driving: float = math.radians(20.0),
        goal_tolerance: float = 0.05,
        stop_speed: float = 0.05,
        spacing: float = 0.05,
    ) -> None:
        for name, value in (
            ("spec.max_speed", spec.max_speed),
            ("spec.max_accel", spec.max_accel),
            ("spec.max_yaw_rate", spec.max_yaw_rate),
            ("lateral_accel", lateral_accel),
            ("min_lookahead", min_lookahead),
            ("curvature_window", curvature_window),
            ("spacing", spacing),
        ):
            if not value > 0:
                raise ValueError(f"PathFollower: {name} must be > 0, got {value}")
        if not min_lookahead <= max_lookahead:
            raise ValueError(
                f"PathFollower: min_lookahead {min_lookahead} exceeds max_lookahead {max_lookahead}"
            )
        if not 0 <= resume_driving <= turn_in_place:
            raise ValueError(
                f"PathFollower: need 0 <= resume_driving ({resume_driving}) "
                f"<= turn_in_place ({turn_in_place})"
            )
        self._spec = spec
        self._a_lat = lateral_accel
        self._lookahead_time = lookahead_time
        self._min_lookahead = min_lookahead
        self._max_lookahead = max_lookahead
        self._window = curvature_window
        self._turn_in_place = turn_in_place
        self._resume_driving = resume_driving
        self._goal_tolerance = goal_tolerance
        self._stop_speed = stop_speed
        self._spacing = spacing
        self.clear()

    # -- path -------------------------------------------------------------------------------

    def clear(self) -> None:
        """Forget the path: the AGV brakes to a stop (at max_accel) and stays there."""
        self._arc = np.zeros(1)
        self._xy = np.zeros((0, 2))
        self._px = np.zeros(0)
        self._py = np.zeros(0)
        self._xs = []
        self._ys = []
        self._cap = []
        self._envelope = []
        self._n = 0
        self._ds = 0.0
        self._length = 0.0
        self._end_tangent = (1.0, 0.0)
        self._s = 0.0
        self._turning = False
        self._last_speed = 0.0
        self._lookahead = None

    def set_path(self, xy: ArrayLike) -> None:
        """Follow a new `(M, 2)` path from its start; the AGV's motion carries on as it is.

        A replan while driving passes a path that starts at (or near) the AGV: progress is
        found by projection, so the AGV neither jumps nor turns back to an exact start point.
        Headings are derived from the points; a path's yaw array is not needed.
        """
        pts = np.asarray(xy, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0:
            raise ValueError(f"path must be an (M, 2) array with M >= 1, got shape {pts.shape}")
        if not np.isfinite(pts).all():
            raise ValueError("path contains NaN or infinite coordinates")
        last_speed = self._last_speed
        self.clear()
        self._last_speed = last_speed
        chords = np.hypot(*np.diff(pts, axis=0).T)
        self._arc = np.concatenate(([0.0], np.cumsum(chords)))
        self._length = float(self._arc[-1])
        if self._length <= 1e-9:
            self._xy = pts[:1].copy()
            return
        n = math.ceil(self._length / self._spacing)
        keep = np.concatenate(([True], chords > 0))
        s = np.linspace(0.0, self._length, n + 1)
        x = np.interp(s, self._arc[keep], pts[keep, 0])
        y = np.interp(s, self._arc[keep], pts[keep, 1])
        self._n = n
        self._ds = self._length / n
        self._xy = np.column_stack((x, y))
        self._px, self._py = x, y
        self._xs, self._ys = x.tolist(), y.tolist()
        ex, ey = np.diff(x), np.diff(y)
        last = max(math.hypot(ex[-1], ey[-1]), 1e-12)
        self._end_tangent = (float(ex[-1] / last), float(ey[-1] / last))
        cap = self._speed_caps(ex, ey)
        reach = cap * cap + 2.0 * self._spec.max_accel * s
        self._envelope = np.minimum.accumulate(reach[::-1])[::-1].tolist()
        self._cap = cap.tolist()

    def _speed_caps(self, ex: NDArray[np.float64], ey: NDArray[np.float64]) -> NDArray[np.float64]:
        """Curvature speed cap at every sample, 0 at the end (the stop)."""
        n = self._n
        theta = np.arctan2(ey, ex)
        turn = (np.diff(theta) + math.pi) % (2.0 * math.pi) - math.pi
        # cum[m] = net turn at samples 1..m; a window of 2h+1 samples spans 2h segments.
        cum = np.concatenate(([0.0], np.cumsum(turn)))
        h = max(1, round(0.5 * self._window / self._ds))
        i = np.arange(n + 1)
        net = cum[np.clip(i + h, 0, n - 1)] - cum[np.clip(i - h - 1, 0, n - 1)]
        kappa = np.maximum(np.abs(net) / (2 * h * self._ds), 1e-12)
        spec = self._spec
        cap = np.minimum(np.sqrt(self._a_lat / kappa), spec.max_yaw_rate / kappa)
        cap = np.minimum(cap, spec.max_speed)
        cap[-1] = 0.0
        return cap

    # -- progress ---------------------------------------------------------------------------

    @property
    def has_path(self) -> bool:
        return self._n > 0

    @property
    def path_length(self) -> float:
        return self._length

    @property
    def progress_m(self) -> float:
        """Arc length along the path already passed (monotonic until the next `set_path`)."""
        return self._s

    @property
    def remaining_m(self) -> float:
        return self._length - self._s

    @property
    def progress_index(self) -> int:
        """Index into the `set_path` array of the last point passed."""
        i = int(np.searchsorted(self._arc, self._s, side="right")) - 1
        return min(max(i, 0), len(self._arc) - 1)

    @property
    def done(self) -> bool:
        """Nothing left to drive: within `goal_tolerance` of the end and below `stop_speed`."""
        return self.remaining_m <= self._goal_tolerance and self._last_speed <= self._stop_speed

    @property
    def lookahead_point(self) -> tuple[float, float] | None:
        """The pure-pursuit target of the last step (None before the first step on a path)."""
        return self._lookahead

    def points_ahead(self, distance: float) -> NDArray[np.float64]:
        """Path points from the current progress up to `distance` further on, as `(K, 2)`.

        Spaced at most `spacing` apart and starting at the AGV's projection onto the path, so
        that a collision check against these points (inflated by the AGV's radius) covers
        the stretch the AGV will sweep, e.g. its `predict_stop_distance`.
        """
        if self._n == 0:
            return self._xy.copy()
        s0 = self._s
        s1 = min(self._length, s0 + max(distance, 0.0))
        i0 = int(s0 / self._ds) + 1
        i1 = math.ceil(s1 / self._ds)
        inner = self._xy[i0:i1] if i1 > i0 else self._xy[:0]
        return np.vstack((self._point_at(s0), inner, self._point_at(s1)))

    def _point_at(self, s: float) -> tuple[float, float]:
        """The path point at arc length `s`; past the end the path goes straight on."""
        if s >= self._length:
            over = s - self._length
            return (
                self._xs[-1] + over * self._end_tangent[0],
                self._ys[-1] + over * self._end_tangent[1],
            )
        f = s / self._ds
        i = min(int(f), self._n - 1)
        f -= i
        return (
            self._xs[i] + f * (self._xs[i + 1] - self._xs[i]),
            self._ys[i] + f * (self._ys[i + 1] - self._ys[i]),
        )

    def _project(self, x: float, y: float, reach: float) -> float:
        """New progress: the closest path point within `reach` ahead, never behind."""
        ds = self._ds
        k = min(int(self._s / ds), self._n - 1)
        hi = min(self._n, k + math.ceil(reach / ds) + 1)
        dx = self._px[k : hi + 1] - x
        dy = self._py[k : hi + 1] - y
        i = k + int(np.argmin(dx * dx + dy * dy))
        best_d2 = math.inf
        best_s = self._s
        for j in (i - 1, i):
            if k <= j < self._n:
                x0, y0 = self._xs[j], self._ys[j]
                ex, ey = self._xs[j + 1] - x0, self._ys[j + 1] - y0
                rx, ry = x - x0, y - y0
                t = min(max((rx * ex + ry * ey) / max(ex * ex + ey * ey, 1e-18), 0.0), 1.0)
                qx, qy = rx - t * ex, ry - t * ey
                d2 = qx * qx + qy * qy
                if d2 < best_d2:
                    best_d2, best_s = d2, (j + t) * ds
        return min(max(self._s, best_s), self._length)

    # -- motion -----------------------------------------------------------------------------

    def step(
        self,
        state: AgvState,
        dt: float,
        speed_limit: float | None = None,
        *,
        hard: bool = False,
    ) -> AgvState:
        """Advance the AGV by `dt` seconds along the path.

        `speed_limit` is an external cap on the speed (m/s). By default the AGV brakes down to
        it at max_accel ("slow down"; `speed_limit=0` is a controlled stop within
        `predict_stop_distance`). With `hard=True` the speed is cut to the limit at once,
        exceeding max_accel: an emergency brake (`speed_limit=0, hard=True` stops dead in
        place). While `speed_limit` is 0 the AGV does not rotate in place either.
        """
        if not dt > 0:
            raise ValueError(f"dt must be > 0, got {dt}")
        spec = self._spec
        a = spec.max_accel
        v = state.speed
        if speed_limit is not None:
            if speed_limit < 0:
                raise ValueError(f"speed_limit must be >= 0, got {speed_limit}")
            if hard:
                v = min(v, speed_limit)
        self._last_speed = v
        if self._n == 0 or self.done:
            return self._advance(state, v, max(v - a * dt, 0.0), 0.0, dt)

        lookahead = min(max(self._lookahead_time * v, self._min_lookahead), self._max_lookahead)
        self._s = s = self._project(state.x, state.y, 2.0 * lookahead + v * dt + _SEARCH_MARGIN)
        lx, ly = self._lookahead = self._point_at(s + lookahead)
        dx, dy = lx - state.x, ly - state.y
        alpha = math.remainder(math.atan2(dy, dx) - state.yaw, math.tau)
        limit = self._resume_driving if self._turning else self._turn_in_place
        self._turning = abs(alpha) > limit
        if self._turning and speed_limit != 0:
            v_new = max(v - a * dt, 0.0)
            omega = math.copysign(min(spec.max_yaw_rate, abs(alpha) / dt), alpha)
            return self._advance(state, v, v_new, omega, dt)

        dist = math.hypot(dx, dy)
        kappa = 2.0 * math.sin(alpha) / dist if dist > 1e-9 else 0.0
        target = self._profile_speed(s, v, dt)
        if speed_limit is not None:
            target = min(target, speed_limit)
        if kappa != 0.0:
            k = abs(kappa)
            target = min(target, spec.max_yaw_rate / k, math.sqrt(self._a_lat / k))
        v_new = min(max(target, v - a * dt, 0.0), v + a * dt)
        omega = min(max(v_new * kappa, -spec.max_yaw_rate), spec.max_yaw_rate)
        return self._advance(state, v, v_new, omega, dt)

    def onto_path(self, old: AgvState, new: AgvState, tolerance: float) -> AgvState | None:
        """`new` (a step from `old`) moved onto the path: the path point as far along as
        the step travelled, its heading as it turned; None when that is more than
        `tolerance` (m) from `new`. The way along a path that clears an obstacle by
        nothing, which pure pursuit's millimetres of cross-track error would touch: a real
        path controller holds its path within such a tolerance."""
        if self._n == 0:
            return None
        travel = math.hypot(new.x - old.x, new.y - old.y)
        x, y = self._point_at(min(self._s + travel, self._length))
        if math.hypot(x - new.x, y - new.y) > tolerance:
            return None
        return replace(new, x=x, y=y)

    def turn_in_place(self, state: AgvState, dt: float) -> AgvState:
        """Stop where it stands and turn towards the last step's lookahead point, then keep
        turning (next steps) until the heading error is below `resume_driving`: the way out
        when the step the follower intended was refused (a pure-pursuit arc that would cut
        a corner into a wall). Turning in place sweeps nothing: the body is a disc."""
        if self._n == 0:
            return self._advance(state, 0.0, 0.0, 0.0, dt)
        lx, ly = self._lookahead or self._point_at(self._s + self._min_lookahead)
        alpha = math.remainder(math.atan2(ly - state.y, lx - state.x) - state.yaw, math.tau)
        self._turning = abs(alpha) > self._resume_driving
        omega = math.copysign(min(self._spec.max_yaw_rate, abs(alpha) / dt), alpha)
        return self._advance(state, 0.0, 0.0, omega, dt)

    def _profile_speed(self, s: float, v: float, dt: float) -> float:
        """Fastest speed for the end of this step from which braking at max_accel meets every
        cap ahead; solves v'² + a·dt·v' <= envelope - 2a·s - a·v·dt (mean-speed travel)."""
        a = self._spec.max_accel
        ds = self._ds
        j = min(self._n, int((s + v * dt) / ds) + 1)
        w = self._envelope[j] - 2.0 * a * s - a * v * dt
        half = 0.5 * a * dt
        disc = half * half + w
        reach = math.sqrt(disc) - half if disc > 0.0 else 0.0
        return min(reach, self._cap[min(int(s / ds), self._n)])

    def _advance(
        self, state: AgvState, v: float, v_new: float, omega: float, dt: float
    ) -> AgvState:
        """Integrate the unicycle over `dt`: mean speed along the mid-step heading."""
        self._last_speed = v_new
        travel = 0.5 * (v + v_new) * dt
        mid = state.yaw + 0.5 * omega * dt
        return AgvState(
            x=state.x + travel * math.cos(mid),
            y=state.y + travel * math.sin(mid),
            yaw=math.remainder(state.yaw + omega * dt, math.tau),
            speed=v_new,
            yaw_rate=omega,
        )

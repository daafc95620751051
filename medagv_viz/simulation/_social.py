"""The social force model of pedestrian motion (Helbing & Molnár 1995), in numpy.

D. Helbing and P. Molnár, "Social force model for pedestrian dynamics", Phys. Rev. E 51,
4282-4286 (1995). Each person a accelerates towards the desired velocity and is pushed by
the people b around them and by the walls:

    dv_a/dt = (v0_a e_a - v_a) / tau + sum_b w(e_a, f_ab) f_ab + f_aB,
    f_ab = -grad V(b_ab),  V(b) = V0 exp(-b / sigma),
    2 b = sqrt((|r_ab| + |r_ab - v_b dt_s e_b|)^2 - (v_b dt_s)^2)      (elliptic, eq. 4),
    f_aB = -grad U(|r_aB|),  U = U0 exp(-|r_aB| / R),
    w = 1 inside the field of view (2 phi), c outside;  |v_a| <= 1.3 v0_a.

The published parameters are the defaults of `SocialForceParams`. Two adaptations, both
needed because the paper's agents are points: the walls act through the nearest point of
the occupied squares and circles (one "wall" B, not one per square, which would count a
long wall many times over), and the AGV acts twice: as a moving person (the elliptic
potential, measured from the edge of its disc plus a person's radius, so people anticipate
its motion) and as a solid body like a wall (U0, R from its disc's edge), since a robot is
an obstacle one does not brush against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class SocialForceParams:
    """Helbing & Molnár (1995), section III: tau, V0, sigma, U0, R, the step time of the
    ellipse, 2 phi = 200 degrees, c = 0.5, and v_max = 1.3 v0."""

    tau: float = 0.5  # s, relaxation time
    v0: float = 2.1  # m^2/s^2, repulsion between people
    sigma: float = 0.3  # m, its range
    u0: float = 10.0  # m^2/s^2, repulsion of walls
    r_wall: float = 0.2  # m, its range
    step_time: float = 2.0  # s, Delta t of the elliptic potential
    phi_deg: float = 100.0  # half the field of view
    c_outside: float = 0.5  # weight of what a person does not see
    max_speed_factor: float = 1.3
    body: float = 0.3  # m, a person's radius, to measure the AGV from its edge


def social_acceleration(
    pos: NDArray[np.float64],
    vel: NDArray[np.float64],
    desired: NDArray[np.float64],
    others_pos: NDArray[np.float64],
    others_vel: NDArray[np.float64],
    others_shift: NDArray[np.float64],
    wall_gap: NDArray[np.float64],
    wall_point: NDArray[np.float64],
    p: SocialForceParams,
    bodies: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """The acceleration of each of the N people (`(N, 2)`).

    `desired` is v0 e (N, 2). The M "others" (the people themselves and the AGV) repel
    with the elliptic potential; `others_shift` (M,) shortens the distance to each (0 for a
    person, the AGV's radius minus a person's for the AGV). An entry of others at the same
    index as a person is that person and is skipped (M >= N, the first N are the people).
    `wall_gap` and `wall_point` give the nearest wall (NaN point: none within reach);
    `bodies` (K, 3) rows of (x, y, radius) repel like walls from their edge (the AGV).
    """
    n = pos.shape[0]
    acc = (desired - vel) / p.tau
    if others_pos.shape[0] > 0:
        r = pos[:, None, :] - others_pos[None, :, :]  # (N, M, 2), from b to a
        dist = np.linalg.norm(r, axis=2)
        unit = r / np.maximum(dist, 1e-9)[..., None]
        dist = np.maximum(dist - others_shift[None, :], 1e-3)
        r = unit * dist[..., None]
        step = others_vel * p.step_time  # y_b = v_b dt e_b
        r_y = r - step[None, :, :]
        n_ry = np.linalg.norm(r_y, axis=2)
        n_y = np.linalg.norm(step, axis=1)[None, :]
        s = dist + n_ry
        b = 0.5 * np.sqrt(np.maximum(s * s - n_y * n_y, 1e-12))
        # grad_r b = (|r| + |r - y|) (r/|r| + (r - y)/|r - y|) / (4 b)
        grad = (s / (4.0 * b))[..., None] * (
            r / dist[..., None] + r_y / np.maximum(n_ry, 1e-9)[..., None]
        )
        force = (p.v0 / p.sigma) * np.exp(-b / p.sigma)[..., None] * grad
        speed = np.linalg.norm(desired, axis=1)
        heading = np.where(speed[:, None] > 1e-9, desired / np.maximum(speed, 1e-9)[:, None], 0.0)
        seen = np.einsum("nj,nmj->nm", heading, -force) >= np.linalg.norm(force, axis=2) * math.cos(
            math.radians(p.phi_deg)
        )
        weight = np.where(seen, 1.0, p.c_outside)
        self_index = np.arange(n)
        weight[self_index, self_index] = 0.0  # nobody pushes themself
        acc += (weight[..., None] * force).sum(axis=1)
    near = np.isfinite(wall_point[:, 0])
    if near.any():
        away = pos[near] - wall_point[near]
        gap = np.maximum(wall_gap[near], 1e-6)
        acc[near] += ((p.u0 / p.r_wall) * np.exp(-gap / p.r_wall) / gap)[:, None] * away
    for bx, by, radius in bodies if bodies is not None else ():
        away = pos - (bx, by)
        dist = np.maximum(np.hypot(away[:, 0], away[:, 1]), 1e-9)
        gap = np.maximum(dist - radius, 1e-6)
        acc += ((p.u0 / p.r_wall) * np.exp(-gap / p.r_wall) / dist)[:, None] * away
    return acc

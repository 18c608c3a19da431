"""`percept.perceive_all`'s arithmetic compiled with numba, for a crowd that steps with the
compiled ORCA (a capacity above `locomotion.COMPILED_ABOVE`, where numba is loaded anyway): one
call computes every onlooker's percept fields, and Python only builds the `Percept`s.

The same floats: every quantity is the same IEEE operation on the same operands in the same
order as `perceive_all`'s plain floats (a 2- or 3-vector's dot product the left-to-right sum),
its lengths through the C library's hypot as numpy's are, `acos`, `cos` and `sin` the C
library's as Python's are, and Python's `min` and `max` written out as the comparisons they
make (tests/test_large_crowd_paths.py compares the percepts on random crowds)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, error_model="numpy")
def fields(
    t: float,
    xy: np.ndarray,
    velocity: np.ndarray,
    yaw: np.ndarray,
    body: np.ndarray,
    walk_speed: np.ndarray,
    heard: np.ndarray,
    wanted: np.ndarray,
    giver: np.ndarray,
    view_range: float,
    fov: float,
    horizon: float,
) -> tuple[np.ndarray, np.ndarray]:
    """(who, rows): the indices of the people who see the giver and their percepts' computed
    fields (len(who), len(percept.ROW_FIELDS)), in that order. `body` (n, 4): eye height,
    shoulder half-breadth, shoulder height, comfortable height; `heard`: when each last heard
    "Please" (NaN: never); `giver`: position (2), velocity (2), head position (3), gaze
    direction (3), flyer position (3), gaze norm."""
    n = len(xy)
    gpx, gpy, gvx, gvy = giver[0], giver[1], giver[2], giver[3]
    hx, hy, hz = giver[4], giver[5], giver[6]
    gx, gy, gz = giver[7], giver[8], giver[9]
    fx, fy, fz = giver[10], giver[11], giver[12]
    gaze_norm = giver[13]
    who = np.empty(n, dtype=np.int64)
    rows = np.empty((n, 16))
    count = 0
    for k in range(n):
        if not wanted[k]:
            continue
        x, y = xy[k, 0], xy[k, 1]
        vx, vy = velocity[k, 0], velocity[k, 1]
        rx, ry = gpx - x, gpy - y
        distance = np.hypot(rx, ry)
        my_speed = np.hypot(vx, vy)
        if distance > view_range:
            continue
        if my_speed >= 0.2:
            ux, uy = vx / my_speed, vy / my_speed
        else:
            ux, uy = math.cos(yaw[k]), math.sin(yaw[k])
        nx, ny = -uy, ux
        r_u = rx * ux + ry * uy
        cos_b = r_u / distance if distance > 1e-9 else 1.0
        cos_b = cos_b if cos_b < 1.0 else 1.0  # min(1.0, cos_b)
        cos_b = cos_b if cos_b > -1.0 else -1.0  # max(-1.0, ...)
        bearing = math.acos(cos_b)
        if bearing > fov:
            continue
        wx, wy = gvx - vx, gvy - vy
        ww = wx * wx + wy * wy
        r_w = rx * wx + ry * wy
        if ww < 1e-9:
            t_star = 0.0
        else:
            t_star = -r_w / ww
            t_star = 0.0 if 0.0 > t_star else t_star  # max(..., 0.0)
            t_star = horizon if horizon < t_star else t_star  # min(..., horizon)
        relx, rely = rx + wx * t_star, ry + wy * t_star
        mx, my, mz = x - hx, y - hy, body[k, 0] - hz
        denom = math.sqrt((mx * mx + my * my) + mz * mz) * gaze_norm
        if denom != 0.0:
            c = ((mx * gx + my * gy) + mz * gz) / denom
            c = c if c < 1.0 else 1.0
            c = c if c > -1.0 else -1.0
            gaze_angle = math.acos(c)
        else:
            gaze_angle = math.pi
        f_nowx, f_nowy = fx - x, fy - y
        f_relx, f_rely = f_nowx + wx * t_star, f_nowy + wy * t_star
        side = 1.0 if f_nowx * nx + f_nowy * ny >= 0 else -1.0
        dx = fx - (x + side * nx * body[k, 1])
        dy = fy - (y + side * ny * body[k, 1])
        dz = fz - body[k, 2]
        speed = walk_speed[k]
        row = rows[count]
        row[0] = distance
        row[1] = bearing
        row[2] = my_speed
        row[3] = -r_w / distance if distance > 1e-9 else 0.0
        row[4] = -(rx * gvx + ry * gvy) / distance if distance > 1e-9 else 0.0
        row[5] = distance / (1e-3 if 1e-3 > speed else speed)
        row[6] = gaze_angle
        row[7] = np.hypot(relx, rely)
        row[8] = t_star
        row[9] = r_u
        row[10] = relx * nx + rely * ny
        row[11] = f_nowx * ux + f_nowy * uy
        row[12] = f_relx * nx + f_rely * ny
        row[13] = fz - body[k, 3]
        row[14] = math.sqrt((dx * dx + dy * dy) + dz * dz)
        row[15] = math.inf if np.isnan(heard[k]) else t - heard[k]
        who[count] = k
        count += 1
    return who[:count], rows[:count]

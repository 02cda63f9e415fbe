"""Scene primitives in the plane: boxes, cylinders and the robot footprint.

Both lidar backends and the collision rule work on the same two arrays:
``boxes`` of shape ``(n, 5)`` with columns ``x, y, half_x, half_y, yaw`` (rad)
and ``circles`` of shape ``(m, 3)`` with columns ``x, y, radius``. Walls are
thin boxes; pedestrians are circles appended to the static ones at every step.

Collision rule
--------------
The robot collides when its footprint, a ``ROBOT_LENGTH x ROBOT_WIDTH``
rectangle centred on the pose and aligned with the heading, overlaps an
obstacle or a pedestrian: the separating-axis gap (boxes) or the exact
distance (circles) is negative. Touching is not a collision.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "ROBOT_LENGTH",
    "ROBOT_WIDTH",
    "Box",
    "Cylinder",
    "box_array",
    "box_surface",
    "circle_array",
    "circle_surface",
    "footprint_clearance",
    "point_clearance",
    "surface_offsets",
]

#: Jackal-like footprint (m): length along the heading, width across it.
ROBOT_LENGTH = 0.51
ROBOT_WIDTH = 0.43
_HALF = np.array([ROBOT_LENGTH / 2, ROBOT_WIDTH / 2])


@dataclass(frozen=True)
class Box:
    """An upright box obstacle; a wall is a thin one.

    Attributes
    ----------
    x, y : float
        Centre (m).
    half_x, half_y : float
        Half extents along the box's own axes (m).
    yaw : float
        Rotation of the box's x axis from the world x axis (rad).
    height : float
        Height (m); only the pybullet backend and pictures use it.
    """

    x: float
    y: float
    half_x: float
    half_y: float
    yaw: float = 0.0
    height: float = 1.0


@dataclass(frozen=True)
class Cylinder:
    """An upright cylinder obstacle (centre ``x, y``, ``radius`` and ``height`` in m)."""

    x: float
    y: float
    radius: float
    height: float = 1.0


def box_array(boxes) -> np.ndarray:
    """Stack :class:`Box` objects into the ``(n, 5)`` array the backends use."""
    return np.array([[b.x, b.y, b.half_x, b.half_y, b.yaw] for b in boxes], float).reshape(-1, 5)


def circle_array(cylinders) -> np.ndarray:
    """Stack :class:`Cylinder` objects into the ``(m, 3)`` array the backends use."""
    return np.array([[c.x, c.y, c.radius] for c in cylinders], float).reshape(-1, 3)


def box_surface(px, py, bx, by, hx, hy, cos_yaw, sin_yaw):
    """Signed distance and outward unit normal from a box's surface to a point.

    Elementwise over broadcastable arrays: point ``(px, py)``; box centre,
    half extents and the cosine and sine of its yaw. The normal points from
    the nearest surface point to the point (from the centre when inside).
    """
    rx, ry = px - bx, py - by
    qx, qy = rx * cos_yaw + ry * sin_yaw, ry * cos_yaw - rx * sin_yaw
    lx, ly = np.abs(qx) - hx, np.abs(qy) - hy
    # Float zeros: a Python int operand costs numpy a slower scalar conversion on every call.
    vx, vy = np.sign(qx) * np.maximum(lx, 0.0), np.sign(qy) * np.maximum(ly, 0.0)
    out = np.hypot(vx, vy)
    gap = out + np.minimum(np.maximum(lx, ly), 0.0)
    inside = out == 0.0
    vx, vy = np.where(inside, qx, vx), np.where(inside, qy, vy)
    n = np.maximum(np.hypot(vx, vy), 1e-12)
    return gap, (vx * cos_yaw - vy * sin_yaw) / n, (vx * sin_yaw + vy * cos_yaw) / n


def circle_surface(px, py, cx, cy, r):
    """Signed distance and outward unit normal from a circle to a point (elementwise)."""
    rx, ry = px - cx, py - cy
    d = np.hypot(rx, ry)
    n = np.maximum(d, 1e-12)
    return d - r, rx / n, ry / n


def surface_offsets(points, boxes, circles) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance and outward normal from every shape to every point.

    Parameters
    ----------
    points : ndarray of shape (k, 2)
    boxes : ndarray of shape (n, 5)
    circles : ndarray of shape (m, 3)

    Returns
    -------
    gap : ndarray of shape (k, n + m)
        Distance from the point to the shape's surface, negative inside; boxes first.
    normal : ndarray of shape (k, n + m, 2)
        See :func:`box_surface` and :func:`circle_surface`.
    """
    points = np.asarray(points, float).reshape(-1, 2)
    px, py = points[:, 0:1], points[:, 1:2]
    b, c = boxes, circles
    gb, xb, yb = box_surface(
        px, py, b[:, 0], b[:, 1], b[:, 2], b[:, 3], np.cos(b[:, 4]), np.sin(b[:, 4])
    )
    gc, xc, yc = circle_surface(px, py, c[:, 0], c[:, 1], c[:, 2])
    gap = np.concatenate([gb, gc], axis=1)
    normal = np.stack([np.concatenate([xb, xc], axis=1), np.concatenate([yb, yc], axis=1)], axis=-1)
    return gap, normal


def point_clearance(points, boxes, circles) -> np.ndarray:
    """Signed distance from each point to the nearest shape (negative inside; ``inf`` if none)."""
    # The distances alone, without the normals of surface_offsets: layout sampling calls this a lot.
    points = np.asarray(points, float).reshape(-1, 2)
    px, py = points[:, 0:1], points[:, 1:2]
    best = np.full(len(points), np.inf)
    if len(boxes):
        rx, ry = px - boxes[:, 0], py - boxes[:, 1]
        c, s = np.cos(boxes[:, 4]), np.sin(boxes[:, 4])
        lx = np.abs(rx * c + ry * s) - boxes[:, 2]
        ly = np.abs(ry * c - rx * s) - boxes[:, 3]
        gap = np.hypot(np.maximum(lx, 0), np.maximum(ly, 0)) + np.minimum(np.maximum(lx, ly), 0)
        best = np.minimum(best, gap.min(axis=1))
    if len(circles):
        gap = np.hypot(px - circles[:, 0], py - circles[:, 1]) - circles[:, 2]
        best = np.minimum(best, gap.min(axis=1))
    return best


def footprint_clearance(pose, boxes, circles) -> np.ndarray:
    """Gap between the robot footprint at ``pose`` and every shape.

    Parameters
    ----------
    pose : array-like of 3 floats
        ``x, y, heading`` (m, m, rad).
    boxes : ndarray of shape (n, 5)
    circles : ndarray of shape (m, 3)

    Returns
    -------
    ndarray of shape (n + m,)
        Boxes first, then circles. For circles the exact distance between the
        shapes; for boxes the largest separating-axis gap (exact when
        negative up to the penetration depth, a lower bound on the distance
        otherwise). Negative means overlap, i.e. a collision.
    """
    x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
    c, s = np.cos(th), np.sin(th)
    out = np.empty(len(boxes) + len(circles))
    if len(circles):
        rx, ry = circles[:, 0] - x, circles[:, 1] - y
        qx = np.abs(rx * c + ry * s) - _HALF[0]
        qy = np.abs(-rx * s + ry * c) - _HALF[1]
        d = np.hypot(np.maximum(qx, 0), np.maximum(qy, 0)) + np.minimum(np.maximum(qx, qy), 0)
        out[len(boxes) :] = d - circles[:, 2]
    if len(boxes):
        dx, dy = boxes[:, 0] - x, boxes[:, 1] - y
        bc, bs = np.cos(boxes[:, 4]), np.sin(boxes[:, 4])
        # Separating axes: the robot's two axes, then the box's two axes.
        ax = np.stack([np.full_like(bc, c), np.full_like(bc, -s), bc, -bs])
        ay = np.stack([np.full_like(bs, s), np.full_like(bs, c), bs, bc])
        robot_r = _HALF[0] * np.abs(ax * c + ay * s) + _HALF[1] * np.abs(-ax * s + ay * c)
        box_r = boxes[:, 2] * np.abs(ax * bc + ay * bs) + boxes[:, 3] * np.abs(-ax * bs + ay * bc)
        gap = np.abs(ax * dx + ay * dy) - robot_r - box_r
        out[: len(boxes)] = gap.max(axis=0)
    return out


def wall_box(start, end, thickness: float, height: float = 1.0) -> Box:
    """The thin :class:`Box` of a wall from ``start`` to ``end`` (m)."""
    (x0, y0), (x1, y1) = start, end
    length = float(np.hypot(x1 - x0, y1 - y0))
    return Box(
        x=(x0 + x1) / 2,
        y=(y0 + y1) / 2,
        half_x=length / 2,
        half_y=thickness / 2,
        yaw=float(np.arctan2(y1 - y0, x1 - x0)),
        height=height,
    )

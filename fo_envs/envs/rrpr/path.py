"""The ISO 9283 test path of Section 4: the largest cube in the workspace, its diagonal
plane and the rectangle A'B'C'D' of Table II, followed at constant speed and orientation.

The cube: the workspace is the annulus l1/2 <= r <= l1 + l2 (inner radius l1/2, as the
paper states) times the stroke. The largest axis-aligned cube centred on y = 0 has its
inner face on r = l1/2 and its outer corners on r = l1 + l2:
(l1/2 + a)^2 + (a/2)^2 = (l1 + l2)^2, a = 0.6888 m for Table II. Its diagonal plane ABCD
through the edges (x_min, z_max) and (x_max, z_min) is a rectangle a x a sqrt(2) -- not a
square, as the text says -- and A'B'C'D' is that rectangle scaled by 0.8 about its centre:
0.552 m along y, 0.779 m in the x-z diagonal. Table II's points agree to 1.1 mm (z centre 0.476 m).

The listed order A' C' B' D' runs along both diagonals of the rectangle (A'C' and B'D'
cross at its centre): a bow-tie. ``order="perimeter"`` (the default) runs the rectangle's
sides A' B' C' D' A'; ``order="listed"`` the bow-tie A' C' B' D' A'. Both close at A'.
"""

from __future__ import annotations

import numpy as np

from fo_envs.core.validation import check_choice

#: Table II's trajectory points (m)
TABLE_II_POINTS = {
    "A'": np.array([0.319, 0.276, 0.752]),
    "C'": np.array([0.871, -0.276, 0.200]),
    "B'": np.array([0.871, 0.276, 0.200]),
    "D'": np.array([0.319, -0.276, 0.752]),
}
PATH_ORDERS = {"perimeter": ("A'", "B'", "C'", "D'", "A'"), "listed": ("A'", "C'", "B'", "D'", "A'")}
#: A'B' = 0.8 AB (Section 4)
SHRINK = 0.8


def largest_cube_side(l1: float, l2: float) -> float:
    """Side a of the largest cube between r = l1/2 and r = l1 + l2 (faces normal to x, y)."""
    r_in, r_out = 0.5 * l1, l1 + l2
    # (r_in + a)^2 + a^2/4 = r_out^2
    return float((-2.0 * r_in + np.sqrt(4.0 * r_in**2 - 5.0 * (r_in**2 - r_out**2))) / 2.5)


def derived_points(l1: float, l2: float, z_centre: float) -> dict[str, np.ndarray]:
    """A', B', C', D' from the cube geometry (the cube centred at height ``z_centre``)."""
    a = largest_cube_side(l1, l2)
    c = np.array([0.5 * l1 + 0.5 * a, 0.0, z_centre])
    h = 0.5 * SHRINK * a
    return {
        "A'": c + [-h, h, h], "B'": c + [h, h, -h], "C'": c + [h, -h, -h], "D'": c + [-h, -h, h],
    }


class IsoPath:
    """Constant-speed polyline through ``points`` in ``order``, then at rest for ``t_rest``.

    ``__call__(t)`` returns (position (3,), velocity (3,)); the orientation is constant
    (the caller adds theta). The velocity jumps at each vertex (the paper's constant speed).
    """

    def __init__(self, speed: float, order: str = "perimeter", points=None, t_rest: float = 0.5):
        check_choice("path order", order, tuple(PATH_ORDERS))
        if not (np.isfinite(speed) and speed > 0):
            raise ValueError(f"speed must be finite and > 0 m/s (the paper: 0.25, 0.5), got {speed!r}")
        if not (np.isfinite(t_rest) and t_rest >= 0):
            raise ValueError(f"t_rest must be finite and >= 0 s, got {t_rest!r}")
        pts = TABLE_II_POINTS if points is None else points
        self.order = order
        self.names = PATH_ORDERS[order]
        self.vertices = np.array([np.asarray(pts[n], dtype=float) for n in self.names])
        seg = np.diff(self.vertices, axis=0)
        self.lengths = np.linalg.norm(seg, axis=1)
        self.directions = seg / self.lengths[:, None]
        self.speed = float(speed)
        self.t_vertex = np.concatenate([[0.0], np.cumsum(self.lengths)]) / self.speed
        self.t_move = float(self.t_vertex[-1])
        self.t_rest = float(t_rest)
        self.duration = self.t_move + self.t_rest

    @property
    def length(self) -> float:
        return float(self.lengths.sum())

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        if t <= 0.0:
            return self.vertices[0].copy(), self.speed * self.directions[0]
        if t >= self.t_move:
            return self.vertices[-1].copy(), np.zeros(3)
        i = int(np.searchsorted(self.t_vertex, t, side="right") - 1)
        d = self.directions[i]
        return self.vertices[i] + self.speed * (t - self.t_vertex[i]) * d, self.speed * d

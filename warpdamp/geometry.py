"""Cell geometry (convex prisms given by their planes), the layout of filled cells on the beam, and
the random filling of a cell with balls.

A cell is the convex set ``{x' : n_k . x' <= d_k}`` in its body frame (origin at the cell centre on the
beam's neutral axis, x' across the beam, y' along it, z' up); ``n_k`` are outward unit normals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ConfigError


@dataclass(frozen=True)
class CellShape:
    """A prism cell: side planes from a convex polygon in x'-y', and the two face sheets at z' = +-h/2."""

    normals: np.ndarray
    """outward unit normals of all planes, shape (n_planes, 3)"""
    offsets: np.ndarray
    """plane offsets d_k [m], shape (n_planes,)"""
    height: float
    """cell height h [m] (core thickness)"""
    area: float
    """cross-section area [m^2]"""
    name: str = "hexagon"

    @property
    def n_planes(self) -> int:
        return int(self.offsets.shape[0])

    def inscribed_radius(self) -> float:
        """Radius of the largest circle inside the cross-section [m] (distance to the nearest side)."""
        side = np.abs(self.normals[:, 2]) < 0.5
        return float(np.min(self.offsets[side]))

    def side_clearance(self, p: np.ndarray) -> np.ndarray:
        """Distance [m] from points ``p`` (..., 3) to the nearest side plane (negative outside)."""
        side = np.abs(self.normals[:, 2]) < 0.5
        return np.min(self.offsets[side] - p @ self.normals[side].T, axis=-1)

    @property
    def volume(self) -> float:
        return self.area * self.height


def _prism(normals_2d, offsets_2d, height, area, name):
    n2 = np.asarray(normals_2d, dtype=np.float64)
    n = np.concatenate([np.column_stack([n2, np.zeros(len(n2))]), [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]])
    d = np.concatenate([np.asarray(offsets_2d, dtype=np.float64), [height / 2.0, height / 2.0]])
    return CellShape(n, d, float(height), float(area), name)


def hexagon_cell(circumradius: float, height: float) -> CellShape:
    """Regular hexagonal prism with vertices at x' = +-R and flats at y' = +-sqrt(3) R / 2 (Eqs. 8-11,
    with Eq. 10's sign error corrected)."""
    R = float(circumradius)
    angles = np.deg2rad([90.0, 30.0, -30.0, -90.0, -150.0, 150.0])
    normals = np.column_stack([np.cos(angles), np.sin(angles)])
    apothem = np.sqrt(3.0) / 2.0 * R
    return _prism(normals, np.full(6, apothem), height, 1.5 * np.sqrt(3.0) * R * R, "hexagon")


def rectangle_cell(size_x: float, size_y: float, height: float) -> CellShape:
    """Rectangular (or square) pocket of ``size_x`` by ``size_y`` [m]."""
    normals = [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]
    offsets = [size_x / 2.0, size_x / 2.0, size_y / 2.0, size_y / 2.0]
    return _prism(normals, offsets, height, size_x * size_y, "rectangle")


def patch_layout(circumradius: float, columns: int, rows: int, tip_y: float, x_centre: float = 0.0):
    """Centres (x, y) [m] of a contiguous block of ``columns`` x ``rows`` hexagonal cells whose outer
    edge is at ``tip_y``: columns across the width at 1.5 R, rows along the beam at sqrt(3) R, odd
    columns offset by sqrt(3) R / 2 (a honeycomb). The default 16 x 5 block of R = 3 mm cells covers
    about 30 mm x 80 mm at the tip (80 cells), our reading of the paper's Fig. 4."""
    R = float(circumradius)
    a = np.sqrt(3.0) / 2.0 * R
    xs, ys = [], []
    for col in range(columns):
        for row in range(rows):
            xs.append(x_centre + (col - (columns - 1) / 2.0) * 1.5 * R)
            ys.append(tip_y - a - row * 2.0 * a - (col % 2) * a)
    return np.asarray(xs), np.asarray(ys)


def fill_cell(shape: CellShape, radius: float, count: int, rng: np.random.Generator, candidates: int = 4000,
              key: str = "particles.per_cell", attempts: int = 20) -> np.ndarray:
    """Place ``count`` balls of ``radius`` [m] in ``shape`` without overlap by random sequential
    deposition: for each ball, ``candidates`` random (x', y') positions are tried and the one where a
    ball dropped from above comes to rest lowest (on the floor or on earlier balls) is kept. The result
    is a loose random bed that a short dynamic settle under gravity compacts.

    Returns positions [m] in the cell frame, shape (count, 3). Near the packing limit a deposition can
    jam; up to ``attempts`` fresh depositions are tried before :class:`ConfigError` (naming ``key``)
    says that the balls do not fit.
    """
    r = float(radius)
    if 2.0 * r > 2.0 * shape.inscribed_radius() or 2.0 * r > shape.height:
        raise ConfigError("particles.radius", f"a ball of radius {r:g} m does not fit in the cell "
                          f"(inscribed radius {shape.inscribed_radius():g} m, height {shape.height:g} m)")
    floor = -shape.height / 2.0 + r
    top = shape.height / 2.0 - r
    side = np.abs(shape.normals[:, 2]) < 0.5
    ns, ds = shape.normals[side][:, :2], shape.offsets[side] - r
    ext = float(np.max(ds)) * 2.0
    for attempt in range(attempts):
        pos = _deposit(count, r, floor, top, ns, ds, ext, rng, candidates)
        if pos is not None:
            return pos
    raise ConfigError(key, f"{count} balls of radius {r:g} m do not fit in the cell "
                      f"({attempts} random depositions left balls above the lid)")


def _deposit(count, r, floor, top, ns, ds, ext, rng, candidates):
    pos = np.zeros((count, 3))
    for b in range(count):
        xy = rng.uniform(-ext, ext, size=(candidates, 2))
        xy = xy[np.all(xy @ ns.T <= ds, axis=1)]
        if xy.shape[0] == 0:
            raise ConfigError("particles.radius", "no room for a ball across the cell")
        z = np.full(xy.shape[0], floor)
        if b:
            d2 = np.sum((xy[:, None, :] - pos[None, :b, :2]) ** 2, axis=2)
            rest = pos[None, :b, 2] + np.sqrt(np.maximum((2.0 * r) ** 2 - d2, 0.0))
            z = np.maximum(z, np.max(np.where(d2 < (2.0 * r) ** 2, rest, -np.inf), axis=1))
        best = int(np.argmin(z))
        if z[best] > top + 1e-12:
            return None
        pos[b] = (xy[best, 0], xy[best, 1], z[best])
    return pos


def bed_height(shape: CellShape, z: np.ndarray, radius: np.ndarray) -> float:
    """Packed-bed height [m]: top of the highest ball above the floor."""
    if z.size == 0:
        return 0.0
    return float(np.max(z + radius) + shape.height / 2.0)

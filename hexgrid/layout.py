"""Hex conventions and the world <-> axial mapping.

Conventions (design.md section 3), written once here:

* pointy-top hexagons, axial coordinates ``(q, r)``; the q axis points along +x, the r axis 60 deg
  counter-clockwise from it;
* ``r_c`` is the inner radius (apothem, centre to edge midpoint): neighbouring centres are
  ``2*r_c`` apart; the circumradius (centre to corner = side length) is ``2*r_c/sqrt(3)``;
* cell centre before the layout's rotation theta and origin o: ``x = 2*r_c*(q + r/2)``,
  ``y = sqrt(3)*r_c*r``; world = o + R(theta) @ (x, y);
* directions 0..5 counter-clockwise from +q: 0 (+1,0) 0 deg, 1 (0,+1) 60 deg, 2 (-1,+1) 120 deg,
  3 (-1,0) 180 deg, 4 (0,-1) 240 deg, 5 (+1,-1) 300 deg (before rotation);
* corner k (0..5) sits at angle 30 + 60*k deg; the edge crossed by direction d joins corners
  (d-1) mod 6 and d;
* the turn between consecutive steps is ``(d_next - d) mod 6`` mapped into -2..3 (+1 = 60 deg left).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Union

import numpy as np

from .errors import InvalidLayout

SQRT3 = math.sqrt(3.0)

#: Axial offsets (dq, dr) of directions 0..5, shape (6, 2).
DIRECTIONS = np.array([(1, 0), (0, 1), (-1, 1), (-1, 0), (0, -1), (1, -1)], dtype=np.int64)
DIRECTIONS.setflags(write=False)


@dataclass(frozen=True, slots=True, order=True)
class Hex:
    """One axial cell; a small immutable value for readable code and tests."""

    q: int
    r: int

    def __add__(self, other: "Hex") -> "Hex":
        return Hex(self.q + other.q, self.r + other.r)

    def __sub__(self, other: "Hex") -> "Hex":
        return Hex(self.q - other.q, self.r - other.r)

    def neighbour(self, direction: int) -> "Hex":
        dq, dr = DIRECTIONS[direction % 6]
        return Hex(self.q + int(dq), self.r + int(dr))

    def distance(self, other: "Hex") -> int:
        return int(hex_distance(np.array([self.q, self.r]), np.array([other.q, other.r]))[0])

    def as_array(self) -> np.ndarray:
        return np.array([self.q, self.r], dtype=np.int64)


CellLike = Union[Hex, np.ndarray, tuple, list]


def as_cells(cells: CellLike) -> np.ndarray:
    """Cells as an int64 array of shape (N, 2) (a single cell becomes shape (1, 2))."""
    if isinstance(cells, Hex):
        return np.array([[cells.q, cells.r]], dtype=np.int64)
    arr = np.asarray(cells)
    if arr.ndim == 1:
        arr = arr.reshape(1, -1)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"cells must have shape (N, 2), got {arr.shape}")
    if not np.issubdtype(arr.dtype, np.integer):
        if not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr)):
            raise ValueError("cells must be integer axial coordinates")
    return arr.astype(np.int64, copy=False)


def hex_distance(a: CellLike, b: CellLike) -> np.ndarray:
    """Number of steps between cells (cube distance); shape (N,) for (N, 2) inputs."""
    d = as_cells(a) - as_cells(b)
    dq, dr = d[:, 0], d[:, 1]
    return (np.abs(dq) + np.abs(dr) + np.abs(dq + dr)) // 2


def neighbours(cells: CellLike) -> np.ndarray:
    """The six neighbours of each cell, shape (N, 6, 2), in direction order 0..5."""
    return as_cells(cells)[:, None, :] + DIRECTIONS[None, :, :]


def direction_between(a: CellLike, b: CellLike) -> np.ndarray:
    """Direction index 0..5 of the step a -> b for adjacent cells; raises ValueError otherwise."""
    d = as_cells(b) - as_cells(a)
    match = np.all(d[:, None, :] == DIRECTIONS[None, :, :], axis=2)
    if not np.all(match.any(axis=1)):
        raise ValueError("cells are not adjacent")
    return match.argmax(axis=1)


def turn(d_from: np.ndarray | int, d_to: np.ndarray | int) -> np.ndarray | int:
    """Signed turn (d_to - d_from) mod 6 mapped into -2..3 (+1 = 60 deg left)."""
    t = (np.asarray(d_to) - np.asarray(d_from)) % 6
    t = np.where(t > 3, t - 6, t)
    return int(t) if t.ndim == 0 else t


def rotate_cells(cells: CellLike, steps: int) -> np.ndarray:
    """Rotate cells about the origin cell by ``steps`` x 60 deg counter-clockwise."""
    c = as_cells(cells)
    q, r = c[:, 0], c[:, 1]
    x, z = q, r
    y = -q - r
    for _ in range(steps % 6):
        # cube rotation by +60 deg: (x, y, z) -> (-z, -x, -y)
        x, y, z = -z, -x, -y
    return np.stack([x, z], axis=1)


def cube_round(qr: np.ndarray) -> np.ndarray:
    """Round fractional axial coordinates (N, 2) to the containing cell (cube rounding)."""
    q = qr[:, 0]
    r = qr[:, 1]
    s = -q - r
    rq, rr, rs = np.round(q), np.round(r), np.round(s)
    dq, dr, ds = np.abs(rq - q), np.abs(rr - r), np.abs(rs - s)
    fix_q = (dq > dr) & (dq > ds)
    fix_r = ~fix_q & (dr > ds)
    rq = np.where(fix_q, -rr - rs, rq)
    rr = np.where(fix_r, -rq - rs, rr)
    return np.stack([rq, rr], axis=1).astype(np.int64)


@dataclass(frozen=True, slots=True)
class Layout:
    """Hex geometry: apothem ``r_c`` (m), world origin of cell (0, 0)'s centre, rotation (rad).

    Conversions are one 2x2 matrix product plus cube rounding, so they vectorise.
    """

    r_c: float
    origin: tuple[float, float] = (0.0, 0.0)
    rotation: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.r_c) and self.r_c > 0):
            raise InvalidLayout(f"r_c must be a positive finite number, got {self.r_c!r}")
        if not all(math.isfinite(v) for v in (*self.origin, self.rotation)):
            raise InvalidLayout("layout origin and rotation must be finite")
        object.__setattr__(self, "origin", (float(self.origin[0]), float(self.origin[1])))
        object.__setattr__(self, "r_c", float(self.r_c))
        object.__setattr__(self, "rotation", float(self.rotation))

    @property
    def circumradius(self) -> float:
        """Centre to corner distance (= side length), ``2*r_c/sqrt(3)``."""
        return 2.0 * self.r_c / SQRT3

    @property
    def matrix(self) -> np.ndarray:
        """2x2 matrix mapping axial (q, r) to world offsets from the origin."""
        c, s = math.cos(self.rotation), math.sin(self.rotation)
        rot = np.array([[c, -s], [s, c]])
        basis = self.r_c * np.array([[2.0, 1.0], [0.0, SQRT3]])
        return rot @ basis

    def direction_angle(self, direction: np.ndarray | int) -> np.ndarray | float:
        """World yaw (rad) of hex direction index 0..5."""
        a = self.rotation + np.asarray(direction) * (math.pi / 3.0)
        return float(a) if np.ndim(a) == 0 else a

    def nearest_direction(self, yaw: np.ndarray | float) -> np.ndarray | int:
        """Direction index 0..5 closest to a world yaw (rad)."""
        k = np.round((np.asarray(yaw, dtype=float) - self.rotation) / (math.pi / 3.0))
        d = np.mod(k, 6).astype(np.int64)
        return int(d) if d.ndim == 0 else d

    def cell_to_world(self, cells: CellLike) -> np.ndarray:
        """Cell centres in world coordinates, shape (N, 2)."""
        c = as_cells(cells).astype(float)
        return c @ self.matrix.T + np.asarray(self.origin)

    def world_to_fractional(self, points: np.ndarray) -> np.ndarray:
        """Fractional axial coordinates of world points (N, 2)."""
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        return (p - np.asarray(self.origin)) @ np.linalg.inv(self.matrix).T

    def world_to_cell(self, points: np.ndarray) -> np.ndarray:
        """The cell containing each world point, shape (N, 2); NaN points raise ValueError."""
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        if not np.all(np.isfinite(p)):
            raise ValueError("points must be finite (got NaN or inf)")
        return cube_round(self.world_to_fractional(p))

    def corners(self, cells: CellLike) -> np.ndarray:
        """Corner polygons in world coordinates, shape (N, 6, 2), counter-clockwise from 30 deg."""
        centres = self.cell_to_world(cells)
        ang = self.rotation + np.radians(30.0 + 60.0 * np.arange(6))
        offs = self.circumradius * np.stack([np.cos(ang), np.sin(ang)], axis=1)
        return centres[:, None, :] + offs[None, :, :]

    def edge(self, cell: CellLike, direction: int) -> np.ndarray:
        """The edge of ``cell`` crossed by a step in ``direction``: its two corners, shape (2, 2)."""
        poly = self.corners(cell)[0]
        return np.stack([poly[(direction - 1) % 6], poly[direction % 6]])

"""Benchmark scenarios: maps (synthetic, ROS map_server, MovingAI), vehicle and start/goal poses.

A scenario is read from ``scenarios.toml`` (committed beside this module) and resolved into a
:class:`Scenario`: an obstacle raster in the world frame plus the vehicle (``r_min_m``,
``footprint_m``) and the fixed start and goal poses with headings. Every peer plans on the same
:class:`MapRaster`; the "centre allowed" raster (:meth:`MapRaster.allowed`) is the footprint-inflated
map that sampling and grid peers check against.

Conventions: rasters are laid out as nav_msgs/OccupancyGrid (row 0 at the bottom, +row = +y),
pixel (row, col) covers ``[col, col+1] x [row, row+1] * resolution`` from ``origin`` (x, y); unknown
pixels are obstacles; the area outside the raster is an obstacle too (the vehicle stays on the map).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import cv2
import numpy as np
from scipy import ndimage

SCENARIO_FILE = Path(__file__).with_name("scenarios.toml")


class ScenarioError(ValueError):
    """A scenario entry is malformed or its map cannot be read; ``name`` is the scenario."""

    def __init__(self, name: str, message: str) -> None:
        super().__init__(f"scenario {name!r}: {message}")
        self.name = name


@dataclass(frozen=True)
class MapRaster:
    """A boolean obstacle raster in the world: ``obstacle`` (rows, cols), square pixels of
    ``resolution_m``, the outer corner of pixel (0, 0) at world ``origin`` (x, y); yaw 0."""

    obstacle: np.ndarray
    resolution_m: float
    origin: tuple[float, float] = (0.0, 0.0)

    @property
    def shape(self) -> tuple[int, int]:
        return int(self.obstacle.shape[0]), int(self.obstacle.shape[1])

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """World bounds (x_min, y_min, x_max, y_max) in metres."""
        h, w = self.shape
        x0, y0 = self.origin
        return x0, y0, x0 + w * self.resolution_m, y0 + h * self.resolution_m

    def pixel_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(row, col, inside) of the pixel containing each world point (N, 2); row/col are clipped
        into the raster, ``inside`` says whether the point is on the map."""
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        col = np.floor((p[:, 0] - self.origin[0]) / self.resolution_m).astype(np.int64)
        row = np.floor((p[:, 1] - self.origin[1]) / self.resolution_m).astype(np.int64)
        h, w = self.shape
        inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
        return np.clip(row, 0, h - 1), np.clip(col, 0, w - 1), inside

    def pixel_centres(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """World centres (N, 2) of pixels (rows, cols)."""
        res = self.resolution_m
        return np.stack(
            [self.origin[0] + (np.asarray(cols) + 0.5) * res, self.origin[1] + (np.asarray(rows) + 0.5) * res],
            axis=1,
        )

    @cached_property
    def _centre_distance_m(self) -> np.ndarray:
        """Distance (m) from each pixel centre to the nearest obstacle pixel centre, the map's
        outside counting as obstacle (a one-pixel obstacle border is added for the transform)."""
        padded = np.pad(self.obstacle, 1, constant_values=True)
        d = ndimage.distance_transform_edt(~padded) * self.resolution_m
        return d[1:-1, 1:-1]

    def allowed(self, footprint_m: float) -> np.ndarray:
        """"Centre allowed" raster (rows, cols) bool for a disc footprint of radius ``footprint_m``:
        True where every obstacle pixel's square is at least ``footprint_m`` from the pixel centre.
        Uses the lower bound (centre distance - res/sqrt(2)) on the distance to a square, so it is
        conservative by at most 0.3 pixels."""
        return self._centre_distance_m - self.resolution_m / math.sqrt(2.0) >= footprint_m

    def cropped(self, bounds: tuple[float, float, float, float]) -> "MapRaster":
        """The part of the raster inside world ``bounds`` (x_min, y_min, x_max, y_max), whole pixels."""
        res = self.resolution_m
        h, w = self.shape
        c0 = max(int(math.floor((bounds[0] - self.origin[0]) / res)), 0)
        r0 = max(int(math.floor((bounds[1] - self.origin[1]) / res)), 0)
        c1 = min(int(math.ceil((bounds[2] - self.origin[0]) / res)), w)
        r1 = min(int(math.ceil((bounds[3] - self.origin[1]) / res)), h)
        origin = (self.origin[0] + c0 * res, self.origin[1] + r0 * res)
        return MapRaster(self.obstacle[r0:r1, c0:c1].copy(), res, origin)

    def upsampled(self, factor: int) -> "MapRaster":
        """The same obstacle geometry on pixels ``factor`` times smaller (nearest neighbour)."""
        if factor == 1:
            return self
        obs = np.repeat(np.repeat(self.obstacle, factor, axis=0), factor, axis=1)
        return MapRaster(obs, self.resolution_m / factor, self.origin)


@dataclass(frozen=True)
class Scenario:
    """One benchmark problem. Poses are (x, y, yaw) in metres and radians."""

    name: str
    kind: str  # "synthetic" | "ros" | "movingai"
    description: str
    raster: MapRaster
    r_min_m: float
    footprint_m: float
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    quick: bool = False
    source: str = ""

    @cached_property
    def allowed(self) -> np.ndarray:
        return self.raster.allowed(self.footprint_m)


# ---------------------------------------------------------------------------------------------
# Synthetic maps (deterministic): every generator returns a MapRaster with a wall around it.


def _canvas(width_m: float, height_m: float, res: float) -> np.ndarray:
    h, w = int(round(height_m / res)), int(round(width_m / res))
    obs = np.zeros((h, w), dtype=bool)
    obs[0, :] = obs[-1, :] = obs[:, 0] = obs[:, -1] = True
    return obs


def _box(obs: np.ndarray, res: float, x0: float, y0: float, x1: float, y1: float) -> None:
    """Mark the world rectangle [x0, x1] x [y0, y1] (origin at the raster corner) as obstacle."""
    c0, c1 = int(math.floor(x0 / res)), int(math.ceil(x1 / res))
    r0, r1 = int(math.floor(y0 / res)), int(math.ceil(y1 / res))
    obs[max(r0, 0) : max(r1, 0), max(c0, 0) : max(c1, 0)] = True


def parking_lot(res: float = 0.1) -> MapRaster:
    """60 x 40 m lot: a single row of parked cars along the south and north walls and a double row
    in the middle (cars 2.0 x 4.6 m in 2.6 m stalls, a few stalls empty), 9 m aisles between them,
    kerb islands at the west row ends and a barrier across part of the east side."""
    obs = _canvas(60.0, 40.0, res)
    rows = ((2.0, 1), (15.6, 2), (33.4, 1))  # (lower edge y, cars deep)
    empty = {(0, 5), (1, 9), (1, 10), (2, 3)}
    for ri, (y, deep) in enumerate(rows):
        for k in range(16):
            if (ri, k) not in empty:
                x = 8.3 + 2.6 * k
                _box(obs, res, x, y, x + 2.0, y + 4.6 * deep)
        _box(obs, res, 5.5, y, 7.0, y + 4.6 * deep)  # kerb island
    _box(obs, res, 56.0, 10.0, 56.6, 30.0)  # barrier
    return MapRaster(obs, res)


def corridor(res: float = 0.1) -> MapRaster:
    """L-shaped corridor 6 m wide: 36 m east, a 90 degree bend, 26 m north, in a 44 x 36 m block."""
    obs = np.ones((int(round(36.0 / res)), int(round(44.0 / res))), dtype=bool)
    free = np.zeros_like(obs)
    _box(free, res, 2.0, 2.0, 38.0, 8.0)  # east leg
    _box(free, res, 32.0, 2.0, 38.0, 34.0)  # north leg
    obs &= ~free
    return MapRaster(obs, res)


def forest(res: float = 0.1, seed: int = 7) -> MapRaster:
    """40 x 40 m field of 60 round posts (radius 0.25-0.5 m) at seeded random places, keeping 4 m
    discs around the start and goal corners free."""
    obs = _canvas(40.0, 40.0, res)
    rng = np.random.default_rng(seed)
    yy, xx = (np.mgrid[0 : obs.shape[0], 0 : obs.shape[1]] + 0.5) * res
    keep_free = [(4.0, 4.0), (36.0, 36.0)]
    placed = 0
    while placed < 60:
        cx, cy = rng.uniform(2.0, 38.0, size=2)
        rad = rng.uniform(0.25, 0.5)
        if any(math.hypot(cx - fx, cy - fy) < 4.0 for fx, fy in keep_free):
            continue
        obs |= (xx - cx) ** 2 + (yy - cy) ** 2 <= rad**2
        placed += 1
    return MapRaster(obs, res)


def open_field(res: float = 0.1) -> MapRaster:
    """An empty 50 x 50 m field with a wall around it: planning is purely about the turns."""
    return MapRaster(_canvas(50.0, 50.0, res), res)


SYNTHETIC = {"parking_lot": parking_lot, "corridor": corridor, "forest": forest, "open_field": open_field}


# ---------------------------------------------------------------------------------------------
# File maps


def _parse_map_yaml(path: Path) -> dict:
    """The flat ``key: value`` map_server yaml (no nesting besides the origin list)."""
    out: dict = {}
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if not line or ":" not in line:
            continue
        key, value = (s.strip() for s in line.split(":", 1))
        if value.startswith("["):
            out[key] = [float(v) for v in value.strip("[]").split(",")]
        else:
            try:
                out[key] = float(value)
            except ValueError:
                out[key] = value
    return out


def load_ros_map(yaml_path: Path) -> MapRaster:
    """A map_server map (.yaml + image) as map_server classifies it: p = (255 - v) / 255 (or v / 255
    with ``negate``), occupied when p > occupied_thresh, free when p < free_thresh, else unknown
    (an obstacle here). Image row 0 is the top (max y), so the image is flipped."""
    meta = _parse_map_yaml(yaml_path)
    img = cv2.imread(str(yaml_path.parent / str(meta["image"])), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise ScenarioError(yaml_path.stem, f"cannot read image {meta['image']!r}")
    v = img.astype(float)
    p = v / 255.0 if int(meta.get("negate", 0)) else (255.0 - v) / 255.0
    free = p < float(meta.get("free_thresh", 0.196))
    origin = meta.get("origin", [0.0, 0.0, 0.0])
    if abs(origin[2]) > 1e-9:
        raise ScenarioError(yaml_path.stem, "maps with a rotated origin are not used by the benchmark")
    return MapRaster(np.flipud(~free).copy(), float(meta["resolution"]), (origin[0], origin[1]))


def load_movingai(map_path: Path, cell_m: float) -> MapRaster:
    """A MovingAI .map: '.', 'G', 'S' passable, everything else an obstacle; ``cell_m`` metres per
    cell; file line 0 is y = 0 (the maps have no "up", keeping the file order avoids a flip)."""
    lines = map_path.read_text().splitlines()
    header = {}
    i = 0
    while i < len(lines) and lines[i].strip() != "map":
        k, _, v = lines[i].strip().partition(" ")
        header[k] = v
        i += 1
    rows = [ln.rstrip("\r") for ln in lines[i + 1 : i + 1 + int(header["height"])]]
    grid = np.array([list(r) for r in rows])
    return MapRaster(~np.isin(grid, [".", "G", "S"]), float(cell_m))


# ---------------------------------------------------------------------------------------------


def _pose(name: str, value: list) -> tuple[float, float, float]:
    if len(value) != 3:
        raise ScenarioError(name, f"a pose is [x_m, y_m, yaw_deg], got {value!r}")
    return float(value[0]), float(value[1]), math.radians(float(value[2]))


def load_scenarios(
    path: Path = SCENARIO_FILE, data_dir: Path | None = None, quick: bool = False
) -> tuple[list[Scenario], list[str]]:
    """Read the scenario file; returns (scenarios, skipped) where ``skipped`` names scenarios whose
    data is absent (``data_dir`` None or missing files). ``quick`` keeps only entries marked quick."""
    spec = tomllib.loads(path.read_text())
    out: list[Scenario] = []
    skipped: list[str] = []
    for entry in spec["scenario"]:
        name = entry["name"]
        if quick and not entry.get("quick", False):
            continue
        kind = entry["kind"]
        if kind == "synthetic":
            raster = SYNTHETIC[entry["generator"]](float(entry.get("resolution_m", 0.1)))
            source = f"generated: tools.bench.scenarios.{entry['generator']}"
        else:
            rel = Path(entry["file"])
            if data_dir is None or not (data_dir / rel).is_file():
                skipped.append(name)
                continue
            if kind == "ros":
                raster = load_ros_map(data_dir / rel)
            elif kind == "movingai":
                raster = load_movingai(data_dir / rel, float(entry["cell_m"]))
            else:
                raise ScenarioError(name, f"unknown kind {kind!r}")
            source = f"../shared/data/{rel}"
        if "crop" in entry:
            raster = raster.cropped(tuple(float(v) for v in entry["crop"]))
        raster = raster.upsampled(int(entry.get("upsample", 1)))
        sc = Scenario(
            name=name,
            kind=kind,
            description=entry.get("description", ""),
            raster=raster,
            r_min_m=float(entry["r_min_m"]),
            footprint_m=float(entry["footprint_m"]),
            start=_pose(name, entry["start"]),
            goal=_pose(name, entry["goal"]),
            quick=bool(entry.get("quick", False)),
            source=source,
        )
        for label, pose in (("start", sc.start), ("goal", sc.goal)):
            r, c, inside = raster.pixel_of(np.array([pose[:2]]))
            if not inside[0] or not sc.allowed[r[0], c[0]]:
                raise ScenarioError(name, f"{label} {pose[:2]} is not an allowed footprint centre")
        out.append(sc)
    return out, skipped

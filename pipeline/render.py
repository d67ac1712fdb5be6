"""PNG pictures of a plan (opencv): map, hex grid, search state, grid path and smooth path.

Colours follow the paper's Table I (pipeline.hexdraw): free light grey, occupied dark grey,
start red, target blue, open green, closed pink, dead yellow; raw obstacles (raster cells or
points) are drawn black on top of the cells, the grid path as a black polyline through the cell
centres and the smooth path in :data:`SMOOTH_PATH_COLOUR` (or coloured by |kappa| / kappa_max).
Start and goal are arrows (dots without a heading); a scale bar sits in the bottom-left corner and
a legend of the classes shown in the top-left. World +y points up in the picture.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import cv2
import numpy as np

from hexgrid import HexGrid, OccupancyRaster
from hexgrid.grid import CellState
from planner.results import PlanResult, TraceState

from .atomic import atomic_output
from .hexdraw import UNKNOWN_CLASS, class_colour, curvature_colours, endpoint_pose, grid_classes, trace_classes

__all__ = ["GRID_PATH_COLOUR", "SMOOTH_PATH_COLOUR", "Picture", "render_plan", "write_plan_png", "write_png"]

#: RGB of the smooth path and of the grid path.
SMOOTH_PATH_COLOUR = (255, 120, 0)
GRID_PATH_COLOUR = (0, 0, 0)
_OBSTACLE_COLOUR = (0, 0, 0)
_OUTLINE_COLOUR = (235, 235, 235)
_PARENT_COLOUR = (110, 110, 110)
_BACKGROUND = (255, 255, 255)

_CLASS_NAMES = {
    TraceState.FREE: "free", TraceState.OCCUPIED: "occupied", TraceState.START: "start",
    TraceState.TARGET: "target", TraceState.OPEN: "open", TraceState.CLOSED: "closed",
    TraceState.DEAD: "dead", UNKNOWN_CLASS: "unknown",
}


def _bgr(rgb) -> tuple[int, int, int]:
    return int(rgb[2]), int(rgb[1]), int(rgb[0])


@dataclass(frozen=True)
class Picture:
    """A rendered plan: ``image`` (H, W, 3) uint8 BGR and the world -> pixel mapping
    (``px_per_m``; world point (x_min, y_max) sits at pixel (margin, margin))."""

    image: np.ndarray
    px_per_m: float
    x_min: float
    y_max: float
    margin: int

    def to_pixel(self, xy: np.ndarray) -> np.ndarray:
        """World points (N, 2) in metres to pixel (column, row) floats, shape (N, 2)."""
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        return np.stack([(p[:, 0] - self.x_min) * self.px_per_m + self.margin,
                         (self.y_max - p[:, 1]) * self.px_per_m + self.margin], axis=1)

    def to_world(self, px: np.ndarray) -> np.ndarray:
        """Pixel (column, row) (N, 2) to world points in metres."""
        p = np.asarray(px, dtype=float).reshape(-1, 2)
        return np.stack([(p[:, 0] - self.margin) / self.px_per_m + self.x_min,
                         self.y_max - (p[:, 1] - self.margin) / self.px_per_m], axis=1)


def _shift(pixels: np.ndarray, bits: int = 4) -> np.ndarray:
    """Pixel floats to opencv's fixed-point int32 (``shift=bits``) for sub-pixel drawing."""
    return np.round(pixels * (1 << bits)).astype(np.int32)


def _bounds(result: PlanResult, raster: OccupancyRaster | None, points: np.ndarray | None) -> np.ndarray:
    grid = result.grid
    parts = [grid.layout.corners(grid.cells()[grid.states.ravel() != CellState.OUTSIDE]).reshape(-1, 2)]
    if raster is not None:
        parts.append(raster.corners_world())
    if points is not None and len(points):
        parts.append(np.asarray(points, dtype=float).reshape(-1, 2))
    if result.smooth is not None and len(result.smooth.x):
        parts.append(np.column_stack([result.smooth.x, result.smooth.y]))
    allp = np.concatenate([p for p in parts if len(p)])
    return np.array([allp.min(axis=0), allp.max(axis=0)])


def _nice_length(target_m: float) -> float:
    """The 1-2-5 x 10^k length nearest below ``target_m``."""
    k = 10.0 ** math.floor(math.log10(target_m))
    for m in (5.0, 2.0, 1.0):
        if m * k <= target_m:
            return m * k
    return k


def _fill_cells(img: np.ndarray, pic: Picture, grid: HexGrid, cells: np.ndarray, codes: np.ndarray) -> None:
    if len(cells) == 0:
        return
    polys = _shift(pic.to_pixel(grid.layout.corners(cells).reshape(-1, 2))).reshape(-1, 6, 2)
    for code in np.unique(codes):
        cv2.fillPoly(img, list(polys[codes == code]), _bgr(class_colour(int(code))), cv2.LINE_AA, shift=4)
    if grid.layout.r_c * pic.px_per_m >= 4.0:  # outlines only where cells are big enough to see
        cv2.polylines(img, list(polys), True, _bgr(_OUTLINE_COLOUR), 1, cv2.LINE_AA, shift=4)


def _draw_raster(img: np.ndarray, pic: Picture, raster: OccupancyRaster) -> None:
    """Black where an output pixel's centre falls in an occupied raster cell."""
    h, w = img.shape[:2]
    cols, rows = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    world = pic.to_world(np.column_stack([cols.ravel(), rows.ravel()]))
    frame = raster.world_to_frame(world) / raster.resolution_m
    c = np.floor(frame[:, 0]).astype(np.int64)
    r = np.floor(frame[:, 1]).astype(np.int64)
    rh, rw = raster.shape
    inside = (c >= 0) & (c < rw) & (r >= 0) & (r < rh)
    occupied = np.zeros(len(world), dtype=bool)
    occupied[inside] = raster.states[r[inside], c[inside]] == CellState.OCCUPIED
    img.reshape(-1, 3)[occupied] = _bgr(_OBSTACLE_COLOUR)


def _draw_points(img: np.ndarray, pic: Picture, points: np.ndarray) -> None:
    px = np.floor(pic.to_pixel(points)).astype(np.int64)
    h, w = img.shape[:2]
    ok = (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
    img[px[ok, 1], px[ok, 0]] = _bgr(_OBSTACLE_COLOUR)


def _draw_endpoint(img, pic: Picture, result: PlanResult, ep, state: TraceState) -> None:
    layout = result.grid.layout
    xy, yaw = endpoint_pose(layout, ep)
    colour = _bgr(class_colour(state))
    p = pic.to_pixel(xy)[0]
    radius = max(3.0, 0.35 * layout.r_c * pic.px_per_m)
    cv2.circle(img, tuple(_shift(p)), int(radius * 16), colour, -1, cv2.LINE_AA, shift=4)
    cv2.circle(img, tuple(_shift(p)), int(radius * 16), (0, 0, 0), 1, cv2.LINE_AA, shift=4)
    if yaw is not None:
        tip = pic.to_pixel(xy + 1.6 * layout.r_c * np.array([math.cos(yaw), math.sin(yaw)]))[0]
        cv2.arrowedLine(img, tuple(_shift(p)), tuple(_shift(tip)), colour, max(2, int(radius / 3)),
                        cv2.LINE_AA, shift=4, tipLength=0.35)


def _draw_scale_bar(img: np.ndarray, pic: Picture) -> None:
    h, w = img.shape[:2]
    length_m = _nice_length(0.2 * (w - 2 * pic.margin) / pic.px_per_m)
    length_px = int(round(length_m * pic.px_per_m))
    x0, y0 = pic.margin, h - pic.margin // 2 - 4
    cv2.rectangle(img, (x0 - 4, y0 - 20), (x0 + length_px + 4, y0 + 6), _bgr(_BACKGROUND), -1)
    cv2.line(img, (x0, y0), (x0 + length_px, y0), (0, 0, 0), 3)
    for x in (x0, x0 + length_px):
        cv2.line(img, (x, y0 - 6), (x, y0 + 4), (0, 0, 0), 2)
    label = f"{length_m:g} m"
    cv2.putText(img, label, (x0, y0 - 9), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)


def _draw_legend(img: np.ndarray, codes: np.ndarray) -> None:
    present = sorted(set(int(c) for c in codes))
    cv2.rectangle(img, (4, 4), (104, 10 + 18 * len(present)), _bgr(_BACKGROUND), -1)
    y = 8
    for code in present:
        cv2.rectangle(img, (8, y), (22, y + 14), _bgr(class_colour(code)), -1)
        cv2.rectangle(img, (8, y), (22, y + 14), (0, 0, 0), 1)
        cv2.putText(img, _CLASS_NAMES[code], (28, y + 12), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1,
                    cv2.LINE_AA)
        y += 18


def render_plan(
    result: PlanResult,
    *,
    raster: OccupancyRaster | None = None,
    points: np.ndarray | None = None,
    max_size_px: int = 1200,
    margin_px: int = 24,
    colour_by_curvature: bool = False,
    legend: bool = True,
) -> Picture:
    """Draw a plan; the longer side of the map area is ``max_size_px`` pixels (plus margins).

    ``raster`` / ``points`` (N, 2) are the raw map (drawn black over the cells). The hex cells
    are coloured by the search trace when there is one, else by the grid's states.

    Raises:
        ValueError: ``max_size_px`` is not positive.
    """
    if max_size_px <= 0:
        raise ValueError(f"max_size_px must be positive, got {max_size_px}")
    lo, hi = _bounds(result, raster, points)
    extent = np.maximum(hi - lo, 1e-6)
    scale = max_size_px / float(extent.max())
    w = int(math.ceil(extent[0] * scale)) + 2 * margin_px
    h = int(math.ceil(extent[1] * scale)) + 2 * margin_px
    img = np.full((h, w, 3), _bgr(_BACKGROUND), dtype=np.uint8)
    pic = Picture(img, scale, float(lo[0]), float(hi[1]), margin_px)
    grid = result.grid
    trace = result.search.trace if result.search is not None else None
    cells, codes = trace_classes(grid, trace) if trace is not None else grid_classes(grid)
    _fill_cells(img, pic, grid, cells, codes)
    if raster is not None:
        _draw_raster(img, pic, raster)
    if points is not None and len(points):
        _draw_points(img, pic, np.asarray(points, dtype=float).reshape(-1, 2))
    r_px = grid.layout.r_c * scale
    if trace is not None and len(trace.arrows):
        arrows = np.asarray(trace.arrows).reshape(-1, 2, 2)
        a = pic.to_pixel(grid.layout.cell_to_world(arrows[:, 0]))
        b = pic.to_pixel(grid.layout.cell_to_world(arrows[:, 1]))
        tip = a + 0.7 * (b - a)
        for p, q in zip(_shift(a), _shift(tip)):
            cv2.arrowedLine(img, tuple(p), tuple(q), _bgr(_PARENT_COLOUR), 1, cv2.LINE_AA, shift=4, tipLength=0.3)
    path = result.search.path if result.search is not None else None
    if path is not None and len(path.cells):
        centres = _shift(pic.to_pixel(grid.layout.cell_to_world(path.cells)))
        cv2.polylines(img, [centres], False, _bgr(GRID_PATH_COLOUR), max(1, int(r_px / 8)), cv2.LINE_AA, shift=4)
    sp = result.smooth
    if sp is not None and len(sp.x) >= 2:
        pts = _shift(pic.to_pixel(np.column_stack([sp.x, sp.y])))
        thickness = max(2, int(r_px / 5))
        if colour_by_curvature:
            k = 0.5 * (np.asarray(sp.kappa[:-1]) + np.asarray(sp.kappa[1:]))
            for p, q, c in zip(pts[:-1], pts[1:], curvature_colours(k, 1.0 / result.r_min)):
                cv2.line(img, tuple(p), tuple(q), _bgr(c), thickness, cv2.LINE_AA, shift=4)
        else:
            cv2.polylines(img, [pts], False, _bgr(SMOOTH_PATH_COLOUR), thickness, cv2.LINE_AA, shift=4)
    for ep, state in ((result.start, TraceState.START), (result.goal, TraceState.TARGET)):
        if ep is not None:
            _draw_endpoint(img, pic, result, ep, state)
    _draw_scale_bar(img, pic)
    if legend:
        _draw_legend(img, codes)
    return pic


def write_png(path: str | os.PathLike[str], image: np.ndarray, *, force: bool = False) -> None:
    """Encode ``image`` (H, W, 3) BGR uint8 as PNG and write it atomically.

    Raises:
        OutputExists: ``path`` exists and ``force`` is False.
        ValueError: opencv cannot encode the image.
    """
    ok, buf = cv2.imencode(".png", image)
    if not ok:
        raise ValueError("opencv could not encode the image as PNG")
    with atomic_output(path, force=force) as f:
        f.write(buf.tobytes())


def write_plan_png(path: str | os.PathLike[str], result: PlanResult, *, force: bool = False,
                   **render_options) -> Picture:
    """:func:`render_plan` then :func:`write_png`; returns the picture."""
    pic = render_plan(result, **render_options)
    write_png(path, pic.image, force=force)
    return pic

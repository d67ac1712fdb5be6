"""PNG rendering: decodes, has the expected size, and shows the plan in the documented colours."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from hexgrid import OccupancyRaster
from pipeline.errors import OutputExists
from pipeline.render import GRID_PATH_COLOUR, SMOOTH_PATH_COLOUR, render_plan, write_plan_png
from planner.results import TRACE_COLOURS, TraceState
from tests.pipeline.handmade import LAYOUT, make_failed_plan, make_plan

RASTER = OccupancyRaster(np.eye(20, dtype=np.uint8), 0.25, (1.0, 2.0, 0.0))


def _bgr(rgb):
    return np.array([rgb[2], rgb[1], rgb[0]], dtype=np.uint8)


def _at(img, pic, xy):
    c, r = np.round(pic.to_pixel(np.asarray(xy, dtype=float))[0]).astype(int)
    return img[r, c]


def test_png_decodes_with_expected_size(tmp_path):
    plan = make_plan()
    pic = write_plan_png(tmp_path / "plan.png", plan, raster=RASTER, max_size_px=600, margin_px=20)
    img = cv2.imread(str(tmp_path / "plan.png"), cv2.IMREAD_COLOR)
    assert img is not None and img.shape == pic.image.shape
    np.testing.assert_array_equal(img, pic.image)  # PNG is lossless
    # the map cells' corners and the raster's corners bound the picture
    grid = plan.grid
    corners = LAYOUT.corners(grid.cells()[grid.states.ravel() != 3]).reshape(-1, 2)
    corners = np.concatenate([corners, RASTER.corners_world()])
    ext = corners.max(axis=0) - corners.min(axis=0)
    assert max(img.shape[1], img.shape[0]) == 600 + 40
    assert img.shape[1] == math.ceil(ext[0] * 600 / ext.max()) + 40
    assert img.shape[0] == math.ceil(ext[1] * 600 / ext.max()) + 40


def test_path_and_cells_have_their_colours():
    plan = make_plan()
    pic = render_plan(plan, raster=RASTER, max_size_px=800)
    img = pic.image
    sp = plan.smooth
    far = sp.s > 1.0  # away from the start marker
    hits = [np.array_equal(_at(img, pic, (x, y)), _bgr(SMOOTH_PATH_COLOUR)) for x, y in zip(sp.x[far], sp.y[far])]
    assert all(hits)
    mid = 0.5 * (LAYOUT.cell_to_world([[5, 3]])[0] + LAYOUT.cell_to_world([[6, 3]])[0])
    assert np.array_equal(_at(img, pic, mid), _bgr(GRID_PATH_COLOUR))
    dead = LAYOUT.cell_to_world([[5, 1]])[0]
    assert np.array_equal(_at(img, pic, dead), _bgr(TRACE_COLOURS[TraceState.DEAD]))
    free = LAYOUT.cell_to_world([[6, 1]])[0]
    assert np.array_equal(_at(img, pic, free), _bgr(TRACE_COLOURS[TraceState.FREE]))
    occupied = LAYOUT.cell_to_world([[6, 0]])[0]
    assert np.array_equal(_at(img, pic, occupied), _bgr(TRACE_COLOURS[TraceState.OCCUPIED]))
    obstacle = RASTER.frame_to_world(np.array([[12.5 * 0.25, 12.5 * 0.25]]))[0]  # a diagonal cell
    assert np.array_equal(_at(img, pic, obstacle), np.zeros(3, np.uint8))


def test_curvature_colouring_and_failed_plan():
    plan = make_plan()
    pic = render_plan(plan, colour_by_curvature=True, legend=False)
    straight = (plan.smooth.s > 3.5) & (plan.smooth.s < 4.0)  # the last straight piece
    for x, y in zip(plan.smooth.x[straight], plan.smooth.y[straight]):
        b, g, r = _at(pic.image, pic, (x, y))
        assert r == 0 and g > 150  # green: |kappa| = 0
    failed = render_plan(make_failed_plan())
    assert not np.any(np.all(failed.image == _bgr(SMOOTH_PATH_COLOUR), axis=2))


def test_deterministic_and_atomic(tmp_path):
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    write_plan_png(a, make_plan())
    write_plan_png(b, make_plan())
    assert a.read_bytes() == b.read_bytes()
    with pytest.raises(OutputExists):
        write_plan_png(a, make_failed_plan())
    assert a.read_bytes() == b.read_bytes()
    with pytest.raises(ValueError):
        render_plan(make_plan(), max_size_px=0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "b.png"]

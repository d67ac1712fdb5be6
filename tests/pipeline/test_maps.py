"""map_server maps (real and synthetic), .hexmap files, .pcd/.ply clouds."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from hexgrid import CellState, HexGrid, Layout
from pipeline.errors import EmptyCloud, InputNotFound, MapFormatError, NoFreeCell, UnsupportedInput
from pipeline.mapping import load_map
from pipeline.maps import parse_map_yaml, read_cloud, read_hexmap, read_map_yaml, write_hexmap

F, O, U = CellState.FREE, CellState.OCCUPIED, CellState.UNKNOWN

# name: (width, height, resolution, origin, occupied %, free %) as listed in SOURCES.md
REAL_MAPS = {
    "willow-2010-02-18-0.10": (566, 608, 0.10, (0.0, 0.0, 0.0), 0.2, 31.7),
    "olin_mac_1st_floor_final": (903, 1706, 0.03, (-1.12, -39.4, 0.0), 1.1, 98.9),
    "olin_ac112_to_lot_a": (984, 1373, 0.03, (-8.76, -29.9, 0.0), 1.0, 99.0),
    "hybrid_astar_20220630": (1140, 1036, 0.10, (-44.8, -50.3, 0.0), 2.5, 21.5),
    "f1tenth_stata_basement": (1730, 1300, 0.0504, (25.9, 48.5, 3.14), 0.8, 13.8),
    "f1tenth_torino": (653, 712, 0.05, (-15.518384, -7.278537, 0.0), 87.6, 12.4),
    "nav2_warehouse": (1006, 1674, 0.03, (-15.1, -25.0, 0.0), 1.8, 78.3 + 6.2),
    "nav2_depot": (604, 307, 0.05, (0.0, 0.0, 0.0), 3.2, 96.8),
    "aws_small_warehouse_002": (1536, 1504, 0.02, (-10.0, -20.24, 0.0), 0.6, 25.4),
    "aws_bookstore": (384, 384, 0.05, (-10.0, -10.0, 0.0), 3.4, 42.0),
    "turtlebot3_world": (384, 384, 0.05, (-10.0, -10.0, 0.0), 0.5, 5.4),
    "hybrid_astar_parking_lot": (80, 50, 1.0, (0.0, 0.0, 0.0), 13.1, 86.9),
}


@pytest.mark.parametrize("name", sorted(REAL_MAPS))
def test_real_maps(shared_data, name):
    w, h, res, origin, occ, free = REAL_MAPS[name]
    r = read_map_yaml(shared_data / "maps" / f"{name}.yaml")
    assert r.shape == (h, w)
    assert r.resolution_m == pytest.approx(res)
    assert r.origin == pytest.approx(origin)
    assert 100 * np.mean(r.states == O) == pytest.approx(occ, abs=0.06)
    assert 100 * np.mean(r.states == F) == pytest.approx(free, abs=0.06)


def test_real_map_rows_flipped_against_raw_image(shared_data):
    """Image row 0 (top) is raster row h-1: compare with an independent read of the PGM."""
    img = cv2.imread(str(shared_data / "maps" / "willow-2010-02-18-0.10.pgm"), cv2.IMREAD_GRAYSCALE)
    r = read_map_yaml(shared_data / "maps" / "willow-2010-02-18-0.10.yaml")
    occ = (255 - img.astype(float)) / 255
    expected = np.where(occ > 0.65, O, np.where(occ < 0.196, F, U))[::-1]
    np.testing.assert_array_equal(r.states, expected)


def test_olin_free_thresh_gotcha(shared_data):
    """free_thresh 0.25 makes the grey (205) 'unknown' pixels FREE, as map_server does."""
    img = cv2.imread(str(shared_data / "maps" / "olin_mac_1st_floor_final.pgm"), cv2.IMREAD_GRAYSCALE)[::-1]
    r = read_map_yaml(shared_data / "maps" / "olin_mac_1st_floor_final.yaml")
    assert np.all(r.states[img == 205] == F)
    assert not np.any(r.states == U)


def test_stata_rotated_origin(shared_data):
    """Origin yaw 3.14: the raster extends towards -x, -y from (25.9, 48.5)."""
    r = read_map_yaml(shared_data / "maps" / "f1tenth_stata_basement.yaml")
    corners = r.corners_world()
    assert corners[0] == pytest.approx([25.9, 48.5])
    w, h = 1730 * 0.0504, 1300 * 0.0504
    c, s = math.cos(3.14), math.sin(3.14)
    assert corners[2] == pytest.approx([25.9 + c * w - s * h, 48.5 + s * w + c * h])
    # a half turn: the map covers x in ~[25.9 - 87.2, 25.9], y in ~[48.5 - 65.5, 48.5] (+-0.15 m of tilt)
    assert corners.min(axis=0) == pytest.approx([25.9 - w, 48.5 - h], abs=0.15)
    assert corners.max(axis=0) == pytest.approx([25.9, 48.5], abs=0.15)


def test_parking_lot_is_rgb(shared_data):
    img = cv2.imread(str(shared_data / "maps" / "hybrid_astar_parking_lot.png"), cv2.IMREAD_UNCHANGED)
    assert img.ndim == 3 and img.shape[2] == 3  # the quirk: an RGB image
    r = read_map_yaml(shared_data / "maps" / "hybrid_astar_parking_lot.yaml")
    assert set(np.unique(r.states)) <= {F, O}


# ------------------------------------------------------------------ synthetic maps


def write_map(tmp: Path, pixels: np.ndarray, ext: str = ".pgm", **yaml) -> Path:
    img_path = tmp / f"m{ext}"
    if ext == ".pgm" and pixels.ndim == 2 and pixels.dtype == np.uint8:
        h, w = pixels.shape
        img_path.write_bytes(f"P5\n# comment\n{w} {h}\n255\n".encode() + pixels.tobytes())
    else:
        assert cv2.imwrite(str(img_path), pixels)
    fields = {"image": img_path.name, "resolution": 0.5, "origin": "[1.0, 2.0, 0.0]", "negate": 0,
              "occupied_thresh": 0.65, "free_thresh": 0.196} | yaml
    y = tmp / "m.yaml"
    y.write_text("".join(f"{k}: {v}\n" for k, v in fields.items() if v is not None))
    return y


def test_trinary_thresholds_are_strict(tmp_path):
    # occ = (255 - v)/255: v=89 -> 0.6510 > 0.65 occupied; v=90 -> 0.647 unknown;
    # free_thresh 0.196: v=205 -> 0.19608 (not < 0.196) unknown, v=206 -> 0.192 free
    px = np.array([[89, 90, 205, 206]], dtype=np.uint8)
    r = read_map_yaml(write_map(tmp_path, px))
    np.testing.assert_array_equal(r.states, [[O, U, U, F]])


def test_flip_and_negate(tmp_path):
    px = np.array([[0, 0], [255, 255]], dtype=np.uint8)  # top row black
    r = read_map_yaml(write_map(tmp_path, px))
    np.testing.assert_array_equal(r.states, [[F, F], [O, O]])  # raster row 0 = image bottom
    r = read_map_yaml(write_map(tmp_path, px, negate=1))
    np.testing.assert_array_equal(r.states, [[O, O], [F, F]])


def test_rgb_is_averaged(tmp_path):
    # mean of (0, 0, 255) = 85 -> occ 0.667 occupied; mean of (255, 255, 0) = 170 -> occ 0.333 unknown
    px = np.zeros((1, 2, 3), dtype=np.uint8)
    px[0, 0] = (255, 0, 0)
    px[0, 1] = (0, 255, 255)
    r = read_map_yaml(write_map(tmp_path, px, ".png"))
    np.testing.assert_array_equal(r.states, [[O, U]])


def test_alpha_trinary_averages_opacity_scale_makes_unknown(tmp_path):
    # BGRA white, half transparent: trinary mean (255*3 + 0)/4 = 191 -> occ 0.25 unknown;
    # opaque white free. scale: any non-opaque pixel unknown.
    px = np.array([[[255, 255, 255, 0], [255, 255, 255, 255], [0, 0, 0, 255]]], dtype=np.uint8)
    r = read_map_yaml(write_map(tmp_path, px, ".png"))
    np.testing.assert_array_equal(r.states, [[U, F, O]])
    px[0, 0, 3] = 254
    r = read_map_yaml(write_map(tmp_path, px, ".png", mode="scale"))
    np.testing.assert_array_equal(r.states, [[U, F, O]])


def test_raw_mode(tmp_path):
    # raw: the pixel value is the occupancy percentage; 101..255 unknown
    px = np.array([[0, 25, 26, 64, 65, 100, 101, 255]], dtype=np.uint8)
    r = read_map_yaml(write_map(tmp_path, px, mode="raw", free_thresh=0.25))
    np.testing.assert_array_equal(r.states, [[F, F, U, U, O, O, U, U]])


def test_pgm_maxval_and_16bit(tmp_path):
    (tmp_path / "a.pgm").write_bytes(b"P5 2 1 100\n" + bytes([0, 100]))  # maxval 100: 100 is white
    (tmp_path / "m.yaml").write_text("image: a.pgm\nresolution: 1\norigin: [0, 0, 0]\nnegate: 0\n"
                                     "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    np.testing.assert_array_equal(read_map_yaml(tmp_path / "m.yaml").states, [[O, F]])
    px = np.array([[0, 65535, 32768]], dtype=np.uint16)
    np.testing.assert_array_equal(read_map_yaml(write_map(tmp_path, px, ".png")).states, [[O, F, U]])


def test_yaml_subset_parser():
    d = parse_map_yaml("# head\nimage: 'my map.pgm'  # trailing\nresolution: 0.05\norigin: [ -1, 2.5, 3.14 ]\n"
                       "mode: trinary\r\nnegate: false\n")
    assert d == {"image": "my map.pgm", "resolution": 0.05, "origin": [-1, 2.5, 3.14], "mode": "trinary",
                 "negate": False}


@pytest.mark.parametrize(
    "yaml_text,match",
    [
        ("resolution: 0.1\norigin: [0, 0, 0]\n", "missing key 'image'"),
        ("image: m.pgm\norigin: [0, 0, 0]\n", "missing key 'resolution'"),
        ("image: m.pgm\nresolution: -1\norigin: [0, 0, 0]\n", "resolution must be positive"),
        ("image: m.pgm\nresolution: 0.1\norigin: [0, 0]\n", r"origin must be \[x, y, yaw\]"),
        ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nmode: fancy\n", "mode must be one of"),
        ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nfree_thresh: 0.9\n", "free_thresh"),
        ("image: m.pgm\nresolution: 0.1\n  nested: 1\n", "line 3: expected 'key: value'"),
        ("image: m.pgm\nimage: n.pgm\n", "line 2: duplicate key 'image'"),
        ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0\n", "unterminated list"),
    ],
)
def test_bad_yaml(tmp_path, yaml_text, match):
    (tmp_path / "m.pgm").write_bytes(b"P5 1 1 255\n\xff")
    (tmp_path / "m.yaml").write_text(yaml_text)
    with pytest.raises(MapFormatError, match=match):
        read_map_yaml(tmp_path / "m.yaml")


def test_missing_and_broken_images(tmp_path):
    y = write_map(tmp_path, np.zeros((2, 2), np.uint8))
    (tmp_path / "m.pgm").write_bytes(b"P5\n2 2\n255\n\x00\x00")  # 2 of 4 pixel bytes
    with pytest.raises(MapFormatError, match="truncated image: 2 of 4"):
        read_map_yaml(y)
    (tmp_path / "m.pgm").write_bytes(b"GIF89a")
    with pytest.raises(MapFormatError, match="not a PGM/PPM"):
        read_map_yaml(y)
    (tmp_path / "m.pgm").unlink()
    with pytest.raises(InputNotFound, match="map image not found"):
        read_map_yaml(y)
    png = write_map(tmp_path, np.zeros((2, 2, 3), np.uint8), ".png")
    (tmp_path / "m.png").write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    with pytest.raises(MapFormatError, match="OpenCV cannot decode"):
        read_map_yaml(png)
    with pytest.raises(InputNotFound):
        read_map_yaml(tmp_path / "nope.yaml")


def test_map_with_no_free_cell(tmp_path):
    y = write_map(tmp_path, np.full((3, 4), 205, np.uint8))  # all unknown
    with pytest.raises(NoFreeCell, match=r"\(4x3 cells\) has no free cell"):
        load_map(y)


def test_load_map_raster_bounds(tmp_path):
    md = load_map(write_map(tmp_path, np.full((3, 4), 255, np.uint8)))
    assert md.raster is not None and md.points is None and md.frame_id == "map"
    assert md.bounds == pytest.approx((1.0, 2.0, 3.0, 3.5))


# ------------------------------------------------------------------ .hexmap


def test_hexmap_round_trip_atomic(tmp_path):
    states = np.array([[0, 1, 2], [0, 0, 1]], dtype=np.uint8)
    g = HexGrid(Layout(0.5), 0, 0, states)
    p = tmp_path / "g.hexmap"
    write_hexmap(p, g)
    assert [x.name for x in tmp_path.iterdir()] == ["g.hexmap"]  # no temp file left behind
    back = read_hexmap(p)
    np.testing.assert_array_equal(back.states, states)
    md = load_map(p)
    assert md.grid is not None and md.raster is None


def test_hexmap_errors(tmp_path):
    p = tmp_path / "bad.hexmap"
    p.write_text("type hex-axial\nr_c 1\nheight 1\nwidth 2\nmap\n.x\n")
    with pytest.raises(MapFormatError, match="line 6"):
        read_hexmap(p)
    p.write_text("type hex-axial\nr_c 1\nheight 1\nwidth 2\nmap\n@@\n")
    with pytest.raises(NoFreeCell):
        load_map(p)


# ------------------------------------------------------------------ clouds


@pytest.mark.parametrize(
    "name,count",
    [("cloudini_lidar.pcd", 115385), ("ndt_omp_251370668.pcd", 69088), ("ndt_omp_251371071.pcd", 69792),
     ("small_gicp_source.ply", 69792), ("pcl_room_scan1.pcd", 112586), ("pcl_room_scan2.pcd", 112624)],
)
def test_real_clouds_read(shared_data, name, count):
    p = read_cloud(shared_data / "clouds" / name)
    assert p.shape == (count, 3) and p.dtype == np.float64 and np.isfinite(p).all()


def test_ply_equals_pcd_copy(shared_data):
    a = read_cloud(shared_data / "clouds" / "ndt_omp_251371071.pcd")
    b = read_cloud(shared_data / "clouds" / "small_gicp_source.ply")
    np.testing.assert_allclose(np.sort(a, axis=0), np.sort(b, axis=0), atol=1e-4)


def _pcd(path: Path, pts: np.ndarray) -> Path:
    body = "\n".join(" ".join(str(v) for v in p) for p in pts)
    path.write_text(f"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {len(pts)}\nHEIGHT 1\n"
                    f"VIEWPOINT 0 0 0 1 0 0 0\nPOINTS {len(pts)}\nDATA ascii\n{body}\n")
    return path


def test_cloud_errors(tmp_path, capfd):
    with pytest.raises(EmptyCloud, match="all 3 points are NaN/inf"):
        read_cloud(_pcd(tmp_path / "nan.pcd", np.full((3, 3), np.nan)))
    (tmp_path / "junk.pcd").write_bytes(b"this is not a point cloud")
    with pytest.raises(EmptyCloud, match="empty file or unreadable"):
        read_cloud(tmp_path / "junk.pcd")
    assert capfd.readouterr().out == ""  # open3d's warnings are silenced
    (tmp_path / "x.las").write_bytes(b"LASF")
    with pytest.raises(UnsupportedInput, match=r"\.pcd or \.ply"):
        read_cloud(tmp_path / "x.las")
    with pytest.raises(InputNotFound):
        read_cloud(tmp_path / "none.pcd")
    p = read_cloud(_pcd(tmp_path / "some.pcd", np.array([[1, 2, 3], [np.nan, 0, 0]])))
    np.testing.assert_array_equal(p, [[1, 2, 3]])

"""Map and point-cloud files: ROS map_server maps, .hexmap grids, .pcd/.ply clouds.

**map_server maps** (``.yaml`` + image) are interpreted exactly as ROS 2's ``nav2_map_server``
(``map_io.cpp``) does:

- yaml keys ``image`` (relative to the yaml's folder), ``resolution``, ``origin: [x, y, yaw]``,
  ``negate`` (0/1 or bool, default 0), ``occupied_thresh`` and ``free_thresh`` (map_server
  requires them; absent, we use the ROS tutorial values 0.65 and 0.196), ``mode`` (``trinary`` default, ``scale``, ``raw``);
- per pixel, ``shade`` = mean of the R, G, B channel values / max value (a grey image counts as
  R = G = B; in **trinary** mode an alpha channel's *opacity* is averaged in as a fourth channel,
  as nav2 does "to preserve existing behaviour"); ``occ = shade`` if negate else ``1 - shade``;
- **trinary / scale**: OCCUPIED if ``occ > occupied_thresh``, FREE if ``occ < free_thresh``
  (both strict), else UNKNOWN. **scale** additionally makes any not fully opaque pixel UNKNOWN;
  its intermediate probabilities (1..99 in map_server's output) have no place in the three-code
  raster and become UNKNOWN (the same cells trinary calls unknown);
- **raw**: ``value = round(shade * 255)`` (negate ignored, as nav2); values 0..100 are occupancy
  percentages classified like OccupancyGrid data (:func:`classify_occupancy`, thresholds
  ``occupied_thresh``/``free_thresh`` x 100), anything else UNKNOWN;
- image row 0 is the top of the map (largest y): rows are flipped so raster row 0 is the bottom,
  as in OccupancyGrid, and the raster origin is the yaml origin (x, y, yaw) unchanged.

The well-known consequence (olin_*, nav2_depot: ``free_thresh: 0.25``): grey 205 pixels have
``occ = 50/255 = 0.196 < 0.25`` and so are FREE, exactly as map_server publishes them.

YAML: map yamls are flat ``key: value`` files; PyYAML is not a dependency of hexpath, so a small
safe parser for that subset (scalars, quoted strings, ``[a, b, c]`` flow lists, ``#`` comments) is
used. Anything else in the file is a MapFormatError naming the line.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import numpy as np

from hexgrid import CellState, HexGrid, HexmapParseError, OccupancyRaster, format_hexmap, parse_hexmap

from .errors import EmptyCloud, InputNotFound, MapFormatError, UnsupportedInput

CLOUD_SUFFIXES = (".pcd", ".ply")
_MODES = ("trinary", "scale", "raw")


# --------------------------------------------------------------------------- yaml subset


def _yaml_scalar(text: str, path: Path, lineno: int) -> object:
    t = text.strip()
    if len(t) >= 2 and t[0] == t[-1] and t[0] in "'\"":
        return t[1:-1]
    low = t.lower()
    if low in ("true", "yes", "on"):
        return True
    if low in ("false", "no", "off"):
        return False
    if low in ("", "~", "null"):
        return None
    try:
        return int(t)
    except ValueError:
        pass
    try:
        return float(t)
    except ValueError:
        pass
    if any(c in t for c in "{}[]&*!|>"):
        raise MapFormatError(path, f"line {lineno}: unsupported YAML value {t!r}")
    return t


def _strip_comment(line: str) -> str:
    """Drop a ``#`` comment (at line start or after whitespace), ignoring ``#`` inside quotes."""
    quote = None
    for i, c in enumerate(line):
        if quote:
            if c == quote:
                quote = None
        elif c in "'\"":
            quote = c
        elif c == "#" and (i == 0 or line[i - 1].isspace()):
            return line[:i]
    return line


def parse_map_yaml(text: str, path: str | Path = "<yaml>") -> dict[str, object]:
    """Parse the flat YAML subset of map_server yamls into a dict; raises MapFormatError."""
    path = Path(path)
    out: dict[str, object] = {}
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = _strip_comment(raw).rstrip()
        if not line.strip():
            continue
        if line[0].isspace() or ":" not in line:
            raise MapFormatError(path, f"line {lineno}: expected 'key: value', got {raw.strip()!r}")
        key, _, value = line.partition(":")
        key = key.strip()
        value = value.strip()
        if key in out:
            raise MapFormatError(path, f"line {lineno}: duplicate key {key!r}")
        if value.startswith("["):
            if not value.endswith("]"):
                raise MapFormatError(path, f"line {lineno}: unterminated list for {key!r}")
            inner = value[1:-1].strip()
            out[key] = [_yaml_scalar(v, path, lineno) for v in inner.split(",")] if inner else []
        else:
            out[key] = _yaml_scalar(value, path, lineno)
    return out


# --------------------------------------------------------------------------- images


def _read_pnm(path: Path) -> tuple[np.ndarray, int]:
    """PGM/PPM (P2, P3, P5, P6) -> (rows, cols[, 3]) array and maxval (honoured, unlike OpenCV)."""
    data = path.read_bytes()
    magic = data[:2]
    if magic not in (b"P2", b"P3", b"P5", b"P6"):
        raise MapFormatError(path, f"not a PGM/PPM image (magic {magic!r})")
    tokens: list[int] = []
    pos = 2
    n = len(data)
    while len(tokens) < 3:
        while pos < n and data[pos : pos + 1].isspace():
            pos += 1
        if pos < n and data[pos : pos + 1] == b"#":
            while pos < n and data[pos : pos + 1] not in (b"\n", b"\r"):
                pos += 1
            continue
        start = pos
        while pos < n and not data[pos : pos + 1].isspace() and data[pos : pos + 1] != b"#":
            pos += 1
        if start == pos:
            raise MapFormatError(path, "truncated PGM/PPM header")
        try:
            tokens.append(int(data[start:pos]))
        except ValueError:
            raise MapFormatError(path, f"bad PGM/PPM header field {data[start:pos]!r}") from None
    width, height, maxval = tokens
    if width < 1 or height < 1 or not (0 < maxval < 65536):
        raise MapFormatError(path, f"bad PGM/PPM header: {width}x{height}, maxval {maxval}")
    channels = 3 if magic in (b"P3", b"P6") else 1
    count = width * height * channels
    if magic in (b"P5", b"P6"):
        pos += 1  # exactly one whitespace byte separates the header from the raster
        dtype = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
        need = count * dtype.itemsize
        if len(data) - pos < need:
            raise MapFormatError(path, f"truncated image: {len(data) - pos} of {need} pixel bytes")
        pixels = np.frombuffer(data, dtype=dtype, count=count, offset=pos).astype(np.uint16)
    else:
        try:
            pixels = np.array(data[pos:].split()[:count], dtype=np.uint16)
        except ValueError:
            raise MapFormatError(path, "bad ASCII pixel value") from None
        if pixels.size < count:
            raise MapFormatError(path, f"truncated image: {pixels.size} of {count} pixels")
    shape = (height, width, 3) if channels == 3 else (height, width)
    return pixels.reshape(shape), maxval


def read_image(path: str | Path) -> tuple[np.ndarray, int, bool]:
    """An image as (rows, cols, C) array with C in (1, 3, 4), its max value, and whether the last
    channel is alpha. PGM/PPM are read here; other formats (PNG, ...) with OpenCV."""
    path = Path(path)
    if not path.is_file():
        raise InputNotFound(path, "map image")
    if path.suffix.lower() in (".pgm", ".ppm", ".pnm"):
        img, maxval = _read_pnm(path)
    else:
        import cv2

        try:
            img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        except cv2.error as exc:  # e.g. a header declaring more than CV_IO_MAX_IMAGE_PIXELS (2**30)
            raise MapFormatError(path, f"OpenCV refuses the image: {str(exc).strip().splitlines()[-1]}") from None
        if img is None:
            raise MapFormatError(path, "OpenCV cannot decode the image (corrupt or unsupported format)")
        maxval = 65535 if img.dtype == np.uint16 else 255
        if img.dtype not in (np.uint8, np.uint16):
            raise MapFormatError(path, f"unsupported pixel type {img.dtype}")
    if img.ndim == 2:
        img = img[:, :, None]
    has_alpha = img.shape[2] in (2, 4)
    if img.shape[2] == 2:  # grey + alpha -> as R = G = B = grey, alpha (what GraphicsMagick reports)
        img = np.concatenate([img[:, :, :1]] * 3 + [img[:, :, 1:]], axis=2)
    return img, maxval, has_alpha


def classify_image(
    img: np.ndarray,
    maxval: int,
    has_alpha: bool,
    *,
    mode: str = "trinary",
    negate: bool = False,
    occupied_thresh: float = 0.65,
    free_thresh: float = 0.196,
) -> np.ndarray:
    """map_server's per-pixel rule (see module doc) -> CellState codes, same (rows, cols) layout
    as the image (row 0 = top). ``img`` is (rows, cols, C), C in (1, 3, 4)."""
    img = np.asarray(img)
    colour = (img[:, :, :3] if has_alpha else img).astype(np.float64)
    # A one-channel image stands for R = G = B, so its mean over the colour channels is itself.
    colour_mean = colour.mean(axis=2)
    if mode == "trinary" and has_alpha:
        shade = (3.0 * colour_mean + img[:, :, -1].astype(np.float64)) / 4.0 / maxval
    else:
        shade = colour_mean / maxval
    out = np.full(shade.shape, CellState.UNKNOWN, dtype=np.uint8)
    if mode == "raw":
        return classify_occupancy(np.rint(shade * 255.0), occupied_thresh * 100.0, free_thresh * 100.0)
    occ = shade if negate else 1.0 - shade
    out[occ > occupied_thresh] = CellState.OCCUPIED
    out[occ < free_thresh] = CellState.FREE
    if mode == "scale" and has_alpha:
        out[img[:, :, -1] != maxval] = CellState.UNKNOWN
    return out


def classify_occupancy(values: np.ndarray, occupied_pct: float = 65.0, free_pct: float = 25.0) -> np.ndarray:
    """OccupancyGrid values (-1 unknown, 0..100 percent) -> CellState codes.

    OCCUPIED if ``value >= occupied_pct``, FREE if ``0 <= value <= free_pct``, otherwise (negative,
    above 100, or between the thresholds) UNKNOWN. The defaults are nav2 map_saver's trinary
    thresholds (65 / 25): a map saved by map_saver and loaded back by map_server keeps its codes.
    int8 input (OccupancyGrid data) goes through a 256-entry lookup table (OpenCV's LUT, 5x faster
    than numpy fancy indexing here): one pass, no masks.
    """
    v = np.asarray(values)
    if v.dtype == np.int8 and v.size:
        import cv2

        # entry u of the table is the code of the int8 whose bit pattern is u
        lut = classify_occupancy(np.arange(256, dtype=np.uint8).view(np.int8).astype(np.int16), occupied_pct, free_pct)
        flat = np.ascontiguousarray(v).view(np.uint8).reshape(-1, 1)
        return cv2.LUT(flat, lut).reshape(v.shape)
    out = np.full(v.shape, CellState.UNKNOWN, dtype=np.uint8)
    valid = (v >= 0) & (v <= 100)
    out[valid & (v >= occupied_pct)] = CellState.OCCUPIED
    out[valid & (v <= free_pct)] = CellState.FREE
    return out


def _number(meta: dict[str, object], key: str, path: Path, default: float | None = None) -> float:
    if key not in meta or meta[key] is None:
        if default is None:
            raise MapFormatError(path, f"missing key {key!r}")
        return default
    v = meta[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise MapFormatError(path, f"{key} must be a finite number, got {v!r}")
    return float(v)


def _read_text(path: Path, kind: str) -> str:
    """A map file's UTF-8 text; InputNotFound when absent, MapFormatError when unreadable."""
    if not path.is_file():
        raise InputNotFound(path, kind)
    try:
        return path.read_text(encoding="utf-8")
    except (UnicodeDecodeError, OSError) as exc:
        raise MapFormatError(path, f"cannot read {kind}: {exc}") from exc


def read_map_yaml(path: str | Path) -> OccupancyRaster:
    """A map_server map (``.yaml`` naming an image) as an OccupancyRaster, exactly as map_server
    publishes it (see the module doc). Raises InputNotFound, MapFormatError."""
    path = Path(path)
    text = _read_text(path, "map yaml")
    meta = parse_map_yaml(text, path)
    image = meta.get("image")
    if not isinstance(image, str) or not image:
        raise MapFormatError(path, "missing key 'image'")
    resolution = _number(meta, "resolution", path)
    if resolution <= 0:
        raise MapFormatError(path, f"resolution must be positive, got {resolution}")
    origin = meta.get("origin")
    if not isinstance(origin, list) or len(origin) != 3:
        raise MapFormatError(path, f"origin must be [x, y, yaw], got {origin!r}")
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in origin):
        raise MapFormatError(path, f"origin values must be finite numbers, got {origin!r}")
    mode = meta.get("mode", "trinary") or "trinary"
    if mode not in _MODES:
        raise MapFormatError(path, f"mode must be one of {', '.join(_MODES)}, got {mode!r}")
    negate = meta.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise MapFormatError(path, f"negate must be 0 or 1, got {negate!r}")
    occ_th = _number(meta, "occupied_thresh", path, 0.65)
    free_th = _number(meta, "free_thresh", path, 0.196)
    if not (0.0 <= free_th <= occ_th <= 1.0):
        raise MapFormatError(path, f"need 0 <= free_thresh ({free_th}) <= occupied_thresh ({occ_th}) <= 1")
    image_path = Path(image) if Path(image).is_absolute() else path.parent / image
    img, maxval, has_alpha = read_image(image_path)
    states = classify_image(
        img, maxval, has_alpha, mode=str(mode), negate=bool(negate), occupied_thresh=occ_th, free_thresh=free_th
    )
    # Image row 0 is the top (max y); OccupancyGrid row 0 is the bottom.
    return OccupancyRaster(states[::-1], resolution, (float(origin[0]), float(origin[1]), float(origin[2])))


# --------------------------------------------------------------------------- .hexmap


def read_hexmap(path: str | Path) -> HexGrid:
    """A .hexmap file as a HexGrid; raises InputNotFound or MapFormatError (with the line)."""
    path = Path(path)
    text = _read_text(path, "hexmap")
    try:
        return parse_hexmap(text)
    except HexmapParseError as exc:
        raise MapFormatError(path, str(exc)) from exc


def write_hexmap(path: str | Path, grid: HexGrid) -> None:
    """Write ``grid`` as .hexmap atomically (temporary file in the same folder, then rename)."""
    path = Path(path)
    text = format_hexmap(grid)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


# --------------------------------------------------------------------------- point clouds


def read_cloud(path: str | Path) -> np.ndarray:
    """A .pcd or .ply point cloud as (N, 3) float64 metres, non-finite points dropped (open3d).

    Raises InputNotFound, UnsupportedInput (other suffixes), EmptyCloud (no finite point: an empty
    file, or one open3d cannot parse — open3d reports both as an empty cloud).
    """
    path = Path(path)
    if not path.is_file():
        raise InputNotFound(path, "point cloud")
    if path.suffix.lower() not in CLOUD_SUFFIXES:
        raise UnsupportedInput(path, f"point clouds must be {' or '.join(CLOUD_SUFFIXES)}")
    import open3d as o3d

    # open3d prints parse warnings to stdout; library code must stay silent.
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        cloud = o3d.io.read_point_cloud(str(path), remove_nan_points=False, remove_infinite_points=False)
    pts = np.asarray(cloud.points, dtype=np.float64)
    total = len(pts)
    pts = pts[np.isfinite(pts).all(axis=1)]
    if len(pts) == 0:
        detail = "no points (empty file or unreadable by open3d)" if total == 0 else f"all {total} points are NaN/inf"
        raise EmptyCloud(str(path), detail)
    return pts

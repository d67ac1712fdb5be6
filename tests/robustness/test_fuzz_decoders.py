"""Fuzzing the map_server loader and the PointCloud2 / OccupancyGrid decoders: random sizes, steps,
fields, byte orders and data lengths give a decoded value or the pipeline's specific error,
never another exception and never an allocation sized by an unchecked declared length."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

pytest.importorskip("pipeline.messages", reason="ingestion (pipeline.messages, pipeline.maps) not merged yet")

from pipeline.errors import MessageFormatError  # noqa: E402
from pipeline.messages import decode_occupancygrid, decode_pointcloud2  # noqa: E402
from tools.fuzzing import (  # noqa: E402
    map_yaml_inputs,
    occupancygrid_messages,
    pointcloud2_messages,
    run_one,
)

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


@FUZZ
@given(pointcloud2_messages())
def test_pointcloud2_decoder_raises_only_message_format_error(msg) -> None:
    run_one("pointcloud2", msg)


@FUZZ
@given(occupancygrid_messages())
def test_occupancygrid_decoder_raises_only_message_format_error(msg) -> None:
    run_one("occupancygrid", msg)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(map_yaml_inputs())
def test_map_yaml_loader_raises_only_pipeline_errors(item) -> None:
    run_one("map_yaml", item)


def _cloud(height: int, width: int, point_step: int, row_step: int, nbytes: int) -> SimpleNamespace:
    fields = [SimpleNamespace(name=n, offset=4 * i, datatype=7, count=1) for i, n in enumerate("xyz")]
    return SimpleNamespace(height=height, width=width, fields=fields, is_bigendian=False, point_step=point_step,
                           row_step=row_step, data=np.zeros(nbytes, np.uint8), is_dense=True)


@pytest.mark.parametrize(
    "cloud, words",
    [
        (_cloud(1, 2**31, 12, 12 * 2**31, 24), "data has 24 bytes"),  # huge declared size, tiny buffer
        (_cloud(2**32 - 1, 1, 12, 12, 0), "data has 0 bytes"),
        (_cloud(1, 4, 12, 40, 40), "row_step 40 < width 4 x point_step 12"),
        (_cloud(1, 2, 8, 16, 16), "exceeds point_step 8"),
        (_cloud(1, 2, 0, 0, 0), "point_step must be positive"),
        (_cloud(0, 8, 2**31, 2**34 + 8, 0), "point_step 2147483648 exceeds"),  # empty, but the dtype would fail
    ],
)
def test_inconsistent_pointcloud2_is_a_one_line_message_format_error(cloud, words: str) -> None:
    with pytest.raises(MessageFormatError) as info:
        decode_pointcloud2(cloud)
    assert words in str(info.value) and "\n" not in str(info.value)


def _grid(width: int, height: int, n: int, resolution: float = 0.05) -> SimpleNamespace:
    pose = SimpleNamespace(position=SimpleNamespace(x=0.0, y=0.0, z=0.0),
                           orientation=SimpleNamespace(x=0.0, y=0.0, z=0.0, w=1.0))
    info = SimpleNamespace(width=width, height=height, resolution=resolution, origin=pose)
    return SimpleNamespace(info=info, data=np.zeros(n, np.int8))


@pytest.mark.parametrize(
    "grid, words",
    [
        (_grid(4, 3, 11), "data has 11 cells, expected 4x3 = 12"),
        (_grid(2**31, 2**31, 16), "expected 2147483648x2147483648"),
        (_grid(0, 3, 0), "empty grid"),
        (_grid(2, 2, 4, float("nan")), "resolution must be positive"),
    ],
)
def test_inconsistent_occupancygrid_is_a_one_line_message_format_error(grid, words: str) -> None:
    with pytest.raises(MessageFormatError) as info:
        decode_occupancygrid(grid)
    assert words in str(info.value) and "\n" not in str(info.value)


def test_png_declaring_more_pixels_than_opencv_accepts_is_a_map_format_error(tmp_path) -> None:
    import struct
    import zlib

    from pipeline.errors import MapFormatError
    from pipeline.maps import read_map_yaml

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    header = struct.pack(">IIBBBBB", 40000, 40000, 8, 0, 0, 0, 0)  # 1.6e9 pixels, 100 bytes of data
    (tmp_path / "huge.png").write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header)
                                        + chunk(b"IDAT", zlib.compress(b"\0" * 100)) + chunk(b"IEND", b""))
    (tmp_path / "huge.yaml").write_text("image: huge.png\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\n")
    with pytest.raises(MapFormatError, match="OpenCV refuses the image") as info:
        read_map_yaml(tmp_path / "huge.yaml")
    assert "\n" not in str(info.value)

"""rerun recording: read the .rrd back (rerun.chunk.RrdReader) and check entities, counts, colours."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

rr_chunk = pytest.importorskip("rerun.chunk")

from hexgrid import CellState, OccupancyRaster  # noqa: E402
from pipeline.errors import OutputExists  # noqa: E402
from pipeline.rerun_output import NullRerunOutput, RerunOutput, open_rerun_output  # noqa: E402
from planner.results import TRACE_COLOURS, TraceState  # noqa: E402
from tests.pipeline.handmade import CELLS, make_failed_plan, make_plan  # noqa: E402

T0 = 1_700_000_000_000_000_000
RASTER = OccupancyRaster(np.eye(20, dtype=np.uint8), 0.25, (1.0, 2.0, 0.0))
ENTITIES = {
    "/world/map", "/world/hex/occupancy", "/world/hex/inflated", "/world/plan/search",
    "/world/plan/search/parents", "/world/plan/grid_path", "/world/plan/smooth_path",
    "/world/plan/start", "/world/plan/goal", "/plots/curvature",
}


def _chunks(path: Path) -> dict[str, list]:
    """Entity path -> list of pyarrow record batches of its chunks (recording store only)."""
    out: dict[str, list] = {}
    for c in rr_chunk.RrdReader(str(path)).stream():
        out.setdefault(c.entity_path, []).append(c)
    return out


def _column(chunks, name: str) -> list:
    vals = []
    for c in chunks:
        rb = c.to_record_batch()
        if name in rb.schema.names:
            vals += rb.column(name).to_pylist()
    return vals


def _rgb(packed: int) -> tuple[int, int, int]:
    return (packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255


def _one_plan(path: Path, plan=None) -> Path:
    plan = plan or make_plan()
    with RerunOutput(path, recording_id="test") as out:
        out.add_plan(plan, raster=RASTER, occupancy=plan.grid)
    return path


def test_entities_counts_and_static(tmp_path):
    plan = make_plan()
    chunks = _chunks(_one_plan(tmp_path / "plan.rrd", plan))
    assert ENTITIES <= set(chunks)
    for e in ENTITIES - {"/plots/curvature"}:
        assert all(c.is_static for c in chunks[e]), e
    n_map_cells = int((plan.grid.states != CellState.OUTSIDE).sum())
    for e in ("/world/hex/inflated", "/world/hex/occupancy"):
        (strips,) = _column(chunks[e], "LineStrips2D:strips")
        assert len(strips) == n_map_cells and all(len(s) == 7 and s[0] == s[-1] for s in strips)
        (pos,) = _column(chunks[e], "Points2D:positions")
        assert len(pos) == n_map_cells
    (map_pts,) = _column(chunks["/world/map"], "Points2D:positions")
    assert len(map_pts) == 20  # occupied raster cells (the diagonal)
    cs = plan.search.trace.cell_states
    touched = int(((cs != TraceState.FREE) & (cs != TraceState.OCCUPIED)).sum())
    (search_pos,) = _column(chunks["/world/plan/search"], "Points2D:positions")
    assert len(search_pos) == touched
    (parents,) = _column(chunks["/world/plan/search/parents"], "Arrows2D:origins")
    assert len(parents) == len(plan.search.trace.arrows)
    ((grid_path,),) = _column(chunks["/world/plan/grid_path"], "LineStrips2D:strips")
    np.testing.assert_allclose(grid_path, plan.grid.layout.cell_to_world(CELLS), rtol=1e-6)
    (smooth,) = _column(chunks["/world/plan/smooth_path"], "LineStrips2D:strips")
    assert len(smooth) == len(plan.smooth.s) - 1
    assert _column(chunks["/world/plan/start"], "Arrows2D:origins")
    assert _column(chunks["/world/plan/goal"], "Points2D:positions")  # no yaw, no direction: a dot
    kappa = [v[0] for v in _column(chunks["/plots/curvature"], "Scalars:scalars")]
    np.testing.assert_allclose(kappa, plan.smooth.kappa)
    assert all(c.timeline_names == ["s"] for c in chunks["/plots/curvature"])


def test_table_one_colours_and_curvature_colouring(tmp_path):
    plan = make_plan()
    chunks = _chunks(_one_plan(tmp_path / "plan.rrd", plan))
    (ids,) = _column(chunks["/world/plan/search"], "Points2D:class_ids")
    (cols,) = _column(chunks["/world/plan/search"], "Points2D:colors")
    for cid, col in zip(ids, cols):
        assert _rgb(col) == tuple(int(v) for v in TRACE_COLOURS[cid])
    assert {TraceState.OPEN, TraceState.CLOSED, TraceState.DEAD, TraceState.START, TraceState.TARGET} == set(ids)
    (seg_cols,) = _column(chunks["/world/plan/smooth_path"], "LineStrips2D:colors")
    k = np.abs(0.5 * (plan.smooth.kappa[:-1] + plan.smooth.kappa[1:]))
    reds = np.array([_rgb(c)[0] for c in seg_cols])
    assert reds[k == 0].max() == 0 and reds[k > 0].min() > 0  # straight green, curved redder


def test_replay_on_log_time_timeline(tmp_path):
    path = tmp_path / "replay.rrd"
    plans = [make_plan(), make_failed_plan(), make_plan()]
    with RerunOutput(path, recording_id="replay") as out:
        for i, p in enumerate(plans):
            out.add_plan(p, T0 + i * 10**9, raster=RASTER)
    chunks = _chunks(path)
    inflated = chunks["/world/hex/inflated"]
    assert not any(c.is_static for c in inflated)
    assert sum(c.num_rows for c in inflated) == 3
    assert all("log_time" in c.timeline_names for c in inflated)
    curv = chunks["/plots/curvature"]
    assert sum(c.num_rows for c in curv) == 2 * len(plans[0].smooth.s)  # the failed plan has none
    assert all(set(c.timeline_names) == {"s", "log_time"} for c in curv)
    smooth_rows = sum(c.num_rows for c in chunks["/world/plan/smooth_path"])
    assert smooth_rows >= 3  # the failed plan clears the path at its time


def test_blueprint_is_stored(tmp_path):
    reader = rr_chunk.RrdReader(str(_one_plan(tmp_path / "plan.rrd")))
    assert [s.application_id for s in reader.recordings()] == ["hexpath"]
    assert len(reader.blueprints()) == 1


def test_existing_file_needs_force_and_failure_leaves_nothing(tmp_path):
    path = tmp_path / "plan.rrd"
    path.write_bytes(b"old")
    with pytest.raises(OutputExists):
        RerunOutput(path)
    assert path.read_bytes() == b"old"
    _one_plan(path.with_name("new.rrd"))
    RerunOutput(path, force=True).close()
    assert path.read_bytes() != b"old"
    out_dir = tmp_path / "fail"
    out_dir.mkdir()
    with pytest.raises(KeyboardInterrupt):
        with RerunOutput(out_dir / "x.rrd") as out:
            out.add_plan(make_plan())
            raise KeyboardInterrupt
    assert list(out_dir.iterdir()) == []


def test_null_sink(tmp_path):
    assert isinstance(open_rerun_output(None), NullRerunOutput)
    sink = open_rerun_output(tmp_path / "x.rrd", enabled=False)
    assert isinstance(sink, NullRerunOutput)
    with sink:
        sink.add_plan(make_plan(), T0)
    assert list(tmp_path.iterdir()) == []
    assert isinstance(open_rerun_output(tmp_path / "y.rrd"), RerunOutput)


def test_only_rerun_output_imports_rerun():
    pkg = Path(__file__).resolve().parents[2] / "pipeline"
    importers = sorted(p.name for p in pkg.glob("*.py")
                       if "import rerun" in p.read_text() or "from rerun" in p.read_text())
    assert importers == ["rerun_output.py"]


def test_rerun_cli_verifies_the_file(tmp_path):
    exe = Path(sys.executable).with_name("rerun")
    exe = str(exe) if exe.exists() else shutil.which("rerun")
    if exe is None:
        pytest.skip("no rerun binary")
    env = {**os.environ, "RERUN_ANALYTICS": "false"}
    if subprocess.run([exe, "rrd", "verify", "--help"], capture_output=True, env=env, timeout=60).returncode:
        pytest.skip("this rerun has no `rrd verify`")
    res = subprocess.run([exe, "rrd", "verify", str(_one_plan(tmp_path / "plan.rrd"))],
                         capture_output=True, text=True, env=env, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr


def test_map_from_points_and_raster(tmp_path):
    path = tmp_path / "pts.rrd"
    pts = np.random.default_rng(0).normal(size=(57, 2))
    with RerunOutput(path) as out:
        out.add_plan(make_plan(), points=pts, raster=RASTER)
    (positions,) = _column(_chunks(path)["/world/map"], "Points2D:positions")
    assert len(positions) == 20 + 57
    np.testing.assert_allclose(np.array(positions[20:]), pts, rtol=1e-6)  # float32 in rerun

"""End to end: ``hexpath plan`` / ``replay`` on the sample logs with every real stage.

Needs the ingestion, rasterisation, planner and output modules; skipped (with the reason) until
they are all importable. Checks exit statuses and error lines, certified paths on every sample
log against readable golden summaries (``golden/<log>.summary``; regenerate them with
``HEXPATH_REGEN_GOLDEN=1``), the outputs written, reproducible plan JSON for identical input, and
a replay.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from tools.cli import main

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
GOLDEN = Path(__file__).resolve().parent / "golden"

for _module in ("pipeline.mapping", "pipeline.plan_json", "pipeline.mcap_output", "pipeline.rerun_output",
                "pipeline.render"):
    pytest.importorskip(_module, reason=f"{_module} is not merged yet")
_planner = pytest.importorskip("planner")
if not hasattr(_planner, "plan"):
    pytest.skip("planner.plan is not merged yet", allow_module_level=True)


def _summary(doc: dict) -> str:
    """The readable golden summary of a plan JSON document."""
    cert = doc["certificate"] or {}
    lines = [
        f"status: {doc['status']}",
        f"cells: {len(doc['grid_path'] or [])}",
        f"turns: {' '.join(str(t) for t in doc['turns'] or [])}",
        f"length_m: {cert.get('length', 0.0):.2f}",
        f"max_abs_kappa: {cert.get('max_abs_kappa', 0.0):.4f} (limit {cert.get('kappa_limit', 0.0):.4f})",
        f"min_clearance_m: {cert.get('min_clearance') or 0.0:.2f} (footprint {cert.get('footprint_radius') or 0.0:.2f})",
        f"certificate: {'ok' if cert.get('ok') else 'FAILED ' + '; '.join(cert.get('reasons', []))}",
    ]
    return "\n".join(lines) + "\n"


def _plan(tmp_path: Path, name: str, *extra: str) -> tuple[int, dict | None, str]:
    out = tmp_path / name
    status = main(["plan", str(SAMPLES / f"{name}.mcap"), "-o", str(out), "--no-rerun", *extra])
    plan = out / f"{name}.plan.json"
    return status, json.loads(plan.read_text()) if plan.exists() else None, str(out)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["parking_lot", "warehouse", "slam_map"])
def test_every_sample_log_gives_a_certified_path(tmp_path, capsys, name):
    status, doc, out = _plan(tmp_path, name)
    captured = capsys.readouterr()
    assert status == 0, captured.err
    assert "hexpath: error" not in captured.err and captured.out.startswith("ok; ")
    assert doc["status"] == "ok" and doc["certificate"]["ok"] is True
    assert doc["certificate"]["max_abs_kappa"] <= 1 / 5.0 + 1e-9
    assert doc["config"]["vehicle"]["r_min"] == 5.0 and doc["config"]["grid"]["r_c"] == pytest.approx(5 / 3.329)
    assert set(doc["timing"]) >= {"import", "read", "map", "rasterise_inflate", "search", "smooth", "write", "total"}
    assert (Path(out) / f"{name}.hexpath.mcap").exists() and not (Path(out) / f"{name}.rrd").exists()
    golden = GOLDEN / f"{name}.summary"
    if os.environ.get("HEXPATH_REGEN_GOLDEN") == "1":
        golden.parent.mkdir(exist_ok=True)
        golden.write_text(_summary(doc))
    assert _summary(doc) == golden.read_text(), f"{name}: plan differs from {golden} (HEXPATH_REGEN_GOLDEN=1 rewrites it)"


@pytest.mark.slow
def test_identical_input_gives_identical_outputs(tmp_path, capsys):
    """The output MCAP and the PNG are byte-identical; the plan JSON differs only in its wall-clock
    fields (``timing``, ``search.time_s``). The .rrd is not compared: rerun stamps every recording
    with its own id and wall-clock times."""
    _, first, out_a = _plan(tmp_path / "a", "parking_lot", "--png")
    _, second, out_b = _plan(tmp_path / "b", "parking_lot", "--png")
    for suffix in (".hexpath.mcap", ".png"):
        a = (Path(out_a) / f"parking_lot{suffix}").read_bytes()
        b = (Path(out_b) / f"parking_lot{suffix}").read_bytes()
        assert a == b, suffix
    for doc in (first, second):
        doc.pop("timing")
        doc["search"].pop("time_s")
    assert first == second


@pytest.mark.slow
def test_failure_codes_and_exit_statuses(tmp_path, capsys):
    # a goal inside a parked car: exit 1 with the code, the plan JSON still written
    status, doc, _ = _plan(tmp_path, "parking_lot", "--goal", "8.0,8.6")
    err = capsys.readouterr().err
    assert status == 1 and doc["status"] == "GOAL_OCCUPIED"
    assert err.startswith("hexpath: error: GOAL_OCCUPIED: ") and len(err.splitlines()) == 1
    # no goal message on the named topic: unusable input, exit 2, nothing written
    status, doc, _ = _plan(tmp_path / "x", "parking_lot", "--set", "map.goal_topic=/no_such_goal")
    err = capsys.readouterr().err
    assert status == 2 and doc is None
    assert err.startswith("hexpath: error: NO_GOAL: ") and "/no_such_goal" in err and "Traceback" not in err
    # existing outputs are kept unless --force
    status, _, _ = _plan(tmp_path / "y", "parking_lot")
    assert status == 0
    capsys.readouterr()
    status, _, _ = _plan(tmp_path / "y", "parking_lot")
    assert status == 2 and "exists (use --force to overwrite)" in capsys.readouterr().err


@pytest.mark.slow
def test_replay_on_the_growing_slam_map(tmp_path, capsys):
    out = tmp_path / "replay"
    status = main(["replay", str(SAMPLES / "slam_map.mcap"), "-o", str(out), "--no-rerun", "--json"])
    summary = json.loads(capsys.readouterr().out)
    assert status == 0
    assert summary["plans"] == 16 and summary["ok"] >= 1
    report = json.loads((out / "slam_map.replay.json").read_text())
    times = [s["log_time_ns"] for s in report["steps"]]
    assert times == sorted(times)
    assert report["steps"][-1]["status"] == "ok"  # by the end the lidar has seen the way to the goal

"""Safety of outputs: inputs are never modified, outputs appear whole or not at all, concurrent runs
into one folder do not corrupt each other's files, an interrupted write leaves no trace."""

from __future__ import annotations

import hashlib
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("pipeline.mapping", reason="ingestion (pipeline.mapping) not merged yet")

from mcap.reader import make_reader  # noqa: E402

from pipeline.atomic import atomic_output  # noqa: E402
from tools.cli import main  # noqa: E402
from tools.fuzzing import small_mcap  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
HEXMAP = "type hex-axial\nr_c 2.0\nheight 8\nwidth 14\nmap\n" + "\n".join(
    ["." * 14] * 3 + ["....@@@......."] + ["." * 14] * 4) + "\n"
HEX_ARGS = ("--start-cell", "0,0", "--goal-cell", "12,6")


def cli(*args: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    return main(list(args), stdout=out, stderr=err), out.getvalue(), err.getvalue()


def fingerprint(path: Path) -> tuple[str, int, int]:
    st = path.stat()
    return hashlib.sha256(path.read_bytes()).hexdigest(), st.st_mtime_ns, st.st_size


def leftovers(folder: Path) -> list[str]:
    """Temporary files a writer left behind (atomic writers use '.<name>.<pid>.<id>.tmp')."""
    return sorted(p.name for p in folder.rglob("*") if p.name.endswith(".tmp") or p.name.startswith("."))


def assert_outputs_whole(folder: Path, skip: tuple[str, ...] = ()) -> None:
    """Every output in ``folder`` (but the ``skip`` names: inputs) parses as a whole file."""
    for p in folder.iterdir():
        if p.name in skip:
            continue
        if p.suffix == ".json":
            json.loads(p.read_text())
        elif p.suffix == ".mcap":
            with open(p, "rb") as f:
                assert make_reader(f).get_summary() is not None
        assert p.stat().st_size > 0


@pytest.fixture()
def inputs(tmp_path: Path) -> dict[str, Path]:
    d = tmp_path / "in"
    d.mkdir()
    (d / "m.hexmap").write_text(HEXMAP)
    (d / "map.pgm").write_bytes(b"P5\n40 40\n255\n" + bytes([254]) * 1600)
    (d / "map.yaml").write_text("image: map.pgm\nresolution: 0.5\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
                                "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    (d / "log.mcap").write_bytes(small_mcap(map_cells=60))
    (d / "broken.mcap").write_bytes(small_mcap(map_cells=60)[:3000])
    old = 1_600_000_000_000_000_000  # an mtime in the past, so a rewrite would show
    for p in d.iterdir():
        os.utime(p, ns=(old, old))
    return {p.name: p for p in d.iterdir()}


@pytest.mark.parametrize(
    "name, args, status",
    [
        ("m.hexmap", HEX_ARGS, 0),
        ("m.hexmap", ("--start-cell", "0,0", "--goal-cell", "5,3"), 1),  # goal occupied: exit 1, outputs written
        ("map.yaml", ("--start", "6,6", "--goal", "14,14"), 0),
        ("log.mcap", (), 0),
        ("broken.mcap", (), 2),
    ],
)
def test_inputs_are_never_modified_and_outputs_are_whole(inputs, tmp_path: Path, name: str, args, status: int) -> None:
    before = {n: fingerprint(p) for n, p in inputs.items()}
    # output folder = the input folder: the most dangerous place
    got, _, err = cli("plan", str(inputs[name]), *args, "-o", str(inputs[name].parent), "--png")
    assert got == status, err
    assert {n: fingerprint(p) for n, p in inputs.items()} == before
    assert leftovers(inputs[name].parent) == []
    assert_outputs_whole(inputs[name].parent, skip=tuple(inputs))


def test_replay_leaves_the_log_unmodified(inputs, tmp_path: Path) -> None:
    before = fingerprint(inputs["log.mcap"])
    status, _, err = cli("replay", str(inputs["log.mcap"]), "-o", str(tmp_path / "out"), "--no-progress")
    assert status in (0, 1, 2) and "INTERNAL_ERROR" not in err, err
    assert fingerprint(inputs["log.mcap"]) == before
    assert leftovers(tmp_path / "out") == []


def test_an_output_named_like_the_input_is_refused(tmp_path: Path) -> None:
    target = tmp_path / "x.plan.json"
    target.write_text("precious")
    with pytest.raises(Exception, match="input file"):
        with atomic_output(target, force=True, inputs=[target]) as f:
            f.write(b"{}")
    assert target.read_text() == "precious"


@pytest.mark.parametrize("interrupt", [KeyboardInterrupt, RuntimeError])
def test_an_interrupted_mcap_write_leaves_no_partial_output(inputs, tmp_path: Path, monkeypatch, interrupt) -> None:
    from pipeline.ros_mcap import RosMcapWriter

    calls = {"n": 0}
    original = RosMcapWriter.write_cdr

    def failing(self, *a, **k):
        calls["n"] += 1
        if calls["n"] == 3:
            raise interrupt("injected")
        return original(self, *a, **k)

    monkeypatch.setattr(RosMcapWriter, "write_cdr", failing)
    out = tmp_path / "out"
    status, _, err = cli("plan", str(inputs["log.mcap"]), "-o", str(out))
    assert status == (130 if interrupt is KeyboardInterrupt else 1), err
    assert calls["n"] >= 3
    assert leftovers(out) == [] if out.exists() else True
    assert not (out / "log.hexpath.mcap").exists()
    if out.exists():
        assert_outputs_whole(out)


def test_an_interrupt_while_publishing_leaves_nothing(inputs, tmp_path: Path, monkeypatch) -> None:
    def interrupted(fd: int) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "fsync", interrupted)
    out = tmp_path / "out"
    status, _, _ = cli("plan", str(inputs["m.hexmap"]), *HEX_ARGS, "-o", str(out))
    assert status == 130
    assert not out.exists() or (leftovers(out) == [] and list(out.iterdir()) == [])


def test_concurrent_runs_into_one_folder(inputs, tmp_path: Path) -> None:
    out = tmp_path / "shared-out"
    copies = []
    for k in range(3):
        p = inputs["m.hexmap"].with_name(f"m{k}.hexmap")
        p.write_text(HEXMAP)
        copies.append(p)
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    cmd = [sys.executable, "-m", "tools.cli", "plan"]
    procs = [subprocess.Popen([*cmd, str(p), *HEX_ARGS, "-o", str(out), "--force"], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for p in copies]
    # two runs racing for the same outputs: both succeed with --force, and the files are whole
    procs += [subprocess.Popen([*cmd, str(copies[0]), *HEX_ARGS, "-o", str(out), "--force"], env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    for status, err in results:
        assert status == 0, err
    assert leftovers(out) == []
    assert_outputs_whole(out)
    for p in copies:
        doc = json.loads((out / f"{p.stem}.plan.json").read_text())
        assert doc["status"] == "ok" and Path(doc["input"]["path"]).name == p.name

"""Atomic output: rename on success, nothing left behind on failure, no overwrite without force."""

from __future__ import annotations

import os

import pytest

from pipeline.atomic import atomic_output, temporary_name
from pipeline.errors import OutputExists, OutputIsInput


def _leftovers(d):
    return sorted(p.name for p in d.iterdir() if p.name.endswith(".tmp"))


def test_success_renames_and_leaves_no_temp(tmp_path):
    target = tmp_path / "out.bin"
    with atomic_output(target) as f:
        f.write(b"hello")
        assert not target.exists()  # only visible after the block
    assert target.read_bytes() == b"hello"
    assert _leftovers(tmp_path) == []


def test_temp_is_beside_target_and_unique(tmp_path):
    target = tmp_path / "x.mcap"
    a, b = temporary_name(target), temporary_name(target)
    assert a != b and a.parent == b.parent == tmp_path
    assert str(os.getpid()) in a.name and a.name.startswith(".x.mcap.")


@pytest.mark.parametrize("exc", [RuntimeError("boom"), KeyboardInterrupt()])
def test_failure_removes_temp_and_keeps_target_absent(tmp_path, exc):
    target = tmp_path / "out.bin"
    with pytest.raises(type(exc)):
        with atomic_output(target) as f:
            f.write(b"partial")
            raise exc
    assert not target.exists()
    assert _leftovers(tmp_path) == []


def test_existing_target_refused_without_force(tmp_path):
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")
    with pytest.raises(OutputExists) as err:
        with atomic_output(target):
            pytest.fail("must not open")
    assert err.value.path == target and "--force" in str(err.value)
    assert target.read_bytes() == b"old"
    with atomic_output(target, force=True) as f:
        f.write(b"new")
    assert target.read_bytes() == b"new"


def test_target_created_meanwhile_is_not_clobbered(tmp_path):
    target = tmp_path / "out.bin"
    with pytest.raises(OutputExists):
        with atomic_output(target) as f:
            f.write(b"mine")
            target.write_bytes(b"theirs")  # a concurrent run finished first
    assert target.read_bytes() == b"theirs"
    assert _leftovers(tmp_path) == []


def test_failure_with_force_keeps_old_target(tmp_path):
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")
    with pytest.raises(ValueError):
        with atomic_output(target, force=True) as f:
            f.write(b"new")
            raise ValueError
    assert target.read_bytes() == b"old"


def test_output_equal_to_input_is_refused_even_with_force(tmp_path):
    inp = tmp_path / "log.mcap"
    inp.write_bytes(b"input")
    with pytest.raises(OutputIsInput):
        with atomic_output(tmp_path / "." / "log.mcap", force=True, inputs=[inp]):
            pass
    assert inp.read_bytes() == b"input"

"""pipeline.window_cache: derived tables stored atomically and re-read; bad files re-derived."""

from __future__ import annotations

from pipeline.window_cache import cache_dir, cached_table
from planner.derived_model import auto_model
from planner.windows import DERIVATION_VERSION


def test_round_trip_and_reuse(tmp_path, monkeypatch):
    t1 = cached_table(5.5, 5, tmp_path)
    files = list(tmp_path.iterdir())
    assert len(files) == 1 and files[0].suffix == ".json"  # no temporary file left behind
    # a second call reads the file and does not derive
    monkeypatch.setattr("pipeline.window_cache.derive_rule", lambda *a, **k: (_ for _ in ()).throw(AssertionError))
    t2 = cached_table(5.5, 5, tmp_path)
    assert t2.windows == t1.windows and t2.strict == t1.strict and t2.n == t1.n and t2.closed == t1.closed
    assert (t2.goal, t2.start) == (t1.goal, t1.start) == ("exit", "centre")


def test_offset_rule_round_trip(tmp_path):
    # above the centre regime the rule carries its offset start through the cache
    t1 = cached_table(13.5, 6, tmp_path)
    assert (t1.goal, t1.start) == ("exit_or_undo", "offset")
    t2 = cached_table(13.5, 6, tmp_path)
    assert (t2.goal, t2.start, t2.windows, t2.strict) == (t1.goal, t1.start, t1.windows, t1.strict)


def test_file_of_an_older_derivation_is_re_derived(tmp_path):
    t1 = cached_table(5.5, 5, tmp_path)
    (f,) = tmp_path.iterdir()
    current = f'"version": {DERIVATION_VERSION}'
    assert current in f.read_text()
    f.write_text(f.read_text().replace(current, f'"version": {DERIVATION_VERSION - 1}'))
    assert cached_table(5.5, 5, tmp_path).windows == t1.windows
    assert current in f.read_text()


def test_corrupt_file_is_re_derived(tmp_path):
    t1 = cached_table(5.5, 5, tmp_path)
    (f,) = tmp_path.iterdir()
    f.write_text("{not json")
    t2 = cached_table(5.5, 5, tmp_path)
    assert t2.windows == t1.windows
    assert f.read_text().startswith("{\"rho\"")


def test_as_table_source_and_default_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cache_dir() == tmp_path / "hexpath" / "windows"
    m = auto_model(5.25, table_source=cached_table)
    assert m.name == "derived(rho=5.25,n=5)"
    assert len(list(cache_dir().iterdir())) == 1

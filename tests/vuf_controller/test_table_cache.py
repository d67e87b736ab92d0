"""vuf_controller.table_cache: a table is built once, then read back bit for bit; another input
or another builder source is another file; a damaged file is built again; an unwritable cache
still gives the built table. The controller's fuzzy tables read from the cache equal the ones
built in the process (the kernels see the same numbers either way)."""
import numpy as np
import pytest

from vuf_controller import strategies, table_cache
from vuf_controller.params import ControllerParams
from vuf_controller.vuf import fc1_for, fc2_for


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))  # table_cache keeps its files under it
    return tmp_path / "tables"


def counting(value):
    calls = []

    def build():
        calls.append(1)
        return value
    return build, calls


def test_built_once_then_read_back_bit_for_bit(cache):
    value = np.random.default_rng(3).normal(size=1000)
    build, calls = counting(value)
    stem = table_cache.key("demo", 1.5, 7)
    first = table_cache.array(stem, build)
    second = table_cache.array(stem, build)
    assert len(calls) == 1
    assert (cache / (stem + table_cache.SUFFIX)).is_file()
    assert first.tobytes() == value.tobytes() == second.tobytes()
    assert not second.flags.writeable  # a shared table: a kernel may read it, nobody may edit it


def test_key_covers_kind_and_values():
    assert table_cache.key("fc1", 0.5, 0.2, 401) == table_cache.key("fc1", 0.5, 0.2, 401)
    assert table_cache.key("fc1", 0.5, 0.2, 401) != table_cache.key("fc1", 0.5, 0.2, 801)
    assert table_cache.key("fc1", 0.5, 0.2, 401) != table_cache.key("fc2", 0.5, 0.2, 401)


def test_key_covers_the_builders_source(monkeypatch):
    before = table_cache.key("fc1", 1.0)
    table_cache._builders_digest.cache_clear()
    real = table_cache.Path.read_bytes
    monkeypatch.setattr(table_cache.Path, "read_bytes",
                        lambda self: real(self) + (b"# edited" if self.name == "centroid.py" else b""))
    try:
        assert table_cache.key("fc1", 1.0) != before
    finally:
        monkeypatch.undo()
        table_cache._builders_digest.cache_clear()
    assert table_cache.key("fc1", 1.0) == before


@pytest.mark.parametrize("damage", [b"", b"not a numpy file", None])
def test_a_damaged_file_is_built_again(cache, damage):
    value = np.arange(10.0)
    stem = table_cache.key("demo", "damaged")
    table_cache.array(stem, counting(value)[0])
    path = cache / (stem + table_cache.SUFFIX)
    if damage is None:
        np.save(path, np.arange(10))  # a valid file of the wrong dtype
    else:
        path.write_bytes(damage)
    build, calls = counting(value)
    assert table_cache.array(stem, build).tobytes() == value.tobytes()
    assert len(calls) == 1
    assert np.load(path).tobytes() == value.tobytes()  # replaced by the good table


def test_unwritable_cache_still_gives_the_table(tmp_path, monkeypatch):
    blocker = tmp_path / "a-file"
    blocker.write_text("the cache root is a file: nothing can be stored under it")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(blocker))
    build, calls = counting(np.ones(4))
    assert table_cache.array(table_cache.key("demo", "ro"), build).tolist() == [1.0] * 4
    assert table_cache.array(table_cache.key("demo", "ro"), build).tolist() == [1.0] * 4
    assert len(calls) == 2  # built each time, never read from a half-written file


@pytest.mark.parametrize("rule_base", ["table1", "prose"])
def test_fuzzy_tables_from_the_cache_equal_the_built_ones(cache, rule_base):
    p = ControllerParams(rule_base=rule_base)
    args = (p.fc1_sigma_in, p.fc1_sigma_out, p.grid_points, p.rule_base)
    strategies._fuzzy_tables.cache_clear()
    stored = strategies._fuzzy_tables(*args)
    strategies._fuzzy_tables.cache_clear()
    loaded = strategies._fuzzy_tables(*args)  # from the files the first call wrote
    strategies._fuzzy_tables.cache_clear()
    assert len(list(cache.glob("*" + table_cache.SUFFIX))) == 2
    built = (fc1_for(p.fc1_sigma_in, p.fc1_sigma_out, p.grid_points).table, fc2_for(p.rule_base, p.grid_points).table)
    for a, b, c in zip(stored, loaded, built):
        assert a.tobytes() == b.tobytes() == c.tobytes()


def test_a_bad_rule_base_fails_before_any_cache_lookup(cache):
    p = ControllerParams()
    strategies._fuzzy_tables.cache_clear()
    with pytest.raises((ValueError, OSError)):
        strategies._fuzzy_tables(p.fc1_sigma_in, p.fc1_sigma_out, p.grid_points, str(cache / "missing.yaml"))


def test_only_the_newest_files_are_kept(cache, monkeypatch):
    import os
    monkeypatch.setattr(table_cache, "KEEP_FILES", 2)
    stems = [table_cache.key("demo", i) for i in range(4)]
    for i, stem in enumerate(stems):
        table_cache.array(stem, lambda: np.zeros(3))
        os.utime(cache / (stem + table_cache.SUFFIX), (1000.0 + i, 1000.0 + i))  # a clear age order
    table_cache.array(table_cache.key("demo", "newest"), lambda: np.zeros(3))
    assert sorted(p.name for p in cache.iterdir()) == sorted([stems[3] + table_cache.SUFFIX,
                                                              table_cache.key("demo", "newest") + table_cache.SUFFIX])

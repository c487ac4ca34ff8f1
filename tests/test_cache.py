"""The disk cache folder and its atomic .npz files (urrrt/cache.py)."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest

from urrrt.cache import (
    BLOB_ALIGN,
    cache_file,
    cache_root,
    file_digest,
    join_arrays,
    read_npz,
    split_arrays,
    write_npz,
)


def test_the_cache_folder_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.delenv("URRRT_CACHE_DIR", raising=False)
    monkeypatch.delenv("URRRT_NO_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_root() == tmp_path / "xdg" / "urrrt"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert cache_root() == Path.home() / ".cache" / "urrrt"
    monkeypatch.setenv("URRRT_CACHE_DIR", str(tmp_path / "mine"))
    assert cache_file("kind", "some key").parent == tmp_path / "mine" / "kind"
    monkeypatch.setenv("URRRT_NO_CACHE", "0")
    assert cache_root() == tmp_path / "mine"
    monkeypatch.setenv("URRRT_NO_CACHE", "1")
    assert cache_root() is None and cache_file("kind", "some key") is None


def test_different_keys_get_different_files(monkeypatch, tmp_path):
    monkeypatch.setenv("URRRT_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("URRRT_NO_CACHE", raising=False)
    assert cache_file("k", "a") != cache_file("k", "b")
    assert cache_file("k", "a") == cache_file("k", "a")


def test_npz_round_trip_keeps_dtype_shape_and_bytes(tmp_path):
    rng = np.random.default_rng(3)
    arrays = {"f": rng.normal(size=(5, 3)), "i": np.arange(7, dtype=np.int64),
              "s": np.float64(0.1), "key": np.array("a key")}
    write_npz(tmp_path / "a.npz", arrays)
    back = read_npz(tmp_path / "a.npz")
    assert back is not None and back.keys() == arrays.keys()
    for name, arr in arrays.items():
        assert back[name].dtype == np.asarray(arr).dtype
        assert back[name].shape == np.shape(arr)
        assert back[name].tobytes() == np.asarray(arr).tobytes()


def test_an_unreadable_file_reads_as_missing(tmp_path):
    write_npz(tmp_path / "a.npz", {"x": np.ones(1000)})
    data = (tmp_path / "a.npz").read_bytes()
    (tmp_path / "a.npz").write_bytes(data[: len(data) // 2])  # a partial write
    assert read_npz(tmp_path / "a.npz") is None
    (tmp_path / "b.npz").write_bytes(b"not a zip file")
    assert read_npz(tmp_path / "b.npz") is None
    assert read_npz(tmp_path / "missing.npz") is None
    assert read_npz(None) is None


def test_concurrent_writers_leave_one_complete_file_and_no_temporaries(tmp_path):
    target = tmp_path / "sub" / "p.npz"
    payload = {"x": np.arange(200_000, dtype=np.float64)}
    threads = [threading.Thread(target=write_npz, args=(target, payload)) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    back = read_npz(target)
    assert back is not None and np.array_equal(back["x"], payload["x"])
    assert [p.name for p in target.parent.iterdir()] == ["p.npz"]


def test_a_cache_that_cannot_be_written_is_skipped(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("a file where the cache folder would be")
    write_npz(blocker / "p.npz", {"x": np.ones(3)})  # no exception
    assert read_npz(blocker / "p.npz") is None


def test_file_digest_is_the_content(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.write_bytes(b"mesh")
    b.write_bytes(b"mesh")
    assert file_digest(a) == file_digest(b)
    b.write_bytes(b"mesh!")
    assert file_digest(a) != file_digest(b)


def test_joined_arrays_come_back_as_they_were_built(tmp_path):
    """Through an .npz file: same names, dtypes, shapes and bytes, and arrays numba takes
    as the originals (C-contiguous, aligned, writable)."""
    rng = np.random.default_rng(5)
    arrays = {
        "f": rng.normal(size=(7, 3)), "i": rng.integers(-9, 9, size=13),
        "tri": rng.normal(size=(5, 3, 3)), "b": rng.random(3) > 0.5,
        "one:float": np.array(0.25), "empty": np.zeros((0, 3)), "odd": np.arange(3, dtype=np.int8),
        "strided": rng.normal(size=(6, 4))[:, ::2], "i32": np.arange(5, dtype=np.int32),
    }
    path = tmp_path / "blob.npz"
    write_npz(path, {"key": np.array("k"), **join_arrays(arrays)})
    stored = read_npz(path)
    assert set(stored) == {"key", "layout", "blob"}
    back = split_arrays(stored)
    assert list(back) == list(arrays)
    for name, arr in arrays.items():
        got = back[name]
        assert (got.dtype, got.shape) == (arr.dtype, arr.shape), name
        assert got.tobytes() == np.ascontiguousarray(arr).tobytes(), name
        assert got.flags.c_contiguous and got.flags.aligned and got.flags.writeable, name
        assert got.ctypes.data % 8 == 0


def test_a_blob_that_does_not_hold_its_layout_is_refused():
    joined = join_arrays({"a": np.arange(10.0), "b": np.arange(4)})
    with pytest.raises(ValueError):
        split_arrays({"layout": joined["layout"], "blob": joined["blob"][:-8]})
    with pytest.raises(ValueError):
        split_arrays({"layout": joined["layout"], "blob": joined["blob"].view(np.int64)})
    with pytest.raises(KeyError):
        split_arrays({"blob": joined["blob"]})
    assert BLOB_ALIGN % 8 == 0

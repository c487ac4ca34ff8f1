"""Fixtures that several test files share."""
from __future__ import annotations

import pytest


@pytest.fixture()
def cache_root(monkeypatch, tmp_path):
    """The root folder of an empty urrrt disk cache of this test's own (``URRRT_CACHE_DIR``,
    caching on); a cache's entries go to ``cache_root / KIND``."""
    root = tmp_path / "cache"
    monkeypatch.setenv("URRRT_CACHE_DIR", str(root))
    monkeypatch.delenv("URRRT_NO_CACHE", raising=False)
    return root

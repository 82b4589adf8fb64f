"""Shared fixtures: the repo root, the shared data folder next to it, and small builds several files reuse."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.paths import ROOT, SHARED_DATA


@pytest.fixture(scope="session")
def root() -> Path:
    """The repository root (problems/, urdf/, scripts/ below it)."""
    return ROOT


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The shared data folder ``../shared/data`` next to the repo root (absent in some checkouts: tests skip)."""
    return SHARED_DATA

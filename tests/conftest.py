"""Shared fixtures: where the real test data lives.

``$CSM2MAP_TEST_DATA`` points at the folder of real data (default ``../shared/data``
beside the repository); the usgscsm reference vectors are in ``golden/`` next to it
(``$CSM2MAP_GOLDEN`` overrides). Tests that need a file skip with the reason when it is
absent.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def data_root() -> Path:
    """The real-data folder: ``$CSM2MAP_TEST_DATA`` or ``../shared/data``."""
    return Path(os.environ.get("CSM2MAP_TEST_DATA", REPO.parent / "shared" / "data"))


def golden_root() -> Path:
    """The usgscsm reference vectors: ``$CSM2MAP_GOLDEN`` or ``golden/`` beside the data."""
    env = os.environ.get("CSM2MAP_GOLDEN")
    return Path(env) if env else data_root().parent / "golden"


def need(path: Path) -> Path:
    """Return ``path``, or skip the calling test when it does not exist."""
    if not path.exists():
        pytest.skip(f"test data {path} not found (set CSM2MAP_TEST_DATA)")
    return path


@pytest.fixture(scope="session")
def data_dir() -> Path:
    return need(data_root())


@pytest.fixture(scope="session")
def golden_dir() -> Path:
    return need(golden_root())

"""Shared fixtures: the FMUs, built once per test session."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from build_fmu import FMUS, build

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    """A folder with the three FMUs, freshly built from the sources of this checkout."""
    out = tmp_path_factory.mktemp("fmus")
    build(out)
    assert all((out / f"{name}.fmu").exists() for name in FMUS)
    return out

"""Shared fixtures: seeded untrained model files (the same bytes for the CLI and the envs) and
the `microassist` binary the reproduction tests compare against."""

import os
import shutil
from pathlib import Path

import pytest

import microassist


@pytest.fixture(scope="session")
def models_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("models")
    microassist.write_synthetic_models(str(d), 11)
    return d


@pytest.fixture(scope="session")
def cli():
    """The `microassist` binary: $MICROASSIST_BIN, else `microassist` on PATH, else the release
    build in $CARGO_TARGET_DIR (or the repository's target/)."""
    explicit = os.environ.get("MICROASSIST_BIN")
    if explicit:
        return explicit
    found = shutil.which("microassist")
    if found:
        return found
    target = os.environ.get("CARGO_TARGET_DIR") or str(Path(__file__).resolve().parents[2] / "target")
    candidate = Path(target) / "release" / "microassist"
    if candidate.is_file():
        return str(candidate)
    pytest.fail(
        "no microassist binary: build it with `cargo build --release` or set MICROASSIST_BIN"
    )


def pytest_ignore_collect(collection_path, config):
    """The tools tests (files ``test_*_tools.py``, marked ``tools``) import stable-baselines3
    and LeRobot at the top; the light venv, which runs ``-m "not tools"``, does not collect
    them (in the tools venv a missing tool is an import error, never a skip)."""
    if collection_path.name.endswith("_tools.py") and config.option.markexpr.replace(" ", "") == "nottools":
        return True
    return None

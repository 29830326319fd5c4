"""The ```python tools blocks of python/README.md (stable-baselines3) run as written."""

import pytest
import stable_baselines3  # noqa: F401  (the tools venv has it; a missing tool fails here)

from readme_blocks import blocks, run_block

pytestmark = pytest.mark.tools
BLOCKS = blocks("python tools")


def test_the_readme_has_tools_blocks():
    assert len(BLOCKS) >= 1


@pytest.mark.parametrize("i", range(len(BLOCKS)))
def test_readme_tools_block_runs_as_written(i, tmp_path):
    run_block(BLOCKS[i], tmp_path)

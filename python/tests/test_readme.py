"""Every ```python block of python/README.md runs as written (the ```python tools blocks run in
the tools venv: test_readme_tools.py)."""

import pytest

from readme_blocks import blocks, run_block

BLOCKS = blocks("python")


def test_the_readme_has_python_blocks():
    assert len(BLOCKS) >= 3


@pytest.mark.parametrize("i", range(len(BLOCKS)))
def test_readme_python_block_runs_as_written(i, tmp_path):
    run_block(BLOCKS[i], tmp_path)

#!/usr/bin/env bash
# The Python package's CI step (called by .ci/run after the Rust tests, which build the
# `microassist` binary the reproduction tests compare against): a fresh virtual environment from
# the pinned requirements, the package built and installed into it, pytest.
# Usage: python/ci.sh [VENV]   (default: a temporary folder, removed afterwards)
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/microassist/target}"
venv="${1:-}"
if [[ -z "$venv" ]]; then
    venv="$(mktemp -d)/venv"
    trap 'rm -rf "$(dirname "$venv")"' EXIT
fi
python3 -m venv "$venv"
"$venv/bin/pip" install --quiet --disable-pip-version-check -r python/requirements-dev.txt
# the pinned maturin from requirements-dev.txt builds the wheel (no second download); pip
# finds it on PATH
export PATH="$venv/bin:$PATH"
# with the rerun recordings and the report's figures (the tests record and read them); the
# package's default features leave both out. `extension-module` (pyproject.toml's `features`)
# is named again so the wheel has it whether maturin adds these to that list or replaces it.
MATURIN_PEP517_ARGS="--features extension-module,rerun,figures" \
    "$venv/bin/pip" install --quiet --disable-pip-version-check --no-build-isolation ./python
export MICROASSIST_BIN="${MICROASSIST_BIN:-$CARGO_TARGET_DIR/release/microassist}"
"$venv/bin/python" -m pytest -q python/tests

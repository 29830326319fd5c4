#!/usr/bin/env bash
# The Python package's CI step (called by .ci/run after the Rust tests, which build the
# `microassist` binary the reproduction tests compare against). Two venvs, one purpose each
# (python/README.md, "Tests"):
#   - the light test venv: fresh every run from python/requirements-dev.txt; runs every test
#     not marked `tools` (`pytest -m "not tools"`);
#   - the tools venv: python/requirements-tools.txt (stable-baselines3, torch, LeRobot,
#     lerobot-doctor), created with `python3 -m venv` when missing and kept at
#     $HOME/.cache/microassist/tools-venv-<sha256 of that file> (a changed file is a new venv);
#     runs the tests marked `tools` (`pytest -m tools`: SB3's checker, the RL example's smoke
#     run, the LeRobot load and lerobot-doctor).
# The wheel is built once with the documented command (`maturin build --release`, with the
# rerun recordings and the report's figures the tests use) and installed into both.
# Usage: python/ci.sh [VENV]   (the light venv; default: a temporary folder, removed afterwards)
# MICROASSIST_TOOLS_VENV=DIR uses DIR as the tools venv instead of the cached one.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/microassist/target}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
venv="${1:-$work/venv}"
pipq=(--quiet --disable-pip-version-check)

echo "-- light venv ($venv) from python/requirements-dev.txt"
python3 -m venv "$venv"
"$venv/bin/pip" install "${pipq[@]}" -r python/requirements-dev.txt

echo "-- the wheel (maturin build --release --features rerun,figures)"
# `extension-module` (pyproject.toml's `features`) is named again so the wheel has it whether
# maturin adds these to that list or replaces it.
(cd python && "$venv/bin/maturin" build --release --quiet \
    --features extension-module,rerun,figures --out "$work/wheels")
wheel=("$work"/wheels/microassist-*.whl)
"$venv/bin/pip" install "${pipq[@]}" "${wheel[0]}"

echo "-- tools venv from python/requirements-tools.txt"
req=python/requirements-tools.txt
hash=$(sha256sum "$req" | cut -c1-16)
tools="${MICROASSIST_TOOLS_VENV:-$HOME/.cache/microassist/tools-venv-$hash}"
if [[ ! -f "$tools/.complete" ]]; then
    # `.complete` is written last: an interrupted install is found incomplete and made again
    # (the venv is made in its final place: a venv's scripts name their interpreter by path)
    rm -rf "$tools"
    python3 -m venv "$tools"
    "$tools/bin/pip" install "${pipq[@]}" -r "$req"
    touch "$tools/.complete"
fi
"$tools/bin/pip" install "${pipq[@]}" --force-reinstall --no-deps "${wheel[0]}"

export MICROASSIST_BIN="${MICROASSIST_BIN:-$CARGO_TARGET_DIR/release/microassist}"
# the models `models="trained"` trains on first use: a fresh cache each run
export MICROASSIST_CACHE="$work/cache"
echo "-- pytest (light venv): not tools"
"$venv/bin/python" -m pytest -q -m "not tools" python/tests
echo "-- pytest (tools venv): tools"
PATH="$tools/bin:$PATH" "$tools/bin/python" -m pytest -q -m tools python/tests

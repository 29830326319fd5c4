#!/usr/bin/env bash
# Renders a soft-model recording in the real rerun viewer, headless, and fails on a blank or
# unframed picture (called by .ci/run; people run it the same way).
#
# Usage: .ci/viewer/check.sh MICROASSIST_BIN [SCREENSHOT.png]
#
# Needs Mesa's Vulkan drivers (Debian: mesa-vulkan-drivers; installed here when missing and
# permitted) for the viewer's software renderer (lavapipe), and a venv with rerun-sdk==0.36.3
# (made from .ci/viewer/requirements.txt in a cache folder beside the build folder). The
# recording is a seeded 30 s episode of novice B on the joystick on the soft cell model; the
# checker (.ci/viewer/framed.py) first proves on committed pictures that it refuses a blank and
# an unframed (whole-workspace) view, then checks the new screenshot.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
bin="${1:?usage: .ci/viewer/check.sh MICROASSIST_BIN [SCREENSHOT.png]}"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/microassist/target}"

if ! compgen -G "/usr/share/vulkan/icd.d/lvp_icd*.json" >/dev/null; then
    echo "Mesa's Vulkan drivers are missing: installing mesa-vulkan-drivers"
    apt=(apt-get)
    if [[ "$(id -u)" -ne 0 ]]; then apt=(sudo -n apt-get); fi
    # A fresh machine may have no package lists yet.
    "${apt[@]}" install -y -q mesa-vulkan-drivers \
        || { "${apt[@]}" update -q && "${apt[@]}" install -y -q mesa-vulkan-drivers; }
fi

venv="$(dirname "$CARGO_TARGET_DIR")/viewer-venv"
stamp="$venv/.requirements"
if ! cmp -s "$here/requirements.txt" "$stamp" 2>/dev/null; then
    rm -rf "$venv"
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check -r "$here/requirements.txt"
    cp "$here/requirements.txt" "$stamp"
fi

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
shot="${2:-$work/shot.png}"
rm -f "$shot"

"$bin" episode --operator B --condition a --initial-height-um 150 --seed 3 --model soft \
    --time-limit-s 30 --rrd "$work/soft.rrd" >/dev/null
# No display: the viewer draws into an offscreen surface with Mesa's software Vulkan.
"$venv/bin/rerun" --headless --renderer vulkan --window-size 1600x1000 \
    --screenshot-to "$shot" "$work/soft.rrd" >"$work/viewer.log" 2>&1 \
    || { cat "$work/viewer.log"; exit 1; }
[[ -s "$shot" ]] || { cat "$work/viewer.log"; echo "no screenshot written"; exit 1; }

"$venv/bin/python" "$here/framed.py" --expect-fail "$here/blank.png" "$here/unframed.png"
"$venv/bin/python" "$here/framed.py" "$shot"

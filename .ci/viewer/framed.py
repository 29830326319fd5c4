"""Checks a screenshot of the rerun viewer showing a microassist recording: not blank, and its 3D
view framed on the cell.

The cell is found by its colour: the zona's wireframe is drawn unlit in ZONA
(io/src/recording/mod.rs). The largest connected patch of that colour is the cell; the view is
framed when that patch spans at least MIN_SPAN of the picture's height (the whole-workspace view
rerun picks without a blueprint camera shows the cell at ~4 % of the height, the framed one at
~25-35 %), and it is not cut by the picture's edge.

Usage: framed.py SHOT.png               exit 0 if framed, 1 with the reason otherwise
       framed.py --expect-fail A.png ... exit 0 if every picture is refused (the check can fail)
"""

import sys
from collections import deque

import numpy as np
from PIL import Image

ZONA = np.array([170, 190, 230])  # RGB of ZONA in io/src/recording/mod.rs
TOLERANCE = 20  # per channel: anti-aliasing of the wireframe lines
MIN_SPAN = 0.12  # of the picture's height
MIN_DISTINCT_COLOURS = 64  # a blank or single-colour picture has a handful
CELL = 4  # the mask is pooled into CELL x CELL blocks before labelling


def largest_patch(mask: np.ndarray) -> tuple[int, int, int, int, int] | None:
    """Bounding box (x0, y0, x1, y1) and size of the largest 8-connected patch of `mask`."""
    h, w = mask.shape
    seen = np.zeros_like(mask, dtype=bool)
    best = None
    for y0, x0 in zip(*np.nonzero(mask)):
        if seen[y0, x0]:
            continue
        seen[y0, x0] = True
        queue = deque([(y0, x0)])
        n, xs, ys = 0, [x0, x0], [y0, y0]
        while queue:
            y, x = queue.popleft()
            n += 1
            xs[0], xs[1] = min(xs[0], x), max(xs[1], x)
            ys[0], ys[1] = min(ys[0], y), max(ys[1], y)
            for dy in (-1, 0, 1):
                for dx in (-1, 0, 1):
                    v, u = y + dy, x + dx
                    if 0 <= v < h and 0 <= u < w and mask[v, u] and not seen[v, u]:
                        seen[v, u] = True
                        queue.append((v, u))
        if best is None or n > best[4]:
            best = (xs[0], ys[0], xs[1] + 1, ys[1] + 1, n)
    return best


def verdict(path: str) -> str | None:
    """None if the picture is framed on the cell, else why not."""
    rgb = np.asarray(Image.open(path).convert("RGB")).astype(np.int16)
    h, w, _ = rgb.shape
    distinct = len(np.unique(rgb[::4, ::4].reshape(-1, 3), axis=0))
    if distinct < MIN_DISTINCT_COLOURS:
        return f"blank: {distinct} distinct colours"
    near = np.abs(rgb - ZONA).max(axis=2) <= TOLERANCE
    hb, wb = h // CELL, w // CELL
    pooled = near[: hb * CELL, : wb * CELL].reshape(hb, CELL, wb, CELL).any(axis=(1, 3))
    patch = largest_patch(pooled)
    if patch is None:
        return "no cell: no pixel of the zona's colour"
    x0, y0, x1, y1, _ = patch
    span = (y1 - y0) / hb
    if span < MIN_SPAN:
        return f"unframed: the cell spans {100 * span:.1f} % of the height (< {100 * MIN_SPAN:.0f} %)"
    if x0 == 0 or y0 == 0 or x1 == wb or y1 == hb:
        return "cut: the cell touches the picture's edge"
    print(
        f"{path}: framed, the cell spans {100 * span:.1f} % of the height "
        f"at x {100 * x0 / wb:.0f}-{100 * x1 / wb:.0f} %, y {100 * y0 / hb:.0f}-{100 * y1 / hb:.0f} %"
    )
    return None


def main(argv: list[str]) -> int:
    if argv[:1] == ["--expect-fail"]:
        status = 0
        for path in argv[1:]:
            why = verdict(path)
            if why is None:
                print(f"{path}: accepted, but the check must refuse it")
                status = 1
            else:
                print(f"{path}: refused as expected ({why})")
        return status
    status = 0
    for path in argv:
        why = verdict(path)
        if why is not None:
            print(f"{path}: {why}")
            status = 1
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

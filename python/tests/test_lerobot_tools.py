"""A fresh `microassist export --format lerobot --images` as LeRobot and lerobot-doctor see it
(checked against lerobot 0.4.4 and lerobot-doctor 0.2.0, the tools venv's pins): it loads with
`LeRobotDataset(repo_id, root=...)` into float32 tensors and a 3 × 96 × 96 image, a DataLoader
batches it with an action chunk, `lerobot-doctor check --ci` finds no FAIL and only the WARNs
training/README.md ("LeRobot datasets") explains, and the gate passes for ACT and diffusion."""

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset

pytestmark = pytest.mark.tools

# The WARNs a fresh export may carry, each with its reason in training/README.md.
DOCUMENTED_WARNS = [
    # the scripted expert's `Start` pause: 13 samples (0.52 s) still before its first move
    r"action: \d+% of episode \d+ is consecutive identical actions \(frozen\)",
    r"\d+/\d+ episode\(s\) flagged",
    r"Episode \d+: \d+% of action frozen \(consecutive identical\)",
    # the expert strokes at one height: the pipette's z changes in under 20 % of the ticks
    r"observation\.state\[5\]: stuck/static in \d+/\d+ episodes .*",
    r"action\[2\]: stuck/static in \d+/\d+ episodes .*",
]


def doctor():
    exe = shutil.which("lerobot-doctor") or str(Path(sys.executable).parent / "lerobot-doctor")
    return exe


@pytest.fixture(scope="module")
def dataset(cli, tmp_path_factory):
    root = tmp_path_factory.mktemp("lerobot-tools")
    demos, ds = root / "demos", root / "ds"
    subprocess.run([cli, "demo", "--out", str(demos)], check=True, capture_output=True)
    subprocess.run(
        [cli, "export", "--format", "lerobot", "--demos", str(demos), "--out", str(ds), "--images"],
        check=True, capture_output=True,
    )
    return ds


def test_lerobot_dataset_loads_a_fresh_export(dataset):
    info = json.loads((dataset / "meta" / "info.json").read_text())
    ds = LeRobotDataset("local/microassist", root=dataset)
    assert ds.num_frames == info["total_frames"] and ds.num_episodes == info["total_episodes"]
    item = ds[0]
    assert item["observation.state"].dtype == torch.float32 and item["observation.state"].shape == (6,)
    assert item["action"].dtype == torch.float32 and item["action"].shape == (3,)
    img = item["observation.images.microscope"]
    assert img.shape == (3, 96, 96) and img.dtype == torch.float32
    assert 0.0 <= float(img.min()) < float(img.max()) <= 1.0
    assert torch.equal(img[0], img[1]) and torch.equal(img[1], img[2])
    assert item["task"] == "rotate the oocyte until its polar body is at 12 or 6 o'clock"
    # every normalised feature has non-degenerate stats
    for key in ("observation.state", "action", "observation.images.microscope"):
        assert (torch.as_tensor(ds.meta.stats[key]["std"]) > 1e-8).all(), key
    # an action chunk as ACT / diffusion ask for it, through a DataLoader
    fps = info["fps"]
    chunked = LeRobotDataset(
        "local/microassist", root=dataset,
        delta_timestamps={"action": [k / fps for k in range(16)], "observation.images.microscope": [0.0]},
    )
    batch = next(iter(torch.utils.data.DataLoader(chunked, batch_size=8, shuffle=False)))
    assert batch["action"].shape == (8, 16, 3)
    assert batch["observation.images.microscope"].shape == (8, 1, 3, 96, 96)


def test_lerobot_doctor_ci_finds_no_fail_and_only_documented_warns(dataset):
    r = subprocess.run([doctor(), "check", str(dataset), "--ci"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    assert report["summary"]["FAIL"] == 0, report["summary"]
    warns = [
        m["message"] for c in report["checks"] for m in c["messages"] if m["severity"] == "WARN"
    ]
    undocumented = [w for w in warns if not any(re.fullmatch(p, w) for p in DOCUMENTED_WARNS)]
    assert not undocumented, undocumented


@pytest.mark.parametrize("policy", ["act", "diffusion"])
def test_lerobot_doctor_gate_passes_with_microscope_frames(dataset, policy):
    r = subprocess.run(
        [doctor(), "gate", str(dataset), "--policy", policy, "--json"], capture_output=True, text=True
    )
    gate = json.loads(r.stdout)
    assert r.returncode == 0 and gate["passed"] and not gate["blockers"], gate

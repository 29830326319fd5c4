"""Three training steps of LeRobot's ACT and diffusion policies on a microassist LeRobot export
with microscope frames: that the dataset is not only accepted by lerobot-doctor's gate but
trains (finite, falling-or-noisy losses) with the policies' own normalisation from stats.json.
Checked with lerobot 0.4.4 on CPU (the tools venv, python/ci.sh's requirements-tools.txt).

    microassist demo --out demos
    microassist export --format lerobot --demos demos --out ds --images
    python python/examples/lerobot_policy_step.py ds

No pretrained backbone (nothing is downloaded); diffusion with 10 noise steps to keep it short.
"""

import sys
import time

import torch
from lerobot.configs.types import FeatureType
from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata
from lerobot.datasets.utils import dataset_to_policy_features
from lerobot.policies.act.configuration_act import ACTConfig
from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig
from lerobot.policies.factory import make_policy, make_pre_post_processors


def main(root):
    torch.manual_seed(0)
    meta = LeRobotDatasetMetadata("local/microassist", root=root)
    feats = dataset_to_policy_features(meta.features)
    out = {k: f for k, f in feats.items() if f.type is FeatureType.ACTION}
    inp = {k: feats[k] for k in ("observation.state", "observation.images.microscope")}
    configs = {
        "act": ACTConfig(
            input_features=inp, output_features=out, chunk_size=20, n_action_steps=20,
            pretrained_backbone_weights=None, device="cpu",
        ),
        "diffusion": DiffusionConfig(
            input_features=inp, output_features=out, horizon=16, n_action_steps=8,
            crop_shape=(84, 84), num_train_timesteps=10, device="cpu",
        ),
    }
    for name, cfg in configs.items():
        t = time.time()
        policy = make_policy(cfg, ds_meta=meta)
        pre, _ = make_pre_post_processors(cfg, dataset_stats=meta.stats)
        dt = {"action": [i / meta.fps for i in cfg.action_delta_indices]}
        if cfg.observation_delta_indices is not None:
            dt.update({k: [i / meta.fps for i in cfg.observation_delta_indices] for k in inp})
        ds = LeRobotDataset("local/microassist", root=root, delta_timestamps=dt)
        batch = pre(next(iter(torch.utils.data.DataLoader(ds, batch_size=4, shuffle=True))))
        opt = torch.optim.Adam(policy.parameters(), 1e-4)
        losses = []
        for _ in range(3):
            loss, _ = policy.forward(batch)
            opt.zero_grad()
            loss.backward()
            opt.step()
            losses.append(loss.item())
        assert all(torch.isfinite(torch.tensor(losses))), (name, losses)
        print(f"{name}: losses {[round(v, 3) for v in losses]}, {time.time() - t:.0f} s")


if __name__ == "__main__":
    main(sys.argv[1])

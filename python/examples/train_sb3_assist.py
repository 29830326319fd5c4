"""Train an assistance policy with stable-baselines3 (PPO) on Assist-v0 and compare it with zero
assistance and the paper's (c) on the env's reward and on P_c, over several training seeds;
then run the trained policy through `microassist.bench` as the condition ``external``.

    python examples/train_sb3_assist.py [--seeds 0 1 2] [--timesteps 300000] [--out rl-out]
    python examples/train_sb3_assist.py --smoke          # CI: a few thousand steps, tiny eval

Needs the tools venv (python/requirements-tools.txt: stable-baselines3, torch; matplotlib for
the PNG learning curve). The agent sees only what the benchmark's external policy sees (no
reference condition): the pipette's offsets to the nearest ideal point, the tracked cell top
and the holding pipette (µm, scaled), and the time. Its action is ``normalize_actions=True``
with ``action_bound_um=BOUND`` (A(t) = BOUND · a, µm). Each training episode draws a novice
(A-F) and one of the paper's start heights; the evaluation runs every novice at every height
on held-out seeds, and zero assistance and (c) on the same tasks (common random numbers).
Writes OUT/results.json, OUT/results.md, OUT/learning_curve.csv (+ .png), OUT/policy_seed*.zip
and, unless --no-bench, OUT/bench/report.md.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import microassist

#: The A(t) bound, µm: the force saturates at ‖A‖ = 10 µm (eq. 6, d3), twice that leaves the
#: display room to point past it.
BOUND_UM = 20.0
#: The paper's start heights over the cell top, µm.
HEIGHTS_UM = (0.0, 150.0, -150.0, 300.0, -300.0)
NOVICES = ("A", "B", "C", "D", "E", "F")
#: Held-out evaluation seeds start here (training episodes draw theirs below it).
EVAL_SEED0 = 1_000_000


def features(obs):
    """The policy's input from an Assist-v0 observation (or the benchmark's): offsets from the
    pipette to the nearest ideal point (/50 µm), the cell top (/100 µm) and the holding pipette
    (/200 µm), and t/120 s. Scales: the ideal points' spread (d2 = 30 µm), the start heights
    (up to 300 µm), the pipettes' gap (about 200 µm) and the time limit."""
    p = np.asarray(obs["pipette_um"], dtype=np.float64)
    return np.concatenate(
        [
            (np.asarray(obs["nearest_ideal_um"]) - p) / 50.0,
            (np.asarray(obs["cell_top_um"]) - p) / 100.0,
            (np.asarray(obs["holding_um"]) - p) / 200.0,
            np.asarray(obs["t_s"], dtype=np.float64) / 120.0,
        ]
    ).astype(np.float32)


class Features(gym.ObservationWrapper):
    """Assist-v0 with `features` as a flat float32 observation."""

    def __init__(self, env):
        super().__init__(env)
        self.observation_space = gym.spaces.Box(-100.0, 100.0, shape=(10,), dtype=np.float32)

    def observation(self, observation):
        return np.clip(features(observation), -100.0, 100.0)


class Tasks(gym.Env):
    """Assist-v0 whose every reset draws a novice and a start height (from its own RNG)."""

    metadata = {"render_modes": []}

    def __init__(self, models, time_limit_s=120.0):
        self.envs = {
            op: Features(
                gym.make(
                    "microassist/Assist-v0",
                    operator=op,
                    models=models,
                    normalize_actions=True,
                    action_bound_um=BOUND_UM,
                    time_limit_s=time_limit_s,
                )
            )
            for op in NOVICES
        }
        first = self.envs[NOVICES[0]]
        self.observation_space = first.observation_space
        self.action_space = first.action_space
        self.env = first

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        op = NOVICES[self.np_random.integers(len(NOVICES))]
        height = HEIGHTS_UM[self.np_random.integers(len(HEIGHTS_UM))]
        self.env = self.envs[op]
        episode_seed = int(self.np_random.integers(EVAL_SEED0))
        return self.env.reset(seed=episode_seed, options={"initial_height_um": height})

    def step(self, action):
        return self.env.step(action)


def eval_tasks(reps):
    """(novice, height, seed) of the evaluation: every novice at every height, `reps` times."""
    return [
        (op, h, EVAL_SEED0 + 100 * r + i)
        for r in range(reps)
        for i, (op, h) in enumerate((op, h) for op in NOVICES for h in HEIGHTS_UM)
    ]


def run_episode(models, task, act):
    """One evaluation episode; ``act(obs, info) -> A(t)`` in µm. Returns the env's return and
    the episode's collisions, attempts and completion time."""
    op, h, seed = task
    env = gym.make(
        "microassist/Assist-v0", operator=op, condition="c", models=models, initial_height_um=h
    )
    obs, info = env.reset(seed=seed)
    ret = 0.0
    while True:
        obs, r, term, trunc, info = env.step(act(obs, info))
        ret += r
        if term or trunc:
            m = info["metrics"]
            return ret, m["collisions"], m["attempts"], m["completion_time_s"]


def sb3_policy(path):
    """The trained policy as the benchmark's ``policy(obs) -> A(t)`` (µm)."""
    from stable_baselines3 import PPO

    model = PPO.load(path, device="cpu")

    def policy(obs):
        a, _ = model.predict(features(obs), deterministic=True)
        return BOUND_UM * np.clip(np.asarray(a, dtype=np.float64), -1.0, 1.0)

    return policy


def evaluate(models, tasks, act):
    return [run_episode(models, t, act) for t in tasks]


def train_one(job):
    """Trains one seed (a worker process: one torch thread), evaluates it; returns its
    numbers and learning curve."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    torch.set_num_threads(1)
    seed, args, models = job["seed"], job["args"], job["models"]
    out = Path(args["out"])
    t0, c0 = time.time(), time.process_time()

    def make(rank):
        def thunk():
            env = Monitor(Tasks(models))
            env.reset(seed=seed * 1000 + rank)
            return env

        return thunk

    venv = DummyVecEnv([make(i) for i in range(args["n_envs"])])
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=args["n_steps"],
        batch_size=256,
        n_epochs=5,
        gamma=0.998,
        gae_lambda=0.95,
        learning_rate=3e-4,
        ent_coef=0.0,
        policy_kwargs=dict(net_arch=[64, 64], log_std_init=-1.0),
        seed=seed,
        device="cpu",
        verbose=0,
    )
    model.learn(total_timesteps=args["timesteps"])
    path = out / f"policy_seed{seed}.zip"
    model.save(path)
    curve = []
    for i, env in enumerate(venv.envs):
        steps = 0
        for r, n in zip(env.get_episode_rewards(), env.get_episode_lengths()):
            steps += n
            curve.append((seed, i, steps * args["n_envs"], r))
    train_wall, train_cpu = time.time() - t0, time.process_time() - c0
    policy = sb3_policy(path)
    episodes = evaluate(models, eval_tasks(args["eval_reps"]), lambda o, i: policy(o))
    return dict(
        seed=seed,
        episodes=episodes,
        curve=curve,
        train_wall_s=train_wall,
        train_cpu_s=train_cpu,
        path=str(path),
    )


def summary(episodes):
    ret = np.array([e[0] for e in episodes])
    col = sum(e[1] for e in episodes)
    att = sum(e[2] for e in episodes)
    return dict(
        reward=float(ret.mean()),
        p_c=col / att if att else 0.0,
        completion_time_s=float(np.mean([e[3] for e in episodes])),
        episodes=len(episodes),
    )


def t95(n):
    """Two-sided 95 % Student t quantile for n - 1 degrees of freedom (n ≤ 10; else 1.96)."""
    table = {2: 12.706, 3: 4.303, 4: 3.182, 5: 2.776, 6: 2.571, 7: 2.447, 8: 2.365, 9: 2.306, 10: 2.262}
    return table.get(n, 1.96)


def interval(values):
    v = np.asarray(values, dtype=np.float64)
    if len(v) < 2:
        return float(v.mean()), float("nan")
    return float(v.mean()), float(t95(len(v)) * v.std(ddof=1) / math.sqrt(len(v)))


def bootstrap(episodes, key, n=2000, seed=0):
    """95 % bootstrap interval (half-width) of a baseline's mean reward or pooled P_c over its
    evaluation episodes."""
    rng = np.random.default_rng(seed)
    idx = rng.integers(len(episodes), size=(n, len(episodes)))
    e = np.array([(x[0], x[1], x[2]) for x in episodes], dtype=np.float64)
    if key == "reward":
        stats = e[idx, 0].mean(axis=1)
    else:
        stats = e[idx, 1].sum(axis=1) / np.maximum(e[idx, 2].sum(axis=1), 1)
    lo, hi = np.percentile(stats, [2.5, 97.5])
    return float((hi - lo) / 2)


def bench_scenario(out, smoke):
    """A scenario for the benchmark run: CI's regression scenario (six novices, five heights,
    twice; (a), (b), (c); 180 tasks and 60 of ``external``), or one task of it for --smoke."""
    here = Path(__file__).resolve().parents[2]
    text = (here / "scenarios" / "ci-regression.toml").read_text()
    # the novices' tasks only: no sensitivity runs and no reference operators (their extra
    # thousands of runs would each call the Python policy every tick)
    text = text.replace(
        'operators = ["A", "B", "C", "D", "E", "F"]',
        'operators = ["A", "B", "C", "D", "E", "F"]\nsensitivity = false\ncontroller_alone = false',
    )
    if smoke:
        text = text.replace('operators = ["A", "B", "C", "D", "E", "F"]', 'operators = ["B"]')
        text = text.replace("initial_heights_um = [0.0, 150.0, -150.0, 300.0, -300.0]", "initial_heights_um = [150.0]")
        text = text.replace("repetitions = 2", "repetitions = 1")
    path = out / "bench-scenario.toml"
    path.write_text(text)
    return path


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--timesteps", type=int, default=300_000, help="per seed")
    p.add_argument("--n-envs", type=int, default=4)
    p.add_argument("--n-steps", type=int, default=512, help="PPO rollout per env")
    p.add_argument("--eval-reps", type=int, default=2, help="evaluation: novices × heights × this")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="seeds trained at once")
    p.add_argument("--models", default="trained", help="models directory ('trained': the default)")
    p.add_argument("--out", default="rl-out")
    p.add_argument("--no-bench", action="store_true")
    p.add_argument("--smoke", action="store_true", help="CI: 2048 steps, 1 seed, one eval pass")
    a = p.parse_args(argv)
    if a.smoke:
        a.seeds, a.timesteps, a.n_envs, a.n_steps, a.eval_reps = [0], 1024, 2, 256, 0
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    models = microassist.models_argument(a.models)
    t0, c0 = time.time(), time.process_time()
    tasks = eval_tasks(a.eval_reps) if a.eval_reps else eval_tasks(1)[:3]
    args = dict(
        out=str(out), timesteps=a.timesteps, n_envs=a.n_envs, n_steps=a.n_steps,
        eval_reps=a.eval_reps,
    )
    if a.smoke:
        args["eval_reps"] = 0
    jobs = [dict(seed=s, args=args, models=models) for s in a.seeds]
    ctx = mp.get_context("spawn")
    with ctx.Pool(min(a.jobs, len(jobs))) as pool:
        trained = pool.map(train_one, jobs)
    if a.smoke:
        # eval_reps = 0: evaluate the three policies on the first three tasks only
        for t in trained:
            pol = sb3_policy(t["path"])
            t["episodes"] = evaluate(models, tasks, lambda o, i: pol(o))
    zero = evaluate(models, tasks, lambda o, i: np.zeros(3))
    c = evaluate(models, tasks, lambda o, i: i["reference_assistance_um"])
    per_seed = [summary(t["episodes"]) for t in trained]
    res = {
        "budget": dict(
            seeds=a.seeds, timesteps_per_seed=a.timesteps, n_envs=a.n_envs, jobs=a.jobs,
            eval_episodes=len(tasks), bound_um=BOUND_UM,
        ),
        "zero": dict(summary(zero), reward_ci95=bootstrap(zero, "reward"), p_c_ci95=bootstrap(zero, "p_c")),
        "c": dict(summary(c), reward_ci95=bootstrap(c, "reward"), p_c_ci95=bootstrap(c, "p_c")),
        "ppo_per_seed": per_seed,
        "train_wall_s": [t["train_wall_s"] for t in trained],
        "train_cpu_s": [t["train_cpu_s"] for t in trained],
    }
    rm, rh = interval([s["reward"] for s in per_seed])
    pm, ph = interval([s["p_c"] for s in per_seed])
    tm, th = interval([s["completion_time_s"] for s in per_seed])
    res["ppo"] = dict(reward=rm, reward_ci95=rh, p_c=pm, p_c_ci95=ph, completion_time_s=tm)
    with open(out / "learning_curve.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["seed", "env", "timesteps", "episode_reward"])
        for t in trained:
            w.writerows(t["curve"])
    plot_curve(trained, out, res)
    if not a.no_bench:
        policy = sb3_policy(trained[0]["path"])
        b = microassist.bench(bench_scenario(out, a.smoke), out / "bench", policy=policy, models=models)
        res["bench"] = dict(out=str(b["out"]), episodes=b["episodes"], wall_s=b["wall_s"])
    res["wall_s"] = time.time() - t0
    res["cpu_s_main"] = time.process_time() - c0
    (out / "results.json").write_text(json.dumps(res, indent=2) + "\n")
    (out / "results.md").write_text(table(res))
    print(table(res))
    return res


def plot_curve(trained, out, res):
    """The learning curve: each seed's episode returns against timesteps (moving mean of 20),
    with zero assistance's and (c)'s evaluation means as lines. PNG when matplotlib is there."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for t in trained:
        c = sorted(t["curve"], key=lambda x: x[2])
        if not c:
            continue
        x = np.array([v[2] for v in c])
        y = np.array([v[3] for v in c])
        k = min(20, len(y))
        ym = np.convolve(y, np.ones(k) / k, mode="valid")
        ax.plot(x[k - 1 :], ym, label=f"PPO seed {t['seed']}")
    ax.axhline(res["zero"]["reward"], color="grey", ls="--", label="zero assistance (eval)")
    ax.axhline(res["c"]["reward"], color="k", ls=":", label="(c) GMM+LSTM (eval)")
    ax.set_xlabel("timesteps (all envs of the seed)")
    ax.set_ylabel("episode return")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "learning_curve.png", dpi=120)


def table(res):
    z, c, p = res["zero"], res["c"], res["ppo"]
    lines = [
        "| policy | env reward (mean/episode) | P_c (collisions/attempts) | completion time, s |",
        "|---|---|---|---|",
        f"| zero assistance | {z['reward']:.2f} ± {z['reward_ci95']:.2f} | {z['p_c']:.3f} ± {z['p_c_ci95']:.3f} | {z['completion_time_s']:.1f} |",
        f"| (c) GMM+LSTM | {c['reward']:.2f} ± {c['reward_ci95']:.2f} | {c['p_c']:.3f} ± {c['p_c_ci95']:.3f} | {c['completion_time_s']:.1f} |",
        f"| PPO ({len(res['ppo_per_seed'])} seeds) | {p['reward']:.2f} ± {p['reward_ci95']:.2f} | {p['p_c']:.3f} ± {p['p_c_ci95']:.3f} | {p['completion_time_s']:.1f} |",
        "",
        "± : 95 % intervals — PPO: Student t over the training seeds' means; baselines: bootstrap over the evaluation episodes.",
        f"Per seed: " + "; ".join(f"reward {s['reward']:.2f}, P_c {s['p_c']:.3f}" for s in res["ppo_per_seed"]),
        f"Training wall per seed, s: {', '.join(f'{w:.0f}' for w in res['train_wall_s'])}; CPU s: {', '.join(f'{w:.0f}' for w in res['train_cpu_s'])}",
    ]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(0 if main() else 1)

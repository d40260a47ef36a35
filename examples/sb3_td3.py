"""Stable-Baselines3's TD3 on hrlnav's flat task, through ``hrlnav.sb3.VecEnv``.

    python examples/sb3_td3.py --world rooms --envs 8 --steps 100000 --out results/sb3-td3/rooms
    python examples/sb3_td3.py --observation latent --steps 40960 --out results/sb3-td3/rooms-latent

With ``--observation raw`` the policy is SB3's ``MultiInputPolicy`` over the far grid,
flattened (2 x 64 x 64 floats), and the executed velocity: the flat agent's inputs without
our VAE. With ``--observation latent`` it is an ``MlpPolicy`` over exactly our flat agent's
input (``hrlnav.VectorEnv(observation="latent")``: the shipped far VAE's latent, the measured
velocity and the last command, encoded in Rust), so that the two trainers differ only in
their code. Everything else is SB3's TD3 defaults but the learning start (10,000 transitions, as
our flat trainer's), the network ([256, 256], ours) and the replay (50,000 transitions: SB3
keeps each transition's two far grids, 64 KiB, so its default million would need 61 GiB). Writes ``curve.csv`` (env steps, wall
seconds, success rate and mean return over the episodes since the last row) and
``eval.json`` (success over ``--eval-trials`` fresh worlds from ``--eval-seed``, the first
episode of each env) into ``--out``.
"""

import argparse
import csv
import json
import os
import pathlib
import time

import numpy as np
from stable_baselines3 import TD3
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import NormalActionNoise

import hrlnav
from hrlnav.sb3 import VecEnv

KEYS = ("far", "velocity")


class Curve(BaseCallback):
    """One row per ``every`` env steps: success and return of the episodes that ended since."""

    def __init__(self, path: pathlib.Path, every: int, started: float):
        super().__init__()
        self.path, self.every, self.started = path, every, started
        self.rows, self.window, self.next_row = [], [], every

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            if "terminal_observation" in info:
                self.window.append((info["is_success"], info["return"]))
        if self.num_timesteps >= self.next_row:
            self.next_row += self.every
            success = float(np.mean([s for s, _ in self.window])) if self.window else float("nan")
            ret = float(np.mean([r for _, r in self.window])) if self.window else float("nan")
            self.rows.append((self.num_timesteps, time.perf_counter() - self.started, len(self.window), success, ret))
            self.window = []
            write_rows(self.path, self.rows)
            print(f"step {self.num_timesteps}: success {success:.3f}, return {ret:.2f}, {time.perf_counter() - self.started:.0f} s", flush=True)
        return True


def write_rows(path: pathlib.Path, rows) -> None:
    tmp = path.with_suffix(".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["step", "wall_s", "episodes", "success_rate", "mean_return"])
        w.writerows(rows)
    os.replace(tmp, path)


def evaluate(model, world: str, trials: int, seed: int, observation: str) -> dict:
    """The deterministic policy's first episode in each of ``trials`` envs seeded from ``seed``."""
    envs = hrlnav.VectorEnv(trials, world=world, backend="cpu", observation=observation)
    obs, _ = envs.reset(seed=seed)
    done = [None] * trials
    while any(d is None for d in done):
        action, _ = model.predict(obs if observation == "latent" else {k: obs[k] for k in KEYS}, deterministic=True)
        obs, _, _, _, infos = envs.step(action)
        for i in np.flatnonzero(infos.get("_success", np.zeros(trials, bool))):
            if done[i] is None:
                done[i] = (bool(infos["success"][i]), bool(infos["collision"][i]))
    return {"trials": trials, "seed": seed, "success": float(np.mean([s for s, _ in done])), "collision": float(np.mean([c for _, c in done]))}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--world", default="rooms")
    p.add_argument("--envs", type=int, default=8)
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--log-every", type=int, default=5000)
    p.add_argument("--observation", choices=("raw", "latent"), default="raw")
    p.add_argument("--buffer", type=int, default=50_000, help="transitions (a far grid is 32 KiB, stored twice)")
    p.add_argument("--eval-trials", type=int, default=200)
    p.add_argument("--eval-seed", type=int, default=2_000_000, help="validation seeds by default (the table's are 1000000...)")
    p.add_argument("--out", required=True)
    args = p.parse_args()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    latent = args.observation == "latent"
    venv = VecEnv(args.envs, world=args.world, seed=args.seed, backend="cpu", keys=None if latent else KEYS, observation=args.observation)
    noise = NormalActionNoise(np.zeros(2), 0.1 * np.ones(2))
    model = TD3(
        "MlpPolicy" if latent else "MultiInputPolicy",
        venv,
        action_noise=noise,
        learning_starts=10_000,
        buffer_size=args.buffer,
        policy_kwargs={"net_arch": [256, 256]},
        seed=args.seed,
        verbose=0,
    )
    started = time.perf_counter()
    model.learn(total_timesteps=args.steps, callback=Curve(out / "curve.csv", args.log_every, started))
    wall = time.perf_counter() - started
    result = {"agent": "sb3-td3", "observation": args.observation, "world": args.world, "envs": args.envs, "steps": args.steps, "train_wall_s": wall}
    result.update(evaluate(model, args.world, args.eval_trials, args.eval_seed, args.observation))
    (out / "eval.json").write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result))


if __name__ == "__main__":
    main()

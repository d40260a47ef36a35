"""Env steps per second of ``hrlnav.VectorEnv`` with ``observation="raw"`` (the simulator's
arrays, views of its buffers) against ``"latent"`` (the paper's features, encoded in Rust by
the frozen VAEs) and ``latents="far+near"``, on the CPU backend, random actions, one thread of
encoding. The modes alternate over ``--rounds`` so that a noisy machine hits them alike; the
median round is reported.

    python examples/observation_throughput.py --envs 64 --steps 200 --rounds 3
"""

import argparse
import json
import statistics
import time

import numpy as np

import hrlnav

MODES = {"raw": {}, "latent": {"observation": "latent"}, "latent far+near": {"observation": "latent", "latents": "far+near"}}


def steps_per_second(envs: hrlnav.VectorEnv, steps: int) -> float:
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps, envs.num_envs, 2)).astype(np.float32)
    envs.reset(seed=0)
    started = time.perf_counter()
    for a in actions:
        envs.step(a)
    return steps * envs.num_envs / (time.perf_counter() - started)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--world", default="rooms")
    p.add_argument("--envs", type=int, default=64)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--rounds", type=int, default=3)
    args = p.parse_args()
    envs = {name: hrlnav.VectorEnv(args.envs, world=args.world, backend="cpu", **kw) for name, kw in MODES.items()}
    rounds = {name: [] for name in MODES}
    for _ in range(args.rounds):
        for name, env in envs.items():
            rounds[name].append(steps_per_second(env, args.steps))
    median = {name: statistics.median(r) for name, r in rounds.items()}
    print(json.dumps({"world": args.world, "envs": args.envs, "steps": args.steps, "env_steps_per_s": median,
                      "latent_over_raw": median["latent"] / median["raw"], "rounds": rounds}, indent=1))


if __name__ == "__main__":
    main()

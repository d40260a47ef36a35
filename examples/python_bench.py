"""Env steps per second through Python against `hrlnav bench`, at the same settings, in one
command (and JaxNav's, when its peer environment is given).

    python examples/python_bench.py [--envs 1024] [--steps 100] [--world mazes] [--backend cpu]
        [--jaxnav-python /path/to/.peers/bin/python]

Alternates the two (CLI, Python, CLI, Python, ...) and prints one JSON line: each rate's
median and their ratio. The Python side steps `hrlnav.VectorEnv` with uniform random
actions drawn beforehand (the CLI's random walker draws its own), observations on the host.
"""

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import time

import numpy as np

import hrlnav

ROOT = pathlib.Path(__file__).resolve().parents[1]
# The CLI `cargo build --release` made (HRLNAV_BIN, or under CARGO_TARGET_DIR when it is set).
HRLNAV_BIN = os.environ.get("HRLNAV_BIN") or str(pathlib.Path(os.environ.get("CARGO_TARGET_DIR") or ROOT / "target") / "release" / "hrlnav")


def cli_rate(args) -> float:
    cmd = [args.hrlnav, "bench", "--env", args.world, "--envs", str(args.envs), "--steps", str(args.steps), "--backend", args.backend, "--json"]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out)["env_steps_per_sec"]


def python_rate(envs, args) -> float:
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (args.steps, args.envs, 2)).astype(np.float32)
    envs.reset(seed=0)
    for k in range(10):  # warm-up, as the CLI's bench
        envs.step(actions[k])
    t0 = time.perf_counter()
    for k in range(args.steps):
        envs.step(actions[k])
    return args.envs * args.steps / (time.perf_counter() - t0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--envs", type=int, default=1024)
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--world", default="mazes")
    p.add_argument("--backend", default="cpu")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--autoreset-mode", default="next_step")
    p.add_argument("--hrlnav", default=HRLNAV_BIN, help="the CLI binary")
    p.add_argument("--jaxnav-python", help="a Python with jax and jaxmarl (../shared/peers/README.md)")
    args = p.parse_args()
    envs = hrlnav.VectorEnv(args.envs, world=args.world, backend=args.backend, autoreset_mode=args.autoreset_mode)
    cli, py = [], []
    for _ in range(args.rounds):
        cli.append(cli_rate(args))
        py.append(python_rate(envs, args))
    result = {
        "envs": args.envs,
        "steps": args.steps,
        "world": args.world,
        "backend": envs.backend,
        "autoreset_mode": args.autoreset_mode,
        "cli_env_steps_per_sec": statistics.median(cli),
        "python_env_steps_per_sec": statistics.median(py),
        "python_over_cli": statistics.median(py) / statistics.median(cli),
    }
    if args.jaxnav_python:
        peer = ROOT.parent / "shared" / "peers" / "jaxnav_bench.py"
        cmd = [args.jaxnav_python, str(peer), str(args.envs), str(args.steps), str(envs.single_observation_space["ranges"].shape[0]), "10.0"]
        jax = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.strip().splitlines()[-1])
        result["jaxnav_env_steps_per_sec"] = jax["env_steps_per_sec"]
        result["python_over_jaxnav"] = result["python_env_steps_per_sec"] / jax["env_steps_per_sec"]
    print(json.dumps(result))


if __name__ == "__main__":
    sys.exit(main())

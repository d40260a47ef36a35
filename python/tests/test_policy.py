"""hrlnav.Policy: a committed agent acts from Python with the CLI's results."""

import json
import subprocess

import numpy as np

import hrlnav
from conftest import BACKEND

TRIALS, SEED = 4, 1000000


def first_episodes(policy, world, seed, n):
    """Each env's first episode's info, driving every env with ``policy``."""
    envs = hrlnav.VectorEnv(n, world=world, config=policy.config, backend=BACKEND)
    obs, _ = envs.reset(seed=seed)
    done = [None] * n
    while any(d is None for d in done):
        obs, _, _, _, infos = envs.step(policy.act(obs, envs.episode_start))
        for i in np.flatnonzero(infos.get("_success", np.zeros(n, bool))):
            if done[i] is None:
                done[i] = {k: infos[k][i] for k in ("success", "steps", "path_length")}
    return done


def test_a_committed_hierarchy_acts_from_python_as_in_hrlnav_eval(root, hrlnav_bin):
    run = root / "results" / "hrl" / "rooms"
    policy = hrlnav.Policy.load(str(run))
    assert policy.agent == "hrl"
    episodes = first_episodes(policy, "rooms", SEED, TRIALS)
    cli = [hrlnav_bin, "eval", "--agent", "hrl", "--run", str(run), "--trials", str(TRIALS)]
    out = subprocess.run(cli + ["--envs", str(TRIALS), "--seed", str(SEED), "--backend", BACKEND, "--json"], check=True, capture_output=True, text=True)
    summary = json.loads(out.stdout)
    assert np.mean([e["success"] for e in episodes]) == summary["success"]
    assert abs(np.mean([e["steps"] for e in episodes]) - summary["mean_steps"]) < 1e-6 * summary["mean_steps"]


def test_a_policy_of_a_folder_that_is_no_run_says_so(tmp_path):
    import pytest

    with pytest.raises(ValueError, match="config.toml"):
        hrlnav.Policy.load(str(tmp_path))

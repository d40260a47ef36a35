"""``observation="latent"``: the paper's features, encoded in Rust, are the flat agent's input;
and bad input through Python is a ValueError that names the argument."""

import tomllib

import gymnasium
import numpy as np
import pytest

import hrlnav
from conftest import BACKEND


def lockstep(world: str, steps: int, **latent_kwargs):
    """A raw and a latent VectorEnv of the same worlds, stepped with the same actions: the
    pairs of (raw dict, latent array) after each step."""
    raw = hrlnav.VectorEnv(4, world=world, backend=BACKEND, copy=True)
    lat = hrlnav.VectorEnv(4, world=world, backend=BACKEND, observation="latent", **latent_kwargs)
    pairs = [(raw.reset(seed=7)[0], lat.reset(seed=7)[0])]
    rng = np.random.default_rng(0)
    for _ in range(steps):
        a = rng.uniform(-1, 1, (4, 2)).astype(np.float32)
        pairs.append((raw.step(a)[0], lat.step(a)[0]))
    return raw, lat, pairs


def test_the_latent_observation_is_the_flat_agents_input():
    raw, lat, pairs = lockstep("rooms", 6)
    sim = tomllib.loads(raw.config)
    dt, (v_min, v_max, omega_max) = 1.0 / sim["robot"]["control_hz"], raw._sim.limits
    z, z_near = lat._latents.latent_sizes
    assert z > 0 and z_near == 0
    assert lat.single_observation_space.shape == (z + 4,)
    for obs, features in pairs:
        assert features.shape == (4, z + 4) and features.dtype == np.float32
        assert lat.observation_space.contains(features)
        odo, vel = obs["step_odometry"], obs["velocity"]
        expected = np.stack([odo[:, 0] / dt / v_max, odo[:, 2] / dt / omega_max, vel[:, 0] / v_max, vel[:, 1] / omega_max], axis=1)
        np.testing.assert_allclose(features[:, z:], expected, rtol=1e-5, atol=1e-6)
    # The latent follows the grid: rows of different worlds, and of one world over steps, differ.
    assert not np.allclose(pairs[-1][1][0, :z], pairs[-1][1][1, :z])
    assert not np.allclose(pairs[0][1][0, :z], pairs[-1][1][0, :z])


def test_the_near_latent_follows_and_a_runs_encoders_replace_the_shipped_ones(root):
    _, shipped, pairs = lockstep("mazes", 3)
    _, both, both_pairs = lockstep("mazes", 3, latents="far+near")
    z, z_near = both._latents.latent_sizes
    assert z_near > 0 and both.single_observation_space.shape == (z + 4 + z_near,)
    for (_, a), (_, b) in zip(pairs, both_pairs):
        np.testing.assert_array_equal(a, b[:, : z + 4])
    # The paper-design hierarchy in mazes carries its own far VAE, not the shipped one.
    run = root / "results/ablations/hrl-paper-before-text/mazes"
    _, own, own_pairs = lockstep("mazes", 3, encoders=str(run))
    assert own._latents.source == str(run)
    assert not np.allclose(own_pairs[-1][1][:, : own._latents.latent_sizes[0]], pairs[-1][1][:, :z])
    with pytest.raises(ValueError, match="no-such-run"):
        hrlnav.VectorEnv(2, world="rooms", backend=BACKEND, observation="latent", encoders=str(root / "no-such-run"))


def test_same_step_final_observations_and_the_single_env_are_features_too():
    envs = hrlnav.VectorEnv(2, world="rooms", backend=BACKEND, observation="latent", autoreset_mode="same_step")
    envs.reset(seed=3)
    dim = envs.single_observation_space.shape[0]
    for _ in range(500):
        obs, _, terminated, truncated, infos = envs.step(np.array([[1.0, 0.0], [1.0, 0.3]], np.float32))
        assert obs.shape == (2, dim)
        if "final_obs" in infos:
            i = int(np.flatnonzero(infos["_final_obs"])[0])
            assert infos["final_obs"][i].shape == (dim,)
            break
    else:
        pytest.fail("no episode ended in 500 steps of driving straight")
    env = gymnasium.make("hrlnav/Rooms-v0", observation="latent", backend=BACKEND)
    first, _ = env.reset(seed=3)
    assert first.shape == (dim,) and env.observation_space.contains(first)
    assert env.step(np.zeros(2, np.float32))[0].shape == (dim,)
    with pytest.raises(ValueError, match="observation must be one of"):
        hrlnav.VectorEnv(1, world="rooms", backend=BACKEND, observation="grid")
    with pytest.raises(ValueError, match="latents must be far or far"):
        hrlnav.VectorEnv(1, world="rooms", backend=BACKEND, observation="latent", latents="near")
    with pytest.raises(ValueError, match="observation='latent'"):
        hrlnav.VectorEnv(1, world="rooms", backend=BACKEND, encoders="results/flat/rooms")


def test_bad_actions_name_the_argument_and_out_of_range_ones_are_clipped():
    envs = hrlnav.VectorEnv(2, world="rooms", backend=BACKEND, copy=True)
    envs.reset(seed=0)
    for bad, message in [
        (np.array([[np.nan, 0.0], [0.0, 0.0]]), "actions must be finite"),
        (np.array([[np.inf, 0.0], [0.0, 0.0]]), "actions must be finite"),
        (np.zeros((2, 3)), r"actions must be \[2, 2\]"),
        (np.zeros(5), r"actions must be \[2, 2\]"),
        ([["a", "b"], ["c", "d"]], "actions must be numbers"),
    ]:
        with pytest.raises(ValueError, match=message):
            envs.step(bad)
    env = hrlnav.NavEnv("rooms", backend=BACKEND)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must be \[1, 2\]"):
        env.step(np.zeros(3))
    # Clipped to the action space's bounds: 5 drives as 1 does.
    a, b = (hrlnav.VectorEnv(2, world="rooms", backend=BACKEND, copy=True) for _ in range(2))
    a.reset(seed=1), b.reset(seed=1)
    for _ in range(3):
        oa = a.step(np.full((2, 2), 5.0, np.float32))[0]
        ob = b.step(np.full((2, 2), 1.0, np.float32))[0]
    np.testing.assert_array_equal(oa["odometry"], ob["odometry"])
    # A policy's observations must hold N rows throughout.
    policy = hrlnav.Policy.load("results/ablations/flat-lidar-per-transition/mazes")
    obs = envs.reset(seed=0)[0]
    with pytest.raises(ValueError, match="`velocity` must hold 2 values per row"):
        policy.act({**obs, "velocity": obs["velocity"][:1]})

"""hrlnav.VectorEnv: Gymnasium's contract in both autoreset modes, the simulator's figures."""

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import hrlnav
from conftest import BACKEND

# Short episodes, so that a few hundred steps end some of them.
SHORT = {"episode": {"max_steps_mazes": 40, "max_steps_rooms": 40}}


def make(n=4, mode="next_step", **kw):
    return hrlnav.VectorEnv(n, world="rooms", config=SHORT, backend=BACKEND, autoreset_mode=mode, **kw)


def test_spaces_and_metadata():
    envs = make()
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert make(mode="same_step").metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    space = envs.single_observation_space
    assert set(space.spaces) == {"ranges", "hits", "far", "near", "velocity", "odometry", "step_odometry"}
    assert space["far"].shape[0] == 2 and space["far"].shape[1] == space["far"].shape[2]
    assert envs.single_action_space == gymnasium.spaces.Box(-1, 1, (2,), np.float32)
    obs, infos = envs.reset(seed=3)
    assert obs in envs.observation_space and infos == {}
    for _ in range(50):
        obs, reward, terminated, truncated, infos = envs.step(envs.action_space.sample())
        assert obs in envs.observation_space
        assert reward.shape == (4,) and terminated.dtype == np.bool_ and truncated.dtype == np.bool_


def test_reset_seeds_env_i_with_seed_plus_i():
    a, _ = make(n=3).reset(seed=10)
    b, _ = make(n=1).reset(seed=12)
    np.testing.assert_array_equal(a["far"][2], b["far"][0])
    c, _ = make(n=3).reset(seed=10)
    for key in a:
        np.testing.assert_array_equal(a[key], c[key])
    with pytest.raises(ValueError, match="consecutive"):
        make(n=3).reset(seed=[1, 5, 9])


def test_a_wrong_config_field_names_the_field():
    with pytest.raises(ValueError, match="no_such_field"):
        hrlnav.VectorEnv(2, world="rooms", config={"episode": {"no_such_field": 1}}, backend=BACKEND)
    with pytest.raises(ValueError, match="world `moon`"):
        hrlnav.VectorEnv(2, world="moon", backend=BACKEND)


def run_until_an_end(envs, seed=0, steps=400):
    """Steps with full speed ahead until some episode ends: that step's outputs and
    ``episode_start``, then the next step's outputs."""
    envs.reset(seed=seed)
    forward = np.tile(np.array([[1.0, 0.3]], np.float32), (envs.num_envs, 1))
    for _ in range(steps):
        out = envs.step(forward)
        if np.any(out[2] | out[3]):
            return out, envs.episode_start.copy(), envs.step(forward)
    raise AssertionError("no episode ended")


def test_next_step_autoreset_hands_out_the_final_then_the_first_observation():
    envs = make()
    (obs, reward, terminated, truncated, infos), started, after = run_until_an_end(envs)
    ended = np.flatnonzero(terminated | truncated)
    i = ended[0]
    assert infos["_success"][i] and "final_obs" not in infos
    # The final observation is the old episode's: odometry away from its start.
    assert np.any(obs["odometry"][i] != 0) and not started[i]
    obs2, reward2, terminated2, truncated2, _ = after
    # The next step holds that env: its new episode's first observation, nothing earned.
    assert reward2[i] == 0 and not terminated2[i] and not truncated2[i] and envs.episode_start[i]
    np.testing.assert_array_equal(obs2["odometry"][i], 0)
    np.testing.assert_array_equal(obs2["velocity"][i], 0)


def test_same_step_autoreset_puts_the_final_observation_in_infos():
    envs = make(mode="same_step")
    (obs, reward, terminated, truncated, infos), started, _ = run_until_an_end(envs)
    i = np.flatnonzero(terminated | truncated)[0]
    assert infos["_final_obs"][i] and infos["_final_info"][i]
    final = infos["final_obs"][i]
    assert final in envs.single_observation_space
    assert np.any(final["odometry"] != 0)
    np.testing.assert_array_equal(obs["odometry"][i], 0)
    assert started[i]
    info = infos["final_info"]
    assert info["_steps"][i] and info["steps"][i] >= 1
    assert bool(info["timeout"][i]) == bool(truncated[i])


def test_the_two_modes_see_the_same_episodes():
    """Same seed, same actions: next-step's final observations are same-step's."""
    a, b = make(mode="next_step"), make(mode="same_step")
    a.reset(seed=5)
    b.reset(seed=5)
    forward = np.tile(np.array([[1.0, -0.2]], np.float32), (4, 1))
    (oa, ra, ta, ua, _), (ob, rb, tb, ub, ib) = a.step(forward), b.step(forward)
    for _ in range(200):
        if np.any(ta | ua):
            break
        (oa, ra, ta, ua, _), (ob, rb, tb, ub, ib) = a.step(forward), b.step(forward)
    i = np.flatnonzero(ta | ua)[0]
    np.testing.assert_array_equal(ta, tb)
    np.testing.assert_array_equal(ra, rb)
    np.testing.assert_array_equal(oa["ranges"][i], ib["final_obs"][i]["ranges"])


def test_the_vector_env_passes_gymnasiums_passive_checks_silently():
    """Gymnasium's PassiveEnvChecker is a single-env wrapper; its reset check and its
    observation check, on the batched spaces, are what applies to a vector env."""
    from gymnasium.utils.passive_env_checker import check_obs, env_reset_passive_checker

    for mode in ("next_step", "same_step"):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            envs = make(mode=mode)
            env_reset_passive_checker(envs, seed=1)
            for _ in range(60):
                obs, reward, terminated, truncated, infos = envs.step(envs.action_space.sample())
                check_obs(obs, envs.observation_space, "step")
                assert np.all(np.isfinite(reward)) and isinstance(infos, dict)


@pytest.mark.parametrize("name", ["hrlnav/Rooms-v0", "hrlnav/Mazes-v0"])
def test_the_registered_single_envs_pass_check_env(name):
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(name, config=SHORT)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    # gymnasium.make wraps it in the PassiveEnvChecker: a short episode through it warns of nothing.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.reset(seed=0)
        for _ in range(60):
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                env.reset()


def test_make_vec_builds_the_vector_env():
    envs = gymnasium.make_vec("hrlnav/Rooms-v0", num_envs=3, vectorization_mode="vector_entry_point", config=SHORT, backend=BACKEND)
    assert isinstance(envs.unwrapped, hrlnav.VectorEnv) and envs.num_envs == 3
    obs, _ = envs.reset(seed=0)
    assert obs["far"].shape[0] == 3


def test_observations_are_views_valid_until_the_step_after_next():
    envs = make(n=2)
    first, _ = envs.reset(seed=4)
    kept = {k: v.copy() for k, v in first.items()}
    second, *_ = envs.step(np.zeros((2, 2), np.float32))
    for k in ("ranges", "far", "near", "velocity", "step_odometry"):
        np.testing.assert_array_equal(first[k], kept[k])  # one step later: unchanged
    assert not second["far"].flags.owndata
    third, *_ = envs.step(np.ones((2, 2), np.float32))
    # Two steps later the first buffer holds the newest observations.
    assert np.shares_memory(first["far"], third["far"])
    np.testing.assert_array_equal(first["velocity"], third["velocity"])
    assert not np.array_equal(third["velocity"], kept["velocity"])
    copied = make(n=2, copy=True)
    a, _ = copied.reset(seed=4)
    copied.step(np.zeros((2, 2), np.float32))
    copied.step(np.ones((2, 2), np.float32))
    np.testing.assert_array_equal(a["step_odometry"], kept["step_odometry"])
    assert a["far"].flags.owndata

"""hrlnav.sb3.VecEnv: SB3's VecEnv contract, and TD3 runs on it."""

import numpy as np

from conftest import BACKEND

SHORT = {"episode": {"max_steps_mazes": 30}}


def test_the_sb3_vec_env_hands_out_terminal_observations():
    from hrlnav.sb3 import VecEnv

    venv = VecEnv(3, world="mazes", config=SHORT, backend=BACKEND, keys=("far", "velocity"))
    venv.seed(7)
    obs = venv.reset()
    assert set(obs) == {"far", "velocity"} and obs["far"].shape[0] == 3
    forward = np.tile(np.array([[0.5, 0.0]], np.float32), (3, 1))
    for _ in range(40):
        obs, rewards, dones, infos = venv.step(forward)
        if dones.any():
            i = int(np.flatnonzero(dones)[0])
            final = infos[i]["terminal_observation"]
            assert set(final) == {"far", "velocity"} and final["far"].shape == obs["far"].shape[1:]
            assert isinstance(infos[i]["TimeLimit.truncated"], bool) and "is_success" in infos[i]
            break
    else:
        raise AssertionError("no episode ended in 40 steps of 30")


def test_sb3_td3_learns_on_it_for_a_few_steps():
    from stable_baselines3 import TD3

    from hrlnav.sb3 import VecEnv

    venv = VecEnv(2, world="rooms", config={"episode": {"max_steps_rooms": 20}}, backend=BACKEND, keys=("near", "velocity"))
    model = TD3("MultiInputPolicy", venv, learning_starts=20, batch_size=16, buffer_size=500, policy_kwargs={"net_arch": [32]}, seed=0)
    model.learn(total_timesteps=60)
    assert model.num_timesteps >= 60 and model.replay_buffer.size() > 0

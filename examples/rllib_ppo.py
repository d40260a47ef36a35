"""RLlib's PPO on ``hrlnav.VectorEnv``, registered as Gymnasium's vector entry point.

    python examples/rllib_ppo.py [--iterations 3] [--envs 8] [--world rooms]

RLlib builds the env with ``gymnasium.make_vec("hrlnav/Rooms-v0", num_envs,
vectorization_mode="vector_entry_point")``, so one ``hrlnav.VectorEnv`` steps all of an env
runner's worlds in one call (next-step autoreset, which RLlib expects). The Dict observation
is flattened by RLlib's ``FlattenObservations`` connector. Prints each iteration's return.
"""

import argparse
import json

import hrlnav  # noqa: F401  (registers hrlnav/Rooms-v0, hrlnav/Mazes-v0, hrlnav/Lab-v0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--iterations", type=int, default=3)
    p.add_argument("--envs", type=int, default=8)
    p.add_argument("--world", default="rooms")
    p.add_argument("--batch", type=int, default=256)
    args = p.parse_args()

    import ray
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.connectors.env_to_module import FlattenObservations

    ray.init(num_cpus=2, include_dashboard=False)
    config = (
        PPOConfig()
        .environment(f"hrlnav/{args.world.capitalize()}-v0", env_config={"world": args.world, "backend": "cpu"})
        .env_runners(
            num_env_runners=0,
            num_envs_per_env_runner=args.envs,
            gym_env_vectorize_mode="vector_entry_point",
            env_to_module_connector=lambda env, spaces=None, device=None: FlattenObservations(),
        )
        .training(train_batch_size_per_learner=args.batch, minibatch_size=64, num_epochs=1)
        .rl_module(model_config={"fcnet_hiddens": [64, 64]})
    )
    algo = config.build_algo()
    for k in range(args.iterations):
        result = algo.train()
        runners = result.get("env_runners", {})
        num = lambda key: None if runners.get(key) is None else float(runners[key])
        print(json.dumps({"iteration": k + 1, "env_steps": num("num_env_steps_sampled_lifetime"), "episode_return_mean": num("episode_return_mean")}))
    algo.stop()
    ray.shutdown()


if __name__ == "__main__":
    main()

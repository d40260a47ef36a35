#!/usr/bin/env python3
"""The free choices of a paper-design run: every value the paper leaves open (or fixes), read
from the run's own config.toml, beside what the paper says and what HAC's reference code
(Levy et al., github.com/andrew-j-levy/Hierarchical-Actor-Critc-HAC-, its UR5 and ant
four-rooms designs) chose. Prints a markdown table for the run's README.

    python3 scripts/free-choices.py results/hrl-paper/rooms
"""

from __future__ import annotations

import pathlib
import sys
import tomllib

# (dotted field(s), what it is, what the paper says or why ours, HAC's choice). A field whose
# value is a layer's is spelled with {l} and listed per layer.
# Rows every agent's table has, then each agent's own.
SHARED = [
    ("reward.reach, reward.collision", "r_env: target, collision", "\"a greater positive reward … and a smaller penalty\", \"a magnitude above the intrinsic motivation\": no values", "−1 per step, 0 at the goal; no collision term"),
    ("td3.learning_rate", "Adam learning rate, every net", "silent", "1e-3 actor and critic"),
    ("td3.tau, td3.target_noise, td3.target_noise_clip, td3.policy_delay", "TD3's own", "TD3 (Fujimoto et al.'s defaults)", "DDPG-like, no target networks"),
    ("schedule.start_max_geodesic, schedule.increment, schedule.success_threshold, schedule.window, schedule.release_at", "curriculum: first bound, step, threshold over window, release, m", "\"the target is placed closer … in early stages\": no values", "no curriculum"),
    ("train.envs, train.steps", "worlds per step, env steps", "silent (pybullet, one world)", "one env"),
    ("train.collisions_end_episodes", "a collision ends the episode", "\"An episode ends, when … a collision occurs\"", "no collisions"),
]
HRL = [
    ("hrl.subgoals_per_goal, hrl.steps_per_subgoal", "horizons: subgoals per goal, control steps per subgoal", "silent; 0.3 m at 0.5 m/s is 3 steps and 1 m about 4 subgoals (the run's config says why its values)", "H = 10 actions per layer (UR5, ant 3-level)"),
    ("episode.max_steps_rooms, episode.max_steps_mazes, hrl.max_goals", "episode limit: control steps; L3's goals in training", "\"the maximal number of steps for the top layer\", no value; evaluation counts control steps alone, the same limit as every column", "600 (UR5), 700 (ant four rooms) atomic steps"),
    ("hrl.goal_range, hrl.subgoal_range", "goal and subgoal ranges, m", "fixed by the paper: 1 m and 0.3 m", "task bounds (ant: xy within 8 m)"),
    ("hrl.goal_threshold, hrl.subgoal_threshold", "d2, d1: reached within, m", "silent; a full-speed step is 0.1 m (the run's config says why its values)", "ant: 0.4 m end goal, xy and velocity thresholds per subgoal"),
    ("hrl.prog_bonus, hrl.act_reward", "r_prog's bonus on reaching, r_act per m of goal", "\"a greater reward when it is reached\", \"a small reward … correlating with the magnitude of the action\": no values", "none (−1 per step)"),
    ("hrl.l1_speed_weight", "L1 paid to follow L2's target velocity", "L2's velocity is there \"to learn to slow down in narrow passages\"; how L1 follows it is not said", "subgoal velocities count toward reaching (ant: 0.8 threshold)"),
    ("hrl.test_probability, hrl.test_penalty", "subgoal testing: rate, penalty (terminal)", "silent (HAC's mechanism)", "0.3; −H = −10, terminal"),
    ("hrl.issued_beside_hindsight", "issued actions stored beside hindsight ones", "\"these additional interactions\": beside (true)", "replaces the issued action (stored only in a missed test's penalty)"),
    ("hrl.{l}.hindsight_until", "hindsight transitions stop at this running reward", "\"we stop collecting these interactions when a certain reward is reached\": no value (unset: never)", "never switched off"),
    ("hrl.{l}.hidden", "hidden widths", "\"small dense neural networks, consisting of two layers\"", "3 × 64, ReLU"),
    ("td3.gamma, hrl.{l}.gamma", "discount", "fixed by the paper: 0.95", "0.98"),
    ("hrl.{l}.batch_size", "batch", "silent", "1024"),
    ("hrl.{l}.updates_per_vec_step, hrl.{l}.updates_per_transition", "updates per vectorised step / per transition", "silent; many worlds per step (docs/experiments.md)", "40 per layer after each episode"),
    ("hrl.{l}.exploration_noise, hrl.{l}.random_action_probability", "Gaussian noise (fraction of half-range), uniform share", "silent", "atomic 0.1 (UR5) / 0.2 (ant); subgoals 0.03 / 0.2; uniform 0.2 / 0.3"),
    ("hrl.{l}.buffer_size, hrl.{l}.learning_starts", "replay capacity, warm-up", "silent", "up to 1e7, from ~500 episodes' worth; trains from 1024 (ant 250)"),
    ("hrl.p3.hidden, hrl.p3.threshold, hrl.p3.far_latent, hrl.p3.near_latent, hrl.p3.near_cells, hrl.p3.target_sectors", "p3: width, firing probability, inputs", "\"p3 … from the external observation\"; no values", "none (the env says when the goal is reached)"),
] + SHARED
FLAT = [
    ("episode.max_steps_rooms, episode.max_steps_mazes", "episode limit, control steps", "\"the maximal number of timesteps\", no value", "600 / 700 atomic steps"),
    ("flat.act_reward", "r_act per step at full speed", "silent for the flat agent", "none"),
    ("td3.hidden", "hidden widths", "\"small dense neural networks, consisting of two layers\"", "3 × 64"),
    ("td3.gamma", "discount", "fixed by the paper: 0.95", "0.98"),
    ("td3.batch_size, flat.updates_per_vec_step", "batch, updates per vectorised step", "silent", "1024, 40 per episode"),
    ("collect.exploration_noise, collect.buffer_size, collect.learning_starts", "noise, replay, warm-up", "silent", "0.1–0.2; up to 1e7"),
] + SHARED
# L3's learner fields sit under [hrl.l3.learner], or directly under [hrl.l3] in runs written
# before L3's settings were grouped.
LAYERS = {"l1": ["l1"], "l2": ["l2"], "l3": ["l3.learner", "l3"]}


def get(cfg: dict, dotted: str):
    # Runs written before [collect] was split out of [td3] spell its fields there.
    if dotted.startswith("collect.") and get(cfg, "collect") is None:
        dotted = "td3." + dotted[len("collect."):]
    node = cfg
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def show(v) -> str:
    if v is None:
        return "unset"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        # config.toml writes f32s in full: 0.949999988… is 0.95.
        return f"{v:.4g}"
    return str(v).replace("'", "")


def values(cfg: dict, fields: str) -> str:
    out = []
    for f in (x.strip() for x in fields.split(",")):
        if "{l}" in f:
            per = [next((v for v in (get(cfg, f.replace("{l}", p)) for p in LAYERS[k]) if v is not None), None) for k in LAYERS]
            out.append(f.replace(".{l}", "") + " " + " / ".join(show(v) for v in per) + " (L1 / L2 / L3)")
        else:
            out.append(f"{f.split('.')[-1]} {show(get(cfg, f))}")
    return "; ".join(out)


def main() -> None:
    run = pathlib.Path(sys.argv[1])
    with open(run / "config.toml", "rb") as f:
        cfg = tomllib.load(f)
    rows = HRL if cfg.get("agent") == "hrl" else FLAT
    print("| choice | ours (this run's config.toml) | the paper, and why ours | HAC's reference code |")
    print("| --- | --- | --- | --- |")
    for fields, what, paper, hac in rows:
        print(f"| {what} | {values(cfg, fields)} | {paper} | {hac} |")


if __name__ == "__main__":
    main()

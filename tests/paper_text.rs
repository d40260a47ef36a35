//! The paper's text as config knobs (issue "Table 1 like for like", item 2): the top layer's
//! step limit ends training episodes, and the paper-design configs spell the paper's readings.
//! The transitions' own rules (issued beside hindsight, L1's speed term) are tests/hac.rs's.

use hrlnav::config::WorldKind;
use hrlnav::run::RunConfig;
use hrlnav::train::RunTrainer;
use hrlnav::train::hrl::HrlTrainer;
use hrlnav::vae::GridKind;

/// A hierarchy's trainer on the CPU with the shipped encoders.
fn trainer(cfg: RunConfig) -> HrlTrainer {
    let weights = |kind| hrlnav::vae::shipped_weights(kind).to_vec();
    HrlTrainer::new(cfg, weights(GridKind::Far), weights(GridKind::Near), &hrlnav::train::device::TrainDevice::cpu()).unwrap()
}

/// Episodes ended within `vec_steps` of 4 mazes envs, where only the top layer's budget (if
/// any) can end them early: collisions do not, and the step limit is far.
fn episodes_within(vec_steps: usize, max_goals: Option<u32>) -> u64 {
    let limit = max_goals.map(|m| format!("max_goals = {m}\n")).unwrap_or_default();
    let cfg = RunConfig::from_toml_str(
        &format!(
            "agent = \"hrl\"\n[world]\nkind = \"mazes\"\n[episode]\nmax_steps_mazes = 1000\n\
             [train]\nenvs = 4\ncollisions_end_episodes = false\n\
             [hrl]\nsubgoals_per_goal = 2\nsteps_per_subgoal = 2\n{limit}\
             [hrl.l1]\nhidden = [8]\n[hrl.l2]\nhidden = [8]\n[hrl.l3.learner]\nhidden = [8]\n"
        ),
        "t",
    )
    .unwrap();
    assert_eq!(cfg.sim.world.kind, WorldKind::Mazes);
    let mut t = trainer(cfg);
    for _ in 0..vec_steps {
        t.step().unwrap();
    }
    t.episodes
}

#[test]
fn the_top_layers_budget_ends_training_episodes() {
    // A goal spans at most 2 x 2 steps; with one goal an episode, every env ends one episode
    // within 5 steps (the goal's, then the next goal's first), so 20 steps end at least 4 each.
    let cut = episodes_within(20, Some(1));
    assert!(cut >= 16, "{cut} episodes");
    // Without the budget an untrained robot rarely reaches a target in 20 steps.
    let uncut = episodes_within(20, None);
    assert!(uncut < cut / 2, "{uncut} episodes without the budget, {cut} with");
}

#[test]
fn the_paper_design_configs_spell_the_papers_readings() {
    for world in ["rooms", "mazes"] {
        let path = format!("configs/{world}-hrl-paper.toml");
        let cfg = RunConfig::from_toml_str(&std::fs::read_to_string(&path).unwrap(), &path).unwrap();
        let h = &cfg.run.hrl;
        assert!(h.issued_beside_hindsight, "{path}: the paper's hindsight transitions are additional");
        assert!(h.l1_speed_weight > 0.0, "{path}: L1 follows L2's target velocity");
        assert!(cfg.run.td3.gamma == 0.95 && h.learners().iter().all(|l| l.gamma.is_none()), "{path}: the paper's discount");
        let path = format!("configs/{world}-flat-paper.toml");
        let cfg = RunConfig::from_toml_str(&std::fs::read_to_string(&path).unwrap(), &path).unwrap();
        assert_eq!(cfg.run.td3.gamma, 0.95, "{path}: the paper's discount");
    }
}

#[test]
fn hindsight_switches_off_only_once_the_running_reward_has_settled() {
    // A level every reward passes: the switch-off waits for ~1000 transitions (the running
    // mean starts at the first one's reward) and the warm-up, then ends hindsight for good.
    let cfg = RunConfig::from_toml_str(
        "agent = \"hrl\"\n[train]\nenvs = 4\n\
         [hrl.l1]\nhidden = [8]\nhindsight_until = -100.0\nlearning_starts = 0\nupdates_per_transition = 0.0\n\
         [hrl.l2]\nhidden = [8]\n[hrl.l3.learner]\nhidden = [8]\n",
        "t",
    )
    .unwrap();
    let mut t = trainer(cfg);
    for _ in 0..100 {
        t.step().unwrap();
    }
    t.log_row();
    // 400 steps of L1 are fewer than 1000 of its own transitions (its hindsight goals do not
    // count: they reach their relabelled subgoals by construction).
    assert_eq!(t.log.last().map(|r| r.layers[0].hindsight), Some(true));
    for _ in 0..400 {
        t.step().unwrap();
    }
    t.log_row();
    assert_eq!(t.log.last().map(|r| r.layers[0].hindsight), Some(false));
}

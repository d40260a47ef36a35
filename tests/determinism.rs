//! Determinism: for a given seed the CPU simulator, and training the hierarchy on it, are
//! bit-for-bit reproducible, whatever the number of rayon threads.

mod common;

use hrlnav::agent::Policy;
use hrlnav::agent::random::RandomWalker;
use hrlnav::config::{Config, WorldKind};
use hrlnav::sim::{Action, VecEnv};

/// Hash of everything a learner sees over `steps` steps.
fn rollout(kind: WorldKind, threads: usize, seed: u64) -> (u64, usize) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mut cfg = Config::default();
        cfg.robot.odom_noise_xy = 0.01; // exercises the per-env RNG streams too
        let mut env = VecEnv::cpu(&cfg, kind, 48).unwrap();
        let mut policy = RandomWalker::new(env.robot(), seed);
        let mut actions = vec![Action::default(); env.len()];
        env.reset(seed).unwrap();
        let mut h = Fnv::default();
        let mut episodes = 0;
        for _ in 0..60 {
            policy.act(env.obs(), &mut actions);
            let out = env.step(&actions).unwrap();
            let o = out.obs;
            for x in o.ranges.iter().chain(&o.far).chain(&o.near).chain(&o.odometry).chain(out.reward) {
                h.add(x.to_bits() as u64);
            }
            for x in &o.hits {
                h.add(*x as u64);
            }
            for x in out.final_obs.obs.far.iter() {
                h.add(x.to_bits() as u64);
            }
            for (i, info) in out.info.iter().enumerate() {
                if let Some(info) = info {
                    episodes += 1;
                    h.add(i as u64);
                    h.add(info.path_length.to_bits() as u64);
                    h.add(info.shortest_path.map_or(0, |l| l.to_bits() as u64));
                }
            }
        }
        (h.0, episodes)
    })
}

#[derive(Default)]
struct Fnv(u64);

impl Fnv {
    fn add(&mut self, x: u64) {
        self.0 = (self.0 ^ x).wrapping_mul(0x100000001b3).wrapping_add(0xcbf29ce484222325);
    }
}

#[test]
fn one_and_two_threads_give_identical_rollouts() {
    for kind in [WorldKind::Rooms, WorldKind::Mazes] {
        let (one, episodes) = rollout(kind, 1, 5);
        let (two, _) = rollout(kind, 2, 5);
        assert!(episodes > 20, "rollout must include autoresets ({episodes})");
        assert_eq!(one, two, "{kind:?}: 1 vs 2 threads differ");
        let (other_seed, _) = rollout(kind, 2, 6);
        assert_ne!(one, other_seed, "{kind:?}: the seed must matter");
    }
}

/// A hierarchy with every observation feature and transition kind, learning within 3000 steps,
/// with the many-world knobs: per-env noise scales, updates per vec step, a layer's own batch.
const TINY_HRL: &str = "agent = \"hrl\"\n[world]\nkind = \"mazes\"\n\
    [train]\nenvs = 8\nsteps = 3000\nseed = 3\ncheckpoint_every = 3000\nlog_every = 1000\n[td3]\nbatch_size = 32\n\
    [hrl]\nl2_lidar_sectors = 16\nl2_target_sectors = true\nl3_target_sectors = 16\nl3_trail = 8\nl3_visits = 5\nl3_frontier = true\n\
    shield_margin = 0.03\ntest_probability = 0.3\nissued_beside_hindsight = true\nl1_speed_weight = 0.2\nmax_goals = 30\n\
    [hrl.l1]\nhidden = [16, 16]\nlearning_starts = 200\nhindsight_until = 0.0\nexploration_noise_range = [0.001, 0.4]\n\
    [hrl.l2]\nhidden = [16, 16]\nlearning_starts = 100\nupdates_per_vec_step = 1.5\nbatch_size = 48\nexploration_noise_range = [0.05, 0.3]\n\
    [hrl.l3]\nhidden = [16, 16]\nlearning_starts = 40\n[hrl.p3]\nbatch_size = 16\n";

/// The columns of a run's metrics.csv that do not measure time.
fn learning_columns(run: &std::path::Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    let rows: Vec<Vec<String>> = text.lines().map(|l| l.split(',').map(String::from).collect()).collect();
    let timed = |name: &str| name.contains("per_sec") || name.ends_with("_s");
    let keep: Vec<usize> = (0..rows[0].len()).filter(|&c| !timed(&rows[0][c])).collect();
    rows.iter().map(|r| keep.iter().map(|&c| r[c].clone()).collect()).collect()
}

#[test]
fn a_hierarchy_trains_the_same_on_one_thread_or_two() {
    let dir = common::scratch("determinism", "hrl-threads");
    let cfg = dir.join("tiny.toml");
    std::fs::write(&cfg, TINY_HRL).unwrap();
    let runs: Vec<Vec<Vec<String>>> = ["1", "2"]
        .iter()
        .map(|threads| {
            let run = dir.join(format!("threads-{threads}"));
            let out = common::hrlnav(&["train", "--config", cfg.to_str().unwrap(), "--out", run.to_str().unwrap(), "--threads", threads]);
            assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
            learning_columns(&run)
        })
        .collect();
    assert_eq!(runs[0].len(), 4, "a header and three rows");
    let updates = runs[0][0].iter().position(|c| c == "l1_critic_loss").unwrap();
    assert!(!runs[0][3][updates].is_empty(), "L1 learned within the run");
    assert_eq!(runs[0], runs[1]);
}

#[test]
fn a_seed_given_to_train_replaces_the_configs_and_is_recorded() {
    let dir = common::scratch("determinism", "hrl-seed");
    let cfg = dir.join("tiny.toml");
    std::fs::write(&cfg, TINY_HRL).unwrap();
    let train = |name: &str, seed: Option<&str>| {
        let run = dir.join(name);
        let mut args = vec!["train", "--config", cfg.to_str().unwrap(), "--out", run.to_str().unwrap(), "--threads", "1"];
        args.extend(seed.iter().flat_map(|s| ["--seed", *s]));
        let out = common::hrlnav(&args);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        (hrlnav::train::RunConfig::load(&run.join("config.toml")).unwrap().run.train.seed, learning_columns(&run))
    };
    let (default_seed, default_run) = train("config-seed", None);
    let (seed, run) = train("seed-7", Some("7"));
    assert_eq!((seed, default_seed == 7), (7, false), "config.toml records the seed it trained with");
    assert_ne!(run, default_run, "another seed, another run");
}

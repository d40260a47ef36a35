//! Determinism: for a given seed the CPU simulator is bit-for-bit reproducible, whatever
//! the number of rayon threads.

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

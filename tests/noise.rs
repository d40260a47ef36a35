//! Per-env exploration noise ([`EnvNoise`]): one std for all envs consumes no randomness (so
//! runs without a range keep their streams), a range gives each env its own std inside it,
//! redrawn per episode, and a bad range is an error naming its field and file.

use hrlnav::rl::noise::EnvNoise;
use hrlnav::train::RunConfig;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

#[test]
fn one_std_for_all_draws_nothing() {
    let mut noise = EnvNoise::new(4, 0.2, None);
    let mut rng = Pcg64Mcg::seed_from_u64(7);
    noise.draw_all(&mut rng);
    noise.draw(2, &mut rng);
    assert!((0..4).all(|i| noise.std(i) == 0.2));
    assert_eq!(rng.random::<u64>(), Pcg64Mcg::seed_from_u64(7).random::<u64>(), "the stream moved");
}

#[test]
fn a_range_gives_each_env_its_own_std_redrawn_per_episode() {
    let mut noise = EnvNoise::new(64, 0.2, Some([0.001, 0.4]));
    let mut rng = Pcg64Mcg::seed_from_u64(7);
    noise.draw_all(&mut rng);
    let first: Vec<f32> = (0..64).map(|i| noise.std(i)).collect();
    assert!(first.iter().all(|s| (0.001..0.4).contains(s)), "{first:?}");
    let distinct = first.iter().map(|s| s.to_bits()).collect::<std::collections::BTreeSet<_>>().len();
    assert_eq!(distinct, 64, "every env draws its own std");
    assert!(first.iter().cloned().fold(f32::MAX, f32::min) < 0.1 && first.iter().cloned().fold(0.0, f32::max) > 0.3, "{first:?}");
    noise.draw(5, &mut rng);
    assert_ne!(noise.std(5), first[5], "a new episode redraws");
    assert!((0..64).filter(|&i| i != 5).all(|i| noise.std(i) == first[i]), "only that env's std changes");
}

#[test]
fn a_bad_range_names_its_field_and_file() {
    for (section, field) in [("[hrl.l2]", "hrl.l2.exploration_noise_range"), ("[flat]", "flat.exploration_noise_range")] {
        let text = format!("agent = \"hrl\"\n{section}\nexploration_noise_range = [0.4, 0.1]\n");
        let Err(err) = RunConfig::from_toml_str(&text, "bad.toml") else { panic!("a reversed range is an error") };
        let err = err.to_string();
        assert!(err.contains(field) && err.contains("bad.toml"), "{err}");
    }
}

//! The target detector `p3`: its inputs are the far and the near latents (the paper's), the
//! near grid's central cells (the paper's observation without an encoder) and, beyond the
//! paper, the target's nearest returns per sector; detectors saved before the near inputs
//! existed load as far-latent ones; a hierarchy trains and stops itself with the near inputs;
//! it learns to tell "within reach" from the target's return; a detector trained after the
//! fact (`p3.bpk`) replaces the policy's, and a corrupt one is an error naming its file.

mod common;

use burn::tensor::Device;
use hrlnav::agent::features::Feature;
use hrlnav::agent::hrl::{DetectorCounts, P3, P3Settings};
use hrlnav::run::{P3_FILE, RunFolder, save_p3};
use hrlnav::sim::sensor::{HitClass, Observations};
use hrlnav::vae::{GridEncoder, GridKind};

fn settings(target_sectors: usize, far_latent: bool) -> P3Settings {
    let base = hrlnav::run::RunConfig::load(std::path::Path::new("results/hrl/rooms/config.toml")).unwrap().run.hrl.p3;
    P3Settings { target_sectors, target_range: 0.5, far_latent, near_latent: false, threshold: 0.5, ..base }
}

/// `n` one-row-per-env observations of a 4-beam scan whose beam 1 sees the target at `ranges[i]`.
fn scans(ranges: &[f32]) -> Observations {
    let mut o = Observations { n: ranges.len(), beams: 4, ..Default::default() };
    for &r in ranges {
        o.ranges.extend([3.0, r, 3.0, 3.0]);
        o.hits.extend([HitClass::Wall as u32, HitClass::Target as u32, HitClass::Wall as u32, HitClass::None as u32]);
    }
    o
}

#[test]
fn p3_sees_the_far_latent_then_the_targets_returns_per_sector() {
    let device = Device::flex();
    let p3 = P3::new(settings(2, true), 3, 2, &device, 0);
    assert_eq!(p3.dim(), 5);
    assert!(matches!(p3.layout.features[..], [Feature::FarLatent { z: 3 }, Feature::TargetSectors(_)]));
    let x = p3.inputs(&scans(&[0.25, 2.0]), &[1, 0], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], &[]);
    // Row 0 is env 1 (target beyond the 0.5 m cut), row 1 env 0 (target at half the cut, in the
    // first of two sectors).
    assert_eq!(x, [1.0, 2.0, 3.0, 1.0, 1.0, 4.0, 5.0, 6.0, 0.5, 1.0]);
    assert_eq!(P3::new(settings(0, true), 3, 2, &device, 0).dim(), 3, "the paper's p3: the far latent alone");
    assert_eq!(P3::new(settings(1, false), 3, 2, &device, 0).dim(), 1);
    let none = settings(0, false).validate().expect_err("no input");
    assert!(none.to_string().contains("hrl.p3.far_latent"), "{none}");
}

#[test]
fn p3_sees_the_near_latent_after_the_far_one_and_before_the_targets_returns() {
    let device = Device::flex();
    let both = P3Settings { near_latent: true, ..settings(1, true) };
    let p3 = P3::new(both, 3, 2, &device, 0);
    assert_eq!(p3.dim(), 3 + 2 + 1);
    assert!(matches!(p3.layout.features[..], [Feature::FarLatent { z: 3 }, Feature::NearLatent { z: 2 }, Feature::TargetSectors(_)]));
    // Rows for envs 1 and 0: far latent, near latent, then the target's return (env 1's beyond
    // the cut, env 0's at half of it).
    let x = p3.inputs(&scans(&[0.25, 2.0]), &[1, 0], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], &[7.0, 8.0, 9.0, 10.0]);
    assert_eq!(x, [1.0, 2.0, 3.0, 7.0, 8.0, 1.0, 4.0, 5.0, 6.0, 9.0, 10.0, 0.5]);
    // The near latent alone is an input of its own (the paper's: L2's external observation).
    let near_only = P3::new(P3Settings { near_latent: true, ..settings(0, false) }, 3, 2, &device, 0);
    assert_eq!(near_only.dim(), 2);
    assert!(P3Settings { near_latent: true, ..settings(0, false) }.validate().is_ok());
    assert_eq!(near_only.inputs(&scans(&[1.0]), &[0], &[], &[0.5, -0.5]), [0.5, -0.5]);
}

#[test]
fn p3_sees_the_near_grids_central_cells_channel_by_channel() {
    let device = Device::flex();
    let p3 = P3::new(P3Settings { near_cells: 2, ..settings(0, false) }, 3, 2, &device, 0);
    assert_eq!(p3.dim(), 2 * 2 * 2);
    assert!(matches!(p3.layout.features[..], [Feature::NearCells { side: 2 }]));
    // A 4 × 4 near grid per env whose cells count up (occupancy 0..16, target 16..32),
    // env 1's from 100: the central 2 × 2 are cells 5, 6, 9, 10 of each channel.
    let mut obs = scans(&[1.0, 1.0]);
    obs.near_floats = 2 * 4 * 4;
    obs.near = (0..32).map(|k| k as f32).chain((0..32).map(|k| 100.0 + k as f32)).collect();
    assert_eq!(p3.inputs(&obs, &[1], &[], &[]), [105.0, 106.0, 109.0, 110.0, 121.0, 122.0, 125.0, 126.0]);
    assert_eq!(p3.encode_inputs(&shipped(GridKind::Far), &shipped(GridKind::Near), &obs, &[0]), [5.0, 6.0, 9.0, 10.0, 21.0, 22.0, 25.0, 26.0]);
    let odd = P3Settings { near_cells: 3, ..settings(0, false) }.validate().expect_err("an odd window");
    assert!(odd.to_string().contains("hrl.p3.near_cells"), "{odd}");
}

fn shipped(kind: GridKind) -> GridEncoder {
    GridEncoder::shipped(kind, &Device::flex()).unwrap()
}

#[test]
fn p3_settings_saved_before_the_near_latent_load_without_it() {
    // `results/hrl/rooms/p3.bpk` was written before `near_latent` existed.
    let folder = RunFolder::open(std::path::Path::new("results/hrl/rooms")).unwrap();
    let (_, old) = folder.trained_p3().unwrap().expect("a trained p3");
    assert!(!old.near_latent && old.near_cells == 0, "{old:?}");
    // And a settings object written without the field, as such files hold it.
    let mut json = serde_json::to_value(&old).unwrap();
    json.as_object_mut().unwrap().remove("near_latent");
    json.as_object_mut().unwrap().remove("near_cells");
    let back: P3Settings = serde_json::from_value(json).unwrap();
    assert_eq!(back, old);
}

#[test]
fn p3_learns_to_tell_reach_from_the_targets_return() {
    let device = Device::flex();
    let mut p3 = P3::new(settings(1, false), 0, 0, &device, 1);
    // Within reach: the target's surface at most 0.4 m away.
    let grid: Vec<f32> = (0..200).map(|k| 0.2 + k as f32 * 0.004).collect();
    let reached = |r: f32| r <= 0.4;
    let x = p3.inputs(&scans(&grid), &(0..grid.len()).collect::<Vec<_>>(), &[], &[]);
    let (pos, neg): (Vec<usize>, Vec<usize>) = (0..grid.len()).partition(|&k| reached(grid[k]));
    let before = counts(&p3, &x, &grid, reached);
    for step in 0..3000 {
        let rows: Vec<usize> = (0..32).map(|j| if j % 2 == 0 { pos[(step * 7 + j) % pos.len()] } else { neg[(step * 11 + j) % neg.len()] }).collect();
        let batch: Vec<f32> = rows.iter().map(|&k| x[k]).collect();
        let labels: Vec<f32> = rows.iter().map(|&k| reached(grid[k]) as u8 as f32).collect();
        p3.update(&batch, &labels);
    }
    let after = counts(&p3, &x, &grid, reached);
    assert!(after.precision() >= 0.9 && after.recall() >= 0.9, "after: {after:?} (before: {before:?})");
}

fn counts(p3: &P3, x: &[f32], grid: &[f32], reached: impl Fn(f32) -> bool) -> DetectorCounts {
    let mut c = DetectorCounts::default();
    for (fired, &r) in p3.fires(x).into_iter().zip(grid) {
        c.add(fired, reached(r));
    }
    c
}

#[test]
fn a_trained_p3_file_replaces_the_policys_and_a_corrupt_one_names_its_file() {
    let dir = common::copy_run("results/hrl/rooms", "p3", "file");
    let device = Device::flex();
    let folder = RunFolder::open(&dir).unwrap();
    let paper = folder.hrl_policy(&device).unwrap();
    assert_eq!(paper.agent.p3.settings().target_sectors, 0, "without p3.bpk, the p3 the hierarchy trained with");
    let trained = P3::new(P3Settings { threshold: 0.97, ..settings(1, false) }, paper.agent.far.latent(), paper.agent.near.latent(), &device, 2);
    save_p3(&dir, &trained).unwrap();
    let loaded = folder.hrl_policy(&device).unwrap();
    assert_eq!(loaded.agent.p3.settings(), trained.settings());
    let x = [0.3f32, 0.9, 0.5];
    assert_eq!(loaded.agent.p3.probability(&x), trained.probability(&x), "the same network");
    std::fs::write(dir.join(P3_FILE), b"not a burnpack").unwrap();
    let err = format!("{:#}", folder.hrl_policy(&device).err().expect("corrupt"));
    assert!(err.contains(P3_FILE), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_hierarchy_whose_p3_always_fires_scores_zero_where_p3_stops_it() {
    let dir = common::copy_run("results/hrl/rooms", "p3", "always");
    let device = Device::flex();
    // Threshold 0: it fires on every observation.
    let always = P3::new(P3Settings { threshold: 0.0, ..settings(1, false) }, 64, 16, &device, 3);
    save_p3(&dir, &always).unwrap();
    let eval = |stop| {
        hrlnav::eval::evaluate(&hrlnav::eval::EvalRequest {
            agent: hrlnav::eval::Agent::Hrl,
            sim: Default::default(),
            run: Some(dir.clone()),
            trials: Some(8),
            seed: Some(2_000_000),
            envs: Some(8),
            png: None,
            trials_csv: None,
            failures: None,
            shield_margin: None,
            stop,
            quiet: true,
        })
        .unwrap()
    };
    let stopped = eval(hrlnav::eval::StopRule::P3);
    assert_eq!((stopped.success, stopped.spl, stopped.mean_steps), (0.0, 0.0, 1.0), "every trial stopped where it started");
    assert_eq!(stopped.extra["p3_precision"], 0.0);
    let simulator = eval(hrlnav::eval::StopRule::Simulator);
    assert!(simulator.success > 0.5, "the same hierarchy reaches the target where the simulator ends its episodes");
    assert_eq!(simulator.extra["success_p3_stop"], 0.0, "and p3 would have stopped none of them there");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_hierarchy_whose_p3_sees_the_near_latent_and_cells_trains_and_stops_itself() {
    let dir = common::scratch("p3", "near");
    let config = "agent = \"hrl\"\n[td3]\nbatch_size = 32\n\
        [hrl.l1]\nhidden = [16, 16]\nlearning_starts = 100\n[hrl.l2]\nhidden = [16, 16]\nlearning_starts = 100\n\
        [hrl.l3]\nhidden = [16, 16]\nlearning_starts = 40\n\
        [hrl.p3]\nupdate_every = 1\nfar_latent = false\nnear_latent = true\nnear_cells = 4\n\
        [train]\nenvs = 4\nsteps = 800\ncheckpoint_every = 800\nlog_every = 400\n";
    std::fs::write(dir.join("near.toml"), config).unwrap();
    let run = dir.join("run");
    let out = common::hrlnav(&["train", "--config", dir.join("near.toml").to_str().unwrap(), "--out", run.to_str().unwrap(), "--threads", "1"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let p3 = RunFolder::open(&run).unwrap().hrl_policy(&Device::flex()).unwrap().agent.p3;
    assert_eq!(p3.dim(), 16 + 2 * 4 * 4, "the shipped near latent (16), then 4 × 4 cells of both channels");
    let out = common::hrlnav(&["eval", "--agent", "hrl", "--run", run.to_str().unwrap(), "--trials", "4", "--envs", "2", "--stop", "p3", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["trials"].as_u64(), Some(4), "{v}");
    std::fs::remove_dir_all(&dir).unwrap();
}

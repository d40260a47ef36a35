//! The occupancy-grid VAEs: datasets round-trip exactly, the quality figures count what they
//! say, training lowers the loss and resumes bit for bit, bad configs and files are clear
//! errors, and the shipped weights reconstruct grids of worlds they never saw.

use std::path::PathBuf;

use burn::tensor::{Device, Tensor, TensorData};
use hrlnav::config::{Config, WorldKind};
use hrlnav::sim::sensor::{FREE, GRID_CHANNELS, OCCUPIED, UNKNOWN};
use hrlnav::vae::data::{CollectSettings, GridSet, collect, dequantize, quantize};
use hrlnav::vae::train::{VaeTrainConfig, VaeTrainer, evaluate};
use hrlnav::vae::{GridEncoder, GridKind, LOGIT_CHANNELS, Quality, TrainedVae, decode_grids};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hrlnav-vae-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn grids(samples: usize, seed: u64) -> GridSet {
    grids_in(&Config::load(None).unwrap(), samples, seed)
}

fn grids_in(cfg: &Config, samples: usize, seed: u64) -> GridSet {
    collect(cfg, &[WorldKind::Rooms, WorldKind::Mazes], samples, seed, &CollectSettings::default(), |_| {}).unwrap()
}

/// A free `s × s` grid without a target, and logits that decode every cell as free and not
/// the target.
fn blank(s: usize) -> (Vec<f32>, Vec<f32>) {
    let cells = s * s;
    let mut logits = vec![0.0f32; LOGIT_CHANNELS * cells];
    logits[..cells].fill(1.0);
    logits[3 * cells..].fill(-1.0);
    (vec![FREE; GRID_CHANNELS * cells], logits)
}

/// A narrow near VAE that trains in seconds.
fn tiny() -> VaeTrainConfig {
    let mut cfg = VaeTrainConfig::load(GridKind::Near, None).unwrap();
    cfg.model.channels = vec![4, 4, 8, 8];
    // A decoder wider than the encoder, as the shipped ones.
    cfg.model.decoder_channels = Some(vec![4, 8, 8, 16]);
    cfg.train.batch = 32;
    cfg.train.learning_rate = 3e-3;
    cfg.train.validation_share = 0.2;
    cfg
}

#[test]
fn datasets_round_trip_exactly_through_bytes_and_files() {
    let set = grids(150, 5);
    assert_eq!(set.len(), 150);
    assert_eq!(set.world.iter().filter(|&&w| w == WorldKind::Rooms as u8).count(), 75);
    // The bytes decode to the sensor's own values and encode back to the same bytes.
    let floats = set.batch(GridKind::Far, &[0, 1, 2]);
    assert!(floats.iter().all(|&v| [FREE, UNKNOWN, OCCUPIED, 1.0].contains(&v)));
    let mut again = Vec::new();
    for g in floats.chunks_exact(GRID_CHANNELS * 64 * 64) {
        quantize(g, &mut again);
    }
    assert!(again == [set.grid(GridKind::Far, 0), set.grid(GridKind::Far, 1), set.grid(GridKind::Far, 2)].concat());
    let mut back = Vec::new();
    for g in again.chunks_exact(GRID_CHANNELS * 64 * 64) {
        dequantize(g, &mut back);
    }
    assert!(back == floats);

    let dir = scratch("roundtrip");
    set.save(&dir).unwrap();
    assert!(GridSet::load(&dir).unwrap() == set);
}

#[test]
fn collection_is_deterministic_and_sees_the_target_in_a_fair_share() {
    // The shipped VAEs' data comes from the worlds before calibration, whose starts near the
    // target show it in the near grid (the calibrated ones keep starts 1.5 m and more away).
    let cfg = Config::load(Some(std::path::Path::new("configs/worlds-uncalibrated.toml"))).unwrap();
    let grids = |n, seed| grids_in(&cfg, n, seed);
    let (a, b) = (grids(400, 9), grids(400, 9));
    assert!(a == b, "the same seed collected different grids");
    assert!(a.far != grids(400, 10).far, "another seed collected the same grids");
    assert!(a.info.target_in_far > 0.1, "target in {:.3} of far grids", a.info.target_in_far);
    assert!(a.info.target_in_near > 0.05, "target in {:.3} of near grids", a.info.target_in_near);
}

#[test]
fn a_damaged_dataset_is_a_clear_error_naming_the_file() {
    let dir = scratch("damaged");
    let err = GridSet::load(&dir).unwrap_err();
    assert!(format!("{err:#}").contains("grids.bpk") && format!("{err:#}").contains("collect-grids"), "{err:#}");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(GridSet::path(&dir), b"not a dataset").unwrap();
    let err = format!("{:#}", GridSet::load(&dir).unwrap_err());
    assert!(err.contains("grids.bpk") && err.contains("damaged"), "{err}");
}

#[test]
fn a_wall_drawn_one_row_off_counts_for_the_tolerant_iou_only() {
    let s = 16;
    let cells = s * s;
    let (mut grid, mut logits) = blank(s);
    for x in 2..12 {
        grid[5 * s + x] = OCCUPIED; // a wall along row 5
        logits[2 * cells + 6 * s + x] = 5.0; // drawn along row 6
    }
    let mut q = Quality::default();
    q.add(&grid, &logits, s);
    assert_eq!(q.occupied_iou(), Some(0.0));
    assert_eq!(q.occupied_iou_1cell(), Some(1.0));
    // Two rows off is a miss and a stray line.
    let mut far_off = logits.clone();
    for x in 2..12 {
        far_off[2 * cells + 6 * s + x] = 0.0;
        far_off[2 * cells + 7 * s + x] = 5.0;
    }
    let mut q = Quality::default();
    q.add(&grid, &far_off, s);
    assert_eq!(q.occupied_iou_1cell(), Some(0.0));
}

#[test]
fn quality_counts_occupied_iou_and_target_recall_on_a_hand_made_grid() {
    // 16×16 grid: truth has 4 occupied cells and 2 target cells; the reconstruction marks
    // 3 of those occupied plus 2 others, and one target cell plus one wrong one.
    let s = 16;
    let cells = s * s;
    let (mut grid, mut logits) = blank(s);
    for c in [0, 1, 2, 3] {
        grid[c] = OCCUPIED;
    }
    for c in [0, 1, 2, 10, 11] {
        logits[2 * cells + c] = 5.0;
    }
    grid[cells + 20] = 1.0;
    grid[cells + 21] = 1.0;
    logits[3 * cells + 20] = 2.0;
    logits[3 * cells + 30] = 2.0;
    let mut q = Quality::default();
    q.add(&grid, &logits, s);
    assert_eq!(q.grids, 1);
    assert_eq!(q.occupied_iou(), Some(3.0 / 6.0));
    // Cell 3 has drawn cell 2 beside it; 10 and 11 are more than a cell from any wall.
    assert_eq!(q.occupied_iou_1cell(), Some(4.0 / 6.0));
    assert_eq!((q.occupied_recall(), q.occupied_precision()), (Some(3.0 / 4.0), Some(3.0 / 5.0)));
    assert_eq!(q.target_recall(), Some(0.5));
    assert_eq!(q.target_precision(), Some(0.5));
    assert_eq!(q.cell_accuracy(), Some((cells - 3) as f64 / cells as f64));
    // Without any target in the input, recall is undefined rather than 0 or 1.
    let mut none = Quality::default();
    none.add(&vec![FREE; GRID_CHANNELS * cells], &logits, s);
    assert_eq!(none.target_recall(), None);
    // The decoded grid shows the same classes.
    let decoded = decode_grids(&logits, s);
    assert_eq!(&decoded[..4], &[OCCUPIED, OCCUPIED, OCCUPIED, FREE]);
    assert_eq!(decoded[10], OCCUPIED);
    assert_eq!((decoded[cells + 20], decoded[cells + 21], decoded[cells + 30]), (1.0, 0.0, 1.0));
}

#[test]
fn shapes_follow_the_configs() {
    let device = Device::flex();
    for (kind, size, latent) in [(GridKind::Far, 64, 64), (GridKind::Near, 32, 16)] {
        let cfg = VaeTrainConfig::load(kind, None).unwrap().model;
        assert_eq!((cfg.size, cfg.latent), (size, latent));
        let vae = cfg.init(&device);
        let x = Tensor::<4>::zeros([3, GRID_CHANNELS, size, size], &device);
        assert_eq!(vae.encode(x.clone()).dims(), [3, latent]);
        assert_eq!(vae.reconstruct(x).dims(), [3, LOGIT_CHANNELS, size, size]);
    }
}

/// Everything a VAE computes for a few grids: `μ`, `log σ²` and the decoded logits. Equal
/// outputs mean equal weights (the weight files also hold random parameter ids).
fn outputs(trained: &TrainedVae, set: &GridSet) -> Vec<f32> {
    let s = trained.config.size;
    let x = Tensor::<4>::from_data(TensorData::new(set.batch(GridKind::Near, &[0, 1, 2, 3]), [4, GRID_CHANNELS, s, s]), &Device::flex());
    let (mu, log_var) = trained.vae.encode_dist(x.clone());
    [mu.into_data(), log_var.into_data(), trained.vae.reconstruct(x).into_data()].into_iter().flat_map(|d| d.try_to_vec::<f32>().unwrap()).collect()
}

#[test]
fn training_lowers_the_loss_and_resumes_bit_for_bit() {
    let device = Device::flex();
    let set = grids(320, 1);
    let mut uninterrupted = VaeTrainer::new(tiny(), &set, &device).unwrap();
    let before = evaluate(&uninterrupted.trained().vae, &tiny().model, &set.batch(GridKind::Near, &uninterrupted.split(&set).1), &device);
    for _ in 0..5 {
        uninterrupted.train_epoch(&set, |_| {}).unwrap();
    }
    let after = &uninterrupted.history.last().unwrap().validation;
    assert!(after.recon_loss < 0.75 * before.recon_loss, "validation recon {} -> {}", before.recon_loss, after.recon_loss);

    let dir = scratch("resume");
    let mut first = VaeTrainer::new(tiny(), &set, &device).unwrap();
    first.train_epoch(&set, |_| {}).unwrap();
    first.train_epoch(&set, |_| {}).unwrap();
    first.save(&dir).unwrap();
    for f in ["config.toml", "vae.bpk", "checkpoint.bpk", "metrics.csv", "loss.png"] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    drop(first);
    let mut resumed = VaeTrainer::resume(&dir, &device).unwrap();
    assert_eq!(resumed.epoch, 2);
    for _ in 0..3 {
        resumed.train_epoch(&set, |_| {}).unwrap();
    }
    assert!(outputs(&resumed.trained(), &set) == outputs(&uninterrupted.trained(), &set), "the resumed run's weights differ");
    let figures = |h: &[hrlnav::vae::train::EpochLog]| h.iter().map(|e| (e.epoch, e.train_recon, e.train_kl, e.validation.clone())).collect::<Vec<_>>();
    assert_eq!(figures(&resumed.history), figures(&uninterrupted.history));

    // The weights file alone loads into the same encoder.
    let loaded = TrainedVae::load(&dir.join("vae.bpk"), &device).unwrap();
    assert_eq!(loaded.config, tiny().model);
    let other_set = grids(20, 77);
    let x = other_set.batch(GridKind::Near, &(0..20).collect::<Vec<_>>());
    let saved = VaeTrainer::resume(&dir, &device).unwrap().trained();
    assert!(GridEncoder::new(loaded, &device).encode(&x) == GridEncoder::new(saved, &device).encode(&x));
}

#[test]
fn bad_configs_and_weights_are_clear_errors() {
    let dir = scratch("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("vae.toml");
    std::fs::write(&cfg, "[model]\nlatnet = 4\n").unwrap();
    let err = format!("{:#}", VaeTrainConfig::load(GridKind::Far, Some(&cfg)).unwrap_err());
    assert!(err.contains("vae.toml") && err.contains("latnet"), "{err}");
    std::fs::write(&cfg, "[model]\nchannels = [8, 16]\n").unwrap();
    let err = format!("{:#}", VaeTrainConfig::load(GridKind::Far, Some(&cfg)).unwrap_err());
    assert!(err.contains("vae.toml") && err.contains("model.channels"), "{err}");
    std::fs::write(&cfg, "grid = \"near\"\n").unwrap();
    let err = format!("{:#}", VaeTrainConfig::load(GridKind::Far, Some(&cfg)).unwrap_err());
    assert!(err.contains("vae.toml") && err.contains("--grid"), "{err}");

    let device = Device::flex();
    let weights = dir.join("vae.bpk");
    let err = format!("{:#}", TrainedVae::load(&weights, &device).err().unwrap());
    assert!(err.contains("vae.bpk"), "{err}");
    let whole =
        TrainedVae { grid: GridKind::Near, config: tiny().model, vae: tiny().model.init_seeded(&device, &mut rand_pcg::Pcg64Mcg::new(7)) }.to_bytes().unwrap();
    std::fs::write(&weights, &whole[..whole.len() / 2]).unwrap();
    let err = format!("{:#}", TrainedVae::load(&weights, &device).err().unwrap());
    assert!(err.contains("vae.bpk") && err.contains("damaged"), "{err}");
    let err = format!("{:#}", VaeTrainer::resume(&dir, &device).err().unwrap());
    assert!(err.contains("checkpoint.bpk"), "{err}");
}

/// Occupied IoU the shipped weights must reach on fresh worlds. They measure 0.25 (far) and
/// 0.28 (near) on 4000 grids (README); a model that has not learnt the walls scores near 0
/// (checked below).
/// Least occupied IoU, strict and with a wall one cell off counting as found, of the shipped
/// weights on fresh grids (vae-eval's 4000: far 0.515 / 0.866, near 0.529 / 0.876).
const SHIPPED_MIN_IOU: [(GridKind, f64, f64); 2] = [(GridKind::Far, 0.45, 0.8), (GridKind::Near, 0.45, 0.8)];

#[test]
fn the_shipped_weights_reconstruct_grids_of_unseen_worlds() {
    let device = Device::flex();
    // Seeds far from the training data's (0) and the README's evaluation (1,000,000).
    let set = grids(600, 2_000_000);
    for (kind, min_iou, min_iou_1cell) in SHIPPED_MIN_IOU {
        let shipped = TrainedVae::shipped(kind, &device).unwrap();
        assert_eq!(shipped.grid, kind);
        let x = set.batch(kind, &(0..set.len()).collect::<Vec<_>>());
        let q = evaluate(&shipped.vae, &shipped.config, &x, &device);
        let iou = q.occupied_iou.unwrap();
        assert!(iou >= min_iou, "{} shipped VAE: occupied IoU {iou:.3} < {min_iou}", kind.name());
        let tolerant = q.occupied_iou_1cell.unwrap();
        assert!(tolerant >= min_iou_1cell, "{} shipped VAE: occupied IoU one cell off {tolerant:.3} < {min_iou_1cell}", kind.name());
        let untrained = shipped.config.init_seeded(&device, &mut rand_pcg::Pcg64Mcg::new(7));
        let u = evaluate(&untrained, &shipped.config, &x, &device);
        assert!(u.occupied_iou.unwrap_or(0.0) < min_iou, "the threshold cannot tell an untrained VAE ({:?}) apart", u.occupied_iou);

        // The batched encoder gives each grid the latent it gets alone.
        let encoder = GridEncoder::shipped(kind, &device).unwrap();
        let floats = GRID_CHANNELS * shipped.config.size.pow(2);
        let batch = encoder.encode(&x[..8 * floats]);
        assert_eq!(batch.len(), 8 * shipped.config.latent);
        let alone = encoder.encode(&x[5 * floats..6 * floats]);
        for (a, b) in alone.iter().zip(&batch[5 * shipped.config.latent..6 * shipped.config.latent]) {
            assert!((a - b).abs() <= 1e-4 * (1.0 + a.abs()), "{a} vs {b}");
        }
        let t = Tensor::<4>::from_data(TensorData::new(x[..8 * floats].to_vec(), [8, GRID_CHANNELS, shipped.config.size, shipped.config.size]), &device);
        assert!(encoder.encode_tensor(t).into_data().try_to_vec::<f32>().unwrap() == batch);
    }
}

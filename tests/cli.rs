//! CLI: each command runs on the embedded defaults and prints what it promises; bad input
//! is a clear error naming the field and the file, and leaves nothing half-written.

use std::path::PathBuf;
use std::process::{Command, Output};

fn hrlnav(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hrlnav")).args(args).output().expect("binary runs")
}

fn json(out: &Output) -> serde_json::Value {
    assert!(out.status.success(), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout.clone()).unwrap();
    assert_eq!(text.lines().count(), 1, "one JSON line: {text}");
    serde_json::from_str(&text).unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hrlnav-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn is_png(path: &std::path::Path) -> bool {
    std::fs::read(path).is_ok_and(|b| b.starts_with(b"\x89PNG\r\n\x1a\n"))
}

#[test]
fn bench_prints_rates_and_the_time_split() {
    let v = json(&hrlnav(&["bench", "--env", "mazes", "--envs", "16", "--steps", "10", "--backend", "cpu", "--json"]));
    assert!(v["backend"].as_str().unwrap().starts_with("cpu"));
    assert_eq!((v["envs"].as_u64(), v["beams"].as_u64()), (Some(16), Some(360)));
    for key in ["env_steps_per_sec", "rays_per_sec", "kinematics_s", "raycast_s", "grids_s", "wall_s"] {
        assert!(v[key].as_f64().unwrap() > 0.0, "{key}: {v}");
    }
    let split: f64 = ["kinematics_s", "raycast_s", "grids_s", "reset_s"].iter().map(|k| v[k].as_f64().unwrap()).sum();
    assert!(split <= v["wall_s"].as_f64().unwrap() * 1.01, "{v}");
}

#[test]
fn eval_prints_the_metrics_and_draws_the_first_trial() {
    let png = scratch("eval").join("first.png");
    let csv = scratch("eval").join("trials.csv");
    let v = json(&hrlnav(&[
        "eval",
        "--env",
        "rooms",
        "--agent",
        "random",
        "--trials",
        "30",
        "--seed",
        "4",
        "--json",
        "--png",
        png.to_str().unwrap(),
        "--trials-csv",
        csv.to_str().unwrap(),
    ]));
    assert_eq!((v["agent"].as_str(), v["env"].as_str(), v["trials"].as_u64()), (Some("random"), Some("rooms"), Some(30)));
    let (s, c, t) = (v["success"].as_f64().unwrap(), v["collision"].as_f64().unwrap(), v["timeout"].as_f64().unwrap());
    assert!((s + c + t - 1.0).abs() < 1e-9, "every trial ends one way: {v}");
    assert!(v["spl"].as_f64().unwrap() <= s);
    assert!(is_png(&png));
    // One CSV row per trial, adding up to the summary; every trial knows its geodesic.
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no column {name}: {header:?}"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 30);
    let mean = |name: &str| rows.iter().map(|r| r[col(name)].parse::<f64>().unwrap()).sum::<f64>() / 30.0;
    assert!((mean("success") - s).abs() < 1e-9 && (mean("collision") - c).abs() < 1e-9);
    assert!((mean("spl") - v["spl"].as_f64().unwrap()).abs() < 1e-3, "{text}");
    assert!(mean("shortest_path") > 0.5, "{text}");
    // The same seed gives the same numbers.
    let again = json(&hrlnav(&["eval", "--env", "rooms", "--trials", "30", "--seed", "4", "--json"]));
    assert_eq!(v["spl"], again["spl"]);
}

#[test]
fn eval_without_json_prints_a_table() {
    let out = hrlnav(&["eval", "--env", "mazes", "--trials", "10"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    for word in ["success", "SPL", "collision", "timeout"] {
        assert!(text.contains(word), "{text}");
    }
}

#[test]
fn render_draws_map_and_grids() {
    let dir = scratch("render");
    let (plain, grids) = (dir.join("plain.png"), dir.join("grids.png"));
    assert!(hrlnav(&["render", "--env", "mazes", "--seed", "2", "--out", plain.to_str().unwrap()]).status.success());
    assert!(hrlnav(&["render", "--env", "rooms", "--seed", "2", "--grids", "--out", grids.to_str().unwrap()]).status.success());
    assert!(is_png(&plain) && is_png(&grids));
    let (a, b) = (image::open(&plain).unwrap(), image::open(&grids).unwrap());
    assert!(a.width() > 400, "a 12 m maze at 40 px/m");
    assert!(b.height() >= 2 * 256, "two grid panels");
}

#[test]
fn an_unknown_config_field_names_the_field_and_the_file() {
    let dir = scratch("badcfg");
    let file = dir.join("typo.toml");
    std::fs::write(&file, "[robot]\nradiuss = 0.3\n").unwrap();
    let out = hrlnav(&["bench", "--config", file.to_str().unwrap(), "--envs", "2", "--steps", "1"]);
    assert!(!out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("radiuss") && err.contains("typo.toml"), "{err}");
}

#[test]
fn an_invalid_value_names_the_field_and_the_file() {
    let dir = scratch("badval");
    for (text, field) in [
        ("[robot]\nradius = -0.2\n", "robot.radius"),
        ("[lidar]\nrange_max = \"far\"\n", "lidar.range_max"),
        ("[world]\nkind = \"forest\"\n", "world.kind"),
        ("[grids.far]\nsize = 0\n", "grids.far.size"),
    ] {
        let file = dir.join("bad.toml");
        std::fs::write(&file, text).unwrap();
        let out = hrlnav(&["eval", "--config", file.to_str().unwrap(), "--trials", "1"]);
        assert!(!out.status.success(), "{text}");
        let err = String::from_utf8(out.stderr).unwrap();
        assert!(err.contains(field) && err.contains("bad.toml"), "{text} -> {err}");
    }
}

#[test]
fn a_missing_config_file_is_a_clear_error() {
    let out = hrlnav(&["bench", "--config", "/nonexistent/hrlnav.toml"]);
    assert!(!out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("cannot read config file /nonexistent/hrlnav.toml"), "{err}");
}

#[test]
fn a_config_file_overrides_only_what_it_names() {
    let dir = scratch("override");
    let file = dir.join("small.toml");
    std::fs::write(&file, "[lidar]\nbeams = 90\n[grids.near]\nsize = 16\n").unwrap();
    let v = json(&hrlnav(&["bench", "--config", file.to_str().unwrap(), "--envs", "4", "--steps", "2", "--json"]));
    assert_eq!((v["beams"].as_u64(), v["near_grid"].as_u64(), v["far_grid"].as_u64()), (Some(90), Some(16), Some(64)));
}

#[test]
fn td3_trains_checkpoints_and_resumes() {
    let dir = scratch("td3");
    let cfg = dir.join("small.toml");
    std::fs::write(&cfg, "[td3]\nhidden = [16, 16]\nlearning_starts = 100\nbatch_size = 32\n[train]\neval_episodes = 2\n").unwrap();
    let ckpt = dir.join("run.bpk");
    let (cfg_s, ckpt_s) = (cfg.to_str().unwrap(), ckpt.to_str().unwrap());
    let v = json(&hrlnav(&["td3", "--task", "pendulum", "--config", cfg_s, "--steps", "300", "--seed", "4", "--checkpoint", ckpt_s, "--json"]));
    for key in ["task", "steps", "seed", "mean_return", "wall_s", "updates_per_sec"] {
        assert!(v.get(key).is_some(), "missing `{key}` in {v}");
    }
    assert_eq!((v["task"].as_str(), v["steps"].as_u64(), v["seed"].as_u64(), v["updates"].as_u64()), (Some("pendulum"), Some(300), Some(4), Some(200)));
    assert!(v["mean_return"].as_f64().unwrap() < 0.0 && v["updates_per_sec"].as_f64().unwrap() > 0.0);
    let r = json(&hrlnav(&["td3", "--task", "pendulum", "--resume", ckpt_s, "--steps", "400", "--json"]));
    assert_eq!((r["steps"].as_u64(), r["steps_this_run"].as_u64(), r["seed"].as_u64(), r["updates"].as_u64()), (Some(400), Some(100), Some(4), Some(100)));
}

#[test]
fn td3_bad_config_or_missing_checkpoint_is_a_clear_error() {
    let dir = scratch("td3-bad");
    let cfg = dir.join("bad.toml");
    std::fs::write(&cfg, "[td3]\nlearning_rat = 0.1\n").unwrap();
    let out = hrlnav(&["td3", "--task", "pendulum", "--config", cfg.to_str().unwrap(), "--steps", "10"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("bad.toml") && err.contains("learning_rat"), "{err}");
    let missing = dir.join("none.bpk");
    let out = hrlnav(&["td3", "--task", "pendulum", "--resume", missing.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("none.bpk"), "{err}");
}

#[test]
fn vae_commands_collect_train_resume_and_evaluate() {
    let dir = scratch("vae");
    let data = dir.join("grids");
    let out = hrlnav(&["collect-grids", "--samples", "96", "--seed", "3", "--out", data.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("96 grids (rooms, mazes)"));
    let cfg = dir.join("tiny.toml");
    std::fs::write(&cfg, "[model]\nlatent = 8\nchannels = [4, 4, 8, 8]\ndecoder_channels = [4, 4, 8, 8]\n[train]\nepochs = 1\nbatch = 32\n").unwrap();
    let run = dir.join("run");
    let train =
        |extra: &[&str]| hrlnav(&[&["train-vae", "--grid", "near", "--data", data.to_str().unwrap(), "--out", run.to_str().unwrap()][..], extra].concat());
    let out = train(&["--config", cfg.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("after 1 epochs"));
    assert!(is_png(&run.join("loss.png")));
    let out = train(&["--resume", "--epochs", "2", "--kl-weight", "0"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("--kl-weight must be > 0"), "{err}");
    let out = train(&["--resume", "--epochs", "2", "--learning-rate", "0.0005", "--kl-weight", "0.5", "--occupied-weight", "2"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let resolved = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(resolved.contains("learning_rate = 0.0005"), "the lowered rate is recorded: {resolved}");
    assert!(resolved.contains("kl_weight = 0.5"), "the lowered KL weight is recorded: {resolved}");
    assert!(resolved.contains("occupied_weight = 2.0"), "the new wall weight is recorded: {resolved}");
    assert!(String::from_utf8_lossy(&out.stdout).contains("epoch   2:"), "{}", String::from_utf8_lossy(&out.stdout));
    assert_eq!(std::fs::read_to_string(run.join("metrics.csv")).unwrap().lines().count(), 3, "header and two epochs");

    let png = dir.join("recon.png");
    let v = json(&hrlnav(&[
        "vae-eval",
        "--grid",
        "near",
        "--weights",
        run.join("vae.bpk").to_str().unwrap(),
        "--data",
        data.to_str().unwrap(),
        "--png",
        png.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!((v["grid"].as_str(), v["samples"].as_u64(), v["latent"].as_u64()), (Some("near"), Some(96), Some(8)));
    for key in ["occupied_iou", "recon_loss", "kl", "cell_accuracy"] {
        // occupied_iou may be null only if no wall was seen or drawn: not with 96 grids.
        assert!(v[key].as_f64().is_some_and(f64::is_finite), "{key}: {v}");
    }
    assert!(v.get("target_recall").is_some());
    assert!(is_png(&png));
    // A figure: pairs four to a row at 192 px a grid (8 here: none of these grids holds the
    // target), and a title in the strip above them.
    let img = image::open(&png).unwrap().to_rgb8();
    assert!(img.width() > 4 * 2 * 192 && img.height() > 2 * 192, "{:?}", img.dimensions());
    let ink = (0..img.width()).flat_map(|x| (0..60).map(move |y| (x, y))).filter(|&(x, y)| img.get_pixel(x, y).0.iter().all(|&c| c < 100)).count();
    assert!(ink > 200, "title text: {ink} dark px");

    // The far weights are not the near VAE, and a run folder without a checkpoint cannot resume.
    let out = hrlnav(&["vae-eval", "--grid", "far", "--weights", run.join("vae.bpk").to_str().unwrap(), "--data", data.to_str().unwrap()]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("not the far one"));
    let out = hrlnav(&["train-vae", "--grid", "near", "--data", data.to_str().unwrap(), "--out", dir.join("none").to_str().unwrap(), "--resume"]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("checkpoint.bpk"));
}

#[test]
fn eval_refuses_what_does_not_fit_the_agent_and_names_a_bad_run_folder() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let flat = root.join("results/ablations/flat-lidar-per-transition/mazes");
    for (args, expected) in [
        (vec!["eval", "--agent", "random", "--shield-margin", "0.03", "--trials", "1"], "--shield-margin is for trained agents".to_string()),
        (vec!["eval", "--agent", "frontier", "--run", flat.to_str().unwrap(), "--trials", "1"], "--run is for trained agents".to_string()),
        (vec!["eval", "--agent", "hrl", "--trials", "1"], "--agent hrl needs --run DIR".to_string()),
        (vec!["eval", "--agent", "flat", "--run", flat.to_str().unwrap(), "--shield-margin=-0.1", "--trials", "1"], "--shield-margin must be >= 0".to_string()),
        (vec!["eval", "--agent", "flat", "--run", "/nonexistent/run", "--trials", "1"], "/nonexistent/run is not a run folder".to_string()),
        (
            vec!["eval", "--agent", "hrl", "--run", flat.to_str().unwrap(), "--trials", "1"],
            format!("cannot load {}: format `hrlnav-flat-policy/1` is not `hrlnav-hrl-policy/1`", flat.join("policy.bpk").display()),
        ),
    ] {
        let out = hrlnav(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(&expected), "{args:?}: {err}");
    }
}

#[test]
fn eval_puts_a_configs_task_over_a_trained_agents_run_and_refuses_the_rest() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let flat = root.join("results/flat/rooms");
    let dir = scratch("task-over-run");
    let sensors = dir.join("sensors.toml");
    std::fs::write(&sensors, "[lidar]\nbeams = 90\n").unwrap();
    let out = hrlnav(&["eval", "--agent", "flat", "--run", flat.to_str().unwrap(), "--trials", "1", "--config", sensors.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("section `lidar` cannot change under a trained agent") && err.contains("sensors.toml"), "{err}");
    // Steps are the task's: a one-step limit ends the trial at its first step.
    let short = dir.join("short.toml");
    std::fs::write(&short, "[episode]\nmax_steps_rooms = 1\n").unwrap();
    let out = hrlnav(&["eval", "--agent", "flat", "--run", flat.to_str().unwrap(), "--trials", "2", "--json", "--config", short.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let summary = json(&out);
    assert_eq!(summary["mean_steps"].as_f64(), Some(1.0), "{summary}");
}

//! `hrlnav report`'s table: ours beside the paper's Table 1, shortfalls marked, missing runs
//! shown as such.

use hrlnav::eval::Summary;
use hrlnav::report::seeds::Training;
use hrlnav::report::{Cell, PAPER, SeedRun, table_md};
use hrlnav::sim::EpisodeInfo;

/// `trials` episodes of which the first `successes` reach the target (path 2 m against a
/// shortest 1 m: SPL's term 0.5) and the others collide.
fn episodes(successes: usize, trials: usize) -> Vec<EpisodeInfo> {
    let ep =
        |success: bool| EpisodeInfo { success, collision: !success, timeout: false, steps: 10, return_env: 0.0, path_length: 2.0, shortest_path: Some(1.0) };
    (0..trials).map(|k| ep(k < successes)).collect()
}

/// One seed of a cell: `run` its folder (`None`: an agent that is not trained, no training).
fn seed(agent: &str, world: &str, run: Option<&str>, index: u32, successes: usize, trials: usize) -> SeedRun {
    let eps = episodes(successes, trials);
    let training = run.map(|_| Training { seed: index as u64, steps: Some(4_505_600), wall_s: Some(900.0 + 60.0 * index as f64), threads: None });
    SeedRun {
        run: run.map(Into::into),
        index,
        training,
        summary: Summary::new(agent, world, 1_000_000, &eps),
        p3_stop: None,
        episodes: eps,
        p3_episodes: Vec::new(),
    }
}

fn cell(agent: &str, world: &str, run: Option<&str>, beyond: &str, seeds: Vec<SeedRun>) -> Cell {
    Cell::new(agent, world, run.map(Into::into), beyond, seeds)
}

/// The row of `md` that starts with `prefix`.
fn row(md: &str, prefix: &str) -> String {
    md.lines().find(|l| l.starts_with(prefix)).unwrap_or_else(|| panic!("no row {prefix:?} in\n{md}")).to_string()
}

#[test]
fn the_table_puts_both_designs_beside_the_paper_and_bolds_only_what_reaches_it() {
    let with_p3 = |mut s: SeedRun, successes: usize| {
        let eps = episodes(successes, 10);
        s.p3_stop = Some(Summary::new("hrl", "lab", 1_000_000, &eps));
        s.p3_episodes = eps;
        s
    };
    let cells = vec![
        cell("random", "rooms", None, "", vec![seed("random", "rooms", None, 0, 1, 10)]),
        cell("hrl-paper", "rooms", Some("results/hrl-paper/rooms"), "", vec![seed("hrl", "rooms", Some("results/hrl-paper/rooms"), 0, 10, 10)]),
        cell("hrl", "rooms", Some("results/hrl/rooms"), "safety filter (3 cm)", vec![seed("hrl", "rooms", Some("results/hrl/rooms"), 0, 5, 10)]),
        cell("flat", "mazes", Some("results/flat/mazes"), "", vec![]),
        cell("frontier", "mazes", None, hrlnav::report::FRONTIER, vec![seed("frontier", "mazes", None, 0, 8, 10)]),
        cell("hrl", "lab", Some("results/hrl/rooms"), "safety filter (3 cm)", vec![with_p3(seed("hrl", "lab", Some("results/hrl/rooms"), 0, 10, 10), 9)]),
    ];
    let md = table_md(&cells, "cargo run --release -- report");
    let header = row(&md, "| env | metric |");
    let order = ["random walker", "flat, paper's design", "hierarchical, paper's design", "flat, beyond the paper", "hierarchical, beyond the paper"];
    let at: Vec<usize> = order.iter().map(|l| header.find(&format!(" {l} (ours / paper) |")).unwrap_or_else(|| panic!("{l}: {header}"))).collect();
    assert!(at.windows(2).all(|w| w[0] < w[1]), "the paper's design comes first: {header}");
    let rooms_success: Vec<String> = row(&md, "| rooms | success |").split('|').map(|c| c.trim().to_string()).collect();
    // Cells: "", env, metric, then the five columns; 1 of 10 has a trial-bootstrap interval.
    assert!(rooms_success[3].starts_with("0.100 [0.000, ") && rooms_success[3].ends_with("] / 0.016"), "neither bold nor short: {}", rooms_success[3]);
    assert_eq!(rooms_success[4], "not trained / 0.664");
    assert_eq!(rooms_success[5], "**1.000** [1.000, 1.000] (1 seed) / 0.969");
    assert!(rooms_success[7].starts_with("0.500 [") && rooms_success[7].ends_with("] (1 seed) / 0.969 (short)"), "short: not bold: {}", rooms_success[7]);
    let intro = md.split("\n\n").nth(1).unwrap();
    assert!(intro.contains(hrlnav::report::SHORT), "the first paragraph says what \"(short)\" means: {intro}");
    // SPL of a success with path 2 m against a shortest 1 m is 0.5 per success.
    assert!(row(&md, "| rooms | SPL |").contains("| 0.250 ["), "{md}");
    assert!(row(&md, "| mazes | success |").contains("not trained / 0.342"));
    assert!(md.contains("Every cell: 10 trials, evaluation seeds 1000000…1000009"), "the trials are stated: {md}");
    assert!(md.contains("What the columns beyond the paper add: rooms hierarchical, beyond the paper: safety filter (3 cm)."), "{md}");
    let details = row(&md, "| rooms | hierarchical, beyond the paper |");
    assert!(details.contains("| `results/hrl/rooms` | 15.0 min, 4.51 M steps, seed 0 | safety filter (3 cm) | 0.500 |"), "{details}");
    // Every trial lies 1 m from the target: all in the first band.
    assert!(md.contains("| env | agent | 0-5 m | 5-10 m | 10-15 m | 15-20 m | 20+ m |\n"), "{md}");
    assert!(md.contains("| rooms | hierarchical, paper's design | 1.000 (10) | — | — | — | — |\n"), "{md}");
    // The explorer has no paper cell: a Details row and a sentence, no column of Table 1.
    assert!(row(&md, "| mazes | frontier explorer | — |").contains("| 0.800 | 0.400 |"), "{md}");
    assert!(md.contains("yardstick that is not learned") && !header.contains("frontier"), "{md}");
    assert!(row(&md, "| mazes | flat, beyond the paper | `results/flat/mazes` |").contains("not trained"), "{md}");
    assert_eq!(PAPER.len(), 6);
    // §4.3: the lab room's own section, beside the paper's 1.0 / 0.738, with p3 stopping it.
    let lab = row(&md, "| hierarchical, beyond the paper | `results/hrl/rooms` |");
    assert!(
        lab.contains("| **1.000** [1.000, 1.000] (1 seed) / 1.000 | 0.500 [0.500, 0.500] (1 seed) / 0.738 (short) | 0.000 | 0.000 | 0.900 / 0.450 |"),
        "{lab}"
    );
    assert!(row(&md, "| lab | hierarchical, beyond the paper |").ends_with("| 0.900 / 0.450 |"), "the Details' p3 stops column: {md}");
    assert!(!details.ends_with("/ 0.450 |"), "no p3 stops evaluated: an empty cell");
}

#[test]
fn a_cell_of_three_seeds_shows_their_mean_with_an_interval_and_a_row_per_seed() {
    let runs = ["results/hrl-paper/rooms", "results/hrl-paper/rooms-seed1", "results/hrl-paper/rooms-seed2"];
    // 900, 1000 and 1000 successes of 1000: mean 0.967, short of the paper's 0.969 by the mean
    // although two seeds reach it.
    let seeds: Vec<SeedRun> = runs.iter().zip([900, 1000, 1000]).enumerate().map(|(k, (r, n))| seed("hrl", "rooms", Some(r), k as u32, n, 1000)).collect();
    let c = cell("hrl-paper", "rooms", Some(runs[0]), "", seeds);
    let m = c.mean.as_ref().unwrap();
    assert_eq!((m.seeds, m.trials), (3, 1000));
    assert!((m.success.mean - 2.9 / 3.0).abs() < 1e-12 && (m.spl.mean - 2.9 / 6.0).abs() < 1e-12, "{m:?}");
    // A resample of the seeds may draw the 0.9 seed three times or never.
    assert!(m.success.low < 0.93 && m.success.low >= 0.88 && m.success.high == 1.0, "{m:?}");
    let md = table_md(std::slice::from_ref(&c), "cmd");
    let cells: Vec<String> = row(&md, "| rooms | success |").split('|').map(|x| x.trim().to_string()).collect();
    assert_eq!(cells[5], format!("0.967 [{:.3}, 1.000] (3 seeds) / 0.969 (short)", m.success.low), "{md}");
    for (k, r) in runs.iter().enumerate() {
        let seed_row = row(&md, &format!("| rooms | hierarchical, paper's design | `{r}` |"));
        assert!(seed_row.contains(&format!("min, 4.51 M steps, seed {k} |")), "{seed_row}");
        assert!(seed_row.contains(if k == 0 { ", seed 0 |  | 0.900 |" } else { "| as above | 1.000 |" }), "{seed_row}");
    }
    // The budget line: 15, 16 and 17 min.
    assert!(
        md.contains(concat!(
            "- rooms, every seed: 15–17 min, threads not recorded. ",
            "By column: hierarchical, paper's design: 3 seeds, 15–17 min, threads not recorded."
        )),
        "{md}"
    );
    // The bands: the mean over seeds, the trials of one seed.
    assert!(md.contains("| rooms | hierarchical, paper's design | 0.967 (1000) | — |"), "{md}");
    // table.json: each seed's run and figures, then the mean with its interval.
    let json: serde_json::Value = serde_json::to_value(&c).unwrap();
    assert_eq!(json["seeds"].as_array().unwrap().len(), 3);
    assert_eq!(json["seeds"][1]["run"], "results/hrl-paper/rooms-seed1");
    assert_eq!(json["seeds"][1]["training"]["wall_s"], 960.0);
    for key in ["success", "spl", "collision", "timeout", "trials"] {
        assert!(json["seeds"][0]["summary"].get(key).is_some(), "{key}: {json}");
    }
    assert_eq!(json["seeds"][0]["summary"]["success"], 0.9);
    assert!(json["seeds"][0].get("episodes").is_none(), "the trials are in trials/*.csv, not table.json");
    assert_eq!(json["mean"]["seeds"], 3);
    assert_eq!(json["mean"]["success"]["high"], 1.0);
    assert!(json["mean"]["success"]["low"].as_f64().unwrap() < 0.93);
}

#[test]
fn the_budget_line_tells_columns_apart_when_they_trained_unlike() {
    let mut flat = seed("flat", "mazes", Some("results/flat/mazes"), 0, 5, 10);
    flat.training = Some(Training { seed: 0, steps: None, wall_s: Some(7200.0), threads: Some(1) });
    let mut no_metrics = seed("hrl", "mazes", Some("results/hrl-paper/mazes"), 0, 5, 10);
    no_metrics.training = Some(Training { seed: 0, steps: None, wall_s: None, threads: None });
    let cells = vec![
        cell("flat", "mazes", Some("results/flat/mazes"), "", vec![flat]),
        cell("hrl-paper", "mazes", Some("results/hrl-paper/mazes"), "", vec![seed("hrl", "mazes", Some("results/hrl-paper/mazes"), 0, 5, 10), no_metrics]),
    ];
    let md = table_md(&cells, "cmd");
    let line = row(&md, "- mazes, every seed: ");
    assert!(line.starts_with("- mazes, every seed: 15–120 min, wall clock not recorded for 1, 1 thread, threads not recorded for 2. By column: "), "{line}");
    assert!(line.contains("flat, beyond the paper: 1 seed, 120 min, 1 thread;"), "{line}");
    assert!(line.contains("hierarchical, paper's design: 2 seeds, 15 min, wall clock not recorded for 1, threads not recorded."), "{line}");
    let detail = row(&md, "| mazes | hierarchical, paper's design | `results/hrl-paper/mazes` | wall clock not recorded, seed 0 |");
    assert!(detail.contains("| as above |"), "{detail}");
}

#[test]
fn a_p3_trained_after_the_fact_is_named_beyond_the_paper() {
    use hrlnav::report::p3_beyond_paper;
    let paper = hrlnav::train::RunConfig::from_toml_str("agent = \"hrl\"\n", "t").unwrap().run.hrl.p3;
    assert_eq!(p3_beyond_paper(&paper), None, "the paper's p3: the far latent alone");
    let nearest = hrlnav::agent::hrl::P3Settings { target_sectors: 1, far_latent: false, ..paper.clone() };
    assert_eq!(p3_beyond_paper(&nearest).unwrap(), "p3 (retrained by train-p3) sees the target's nearest return instead of the far latent");
    let sectors = hrlnav::agent::hrl::P3Settings { target_sectors: 4, ..paper.clone() };
    assert_eq!(p3_beyond_paper(&sectors).unwrap(), "p3 (retrained by train-p3) sees the target's returns in 4 sectors beside the far latent");
    // The near latent is L2's observation, the paper's input: nothing to name.
    let near = hrlnav::agent::hrl::P3Settings { near_latent: true, far_latent: false, ..paper.clone() };
    assert_eq!(p3_beyond_paper(&near), None, "the near latent is the paper's");
    let cells = hrlnav::agent::hrl::P3Settings { near_cells: 12, far_latent: false, ..paper };
    assert_eq!(p3_beyond_paper(&cells).unwrap(), "p3 (retrained by train-p3) sees the near grid's central 12 × 12 cells instead of the far latent");
}

#[test]
fn a_paper_design_run_that_adds_anything_is_refused_before_it_is_evaluated() {
    let results = std::env::temp_dir().join(format!("hrlnav-report-paper-{}", std::process::id()));
    let dir = results.join("hrl-paper/rooms");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("config.toml"), "agent = \"hrl\"\n[hrl]\nl2_lidar_sectors = 16\n").unwrap();
    let req = one_trial(&results, Some(0.03));
    let err = format!("{:#}", hrlnav::report::run(&req).unwrap_err());
    assert!(err.contains("hrl-paper/rooms: the paper's design adds nothing, but this run has: L2 sees 16 lidar sectors"), "{err}");
    assert!(!results.join("table.md").exists());
}

#[test]
fn beyond_the_paper_names_what_a_run_config_adds() {
    let design = |text: &str| hrlnav::report::beyond_paper(&hrlnav::train::RunConfig::from_toml_str(text, "t").unwrap().run, None);
    assert_eq!(design("agent = \"hrl\"\n"), "");
    assert_eq!(design("agent = \"flat\"\n[flat]\nshield_margin = 0.03\n"), "safety filter (3 cm)");
    assert_eq!(design("agent = \"hrl\"\n[hrl]\nl2_lidar_sectors = 16\nshield_margin = 0.03\n"), "L2 sees 16 lidar sectors; safety filter (3 cm)");
    assert_eq!(
        design("agent = \"hrl\"\n[hrl]\nl2_lidar_sectors = 16\nl2_target_sectors = true\n"),
        "L2 sees 16 lidar sectors and the target's returns per sector"
    );
    assert_eq!(design("agent = \"hrl\"\n[hrl]\nl3_target_sectors = 16\n"), "L3 sees the target's returns in 16 sectors");
    assert_eq!(
        design("agent = \"hrl\"\n[hrl]\nl3_lidar_sectors = 16\nl3_target_sectors = 16\n[hrl.l3]\ngamma = 0.98\n"),
        "L3 sees 16 lidar sectors; L3 sees the target's returns in 16 sectors; L3 discounts by 0.98"
    );
    assert_eq!(design("agent = \"hrl\"\n[hrl]\nl3_trail = 8\n"), "L3 sees where it issued its last 8 goals");
    assert_eq!(
        design("agent = \"hrl\"\n[hrl]\nl3_trail = 8\nl3_visits = 7\n"),
        "L3 sees where it issued its last 8 goals; L3 sees a 7 × 7 map of where it issued goals (1 m cells)"
    );
    assert_eq!(
        design("agent = \"hrl\"\n[hrl]\nl3_trail = 8\n[train]\ncollisions_end_episodes = false\n"),
        "L3 sees where it issued its last 8 goals; collisions did not end training episodes"
    );
    assert_eq!(design("agent = \"flat\"\n[train]\ncollisions_end_episodes = false\n"), "collisions did not end training episodes");
    assert_eq!(
        design("agent = \"hrl\"\n[hrl]\nl3_trail = 8\nl3_frontier = true\n"),
        "L3 sees where it issued its last 8 goals; L3 sees the first goal range of its path to the nearest frontier of its own lidar map, \
         or to the target once seen"
    );
    // The hierarchy's settings do not describe a flat run.
    assert_eq!(design("agent = \"flat\"\n[hrl]\nl2_lidar_sectors = 16\n"), "");
    assert_eq!(design("agent = \"flat\"\n[flat]\nlidar_sectors = 16\nshield_margin = 0.03\n"), "sees 16 lidar sectors; safety filter (3 cm)");
    // Deployed behind a filter it did not train with; one it trained with stays its own.
    let deployed = |text: &str| hrlnav::report::beyond_paper(&hrlnav::train::RunConfig::from_toml_str(text, "t").unwrap().run, Some(0.05));
    assert_eq!(deployed("agent = \"flat\"\n"), "safety filter at evaluation only (5 cm)");
    assert_eq!(deployed("agent = \"hrl\"\n[hrl]\nshield_margin = 0.03\n"), "safety filter (3 cm)");
}

#[test]
fn the_seeds_of_a_cell_are_its_run_folder_and_its_seed_k_siblings() {
    use hrlnav::report::seeds::{seed_folders, seed_index};
    assert_eq!(seed_index("rooms-seed2", "rooms"), Some(2));
    assert_eq!(seed_index("rooms-seed10", "rooms"), Some(10));
    for other in ["rooms", "rooms-seed0", "rooms-seed", "rooms-seedx", "rooms-seed1-old", "mazes-seed1", "rooms-seed+1"] {
        assert_eq!(seed_index(other, "rooms"), None, "{other}");
    }
    let results = std::env::temp_dir().join(format!("hrlnav-report-seeds-{}", std::process::id()));
    let runs = results.join("hrl");
    for (name, run) in [("rooms", true), ("rooms-seed10", true), ("rooms-seed2", true), ("rooms-seed3", false), ("rooms-old", true), ("mazes-seed1", true)] {
        std::fs::create_dir_all(runs.join(name)).unwrap();
        if run {
            std::fs::write(runs.join(name).join("config.toml"), "agent = \"hrl\"\n").unwrap();
        }
    }
    let found: Vec<(u32, String)> =
        seed_folders(&runs.join("rooms")).unwrap().into_iter().map(|s| (s.index, s.dir.file_name().unwrap().to_string_lossy().into_owned())).collect();
    assert_eq!(found, [(0, "rooms".to_string()), (2, "rooms-seed2".into()), (10, "rooms-seed10".into())], "in the order of k; seed3 has no config yet");
    let mazes: Vec<u32> = seed_folders(&runs.join("mazes")).unwrap().iter().map(|s| s.index).collect();
    assert_eq!(mazes, [1], "a first folder still missing leaves the further seeds");
    assert!(seed_folders(&results.join("flat/rooms")).unwrap().is_empty());
    std::fs::remove_dir_all(&results).unwrap();
}

#[test]
fn a_further_seed_needs_a_seed_of_its_own_and_its_cells_recipe_before_anything_is_evaluated() {
    let refusal = |name: &str, seed1: &str| {
        let results = std::env::temp_dir().join(format!("hrlnav-report-{name}-{}", std::process::id()));
        for (dir, text) in [("hrl-paper/rooms", "agent = \"hrl\"\n"), ("hrl-paper/rooms-seed1", seed1)] {
            std::fs::create_dir_all(results.join(dir)).unwrap();
            std::fs::write(results.join(dir).join("config.toml"), text).unwrap();
        }
        let req = one_trial(&results, None);
        let err = format!("{:#}", hrlnav::report::run(&req).unwrap_err());
        assert!(!results.join("trials").exists(), "nothing was evaluated: {err}");
        std::fs::remove_dir_all(&results).unwrap();
        err
    };
    let same = refusal("same-seed", "agent = \"hrl\"\n");
    assert!(same.contains("hrl-paper/rooms-seed1 trained with train.seed = 0, as ") && same.contains("needs a seed of its own"), "{same}");
    let other = refusal("other-recipe", "agent = \"hrl\"\n[train]\nseed = 1\nsteps = 5\n");
    assert!(other.contains("hrl-paper/rooms-seed1 is not a further training seed of ") && other.contains("beyond train.seed ([train] `steps = "), "{other}");
    assert!(other.ends_with("against `steps = 5`)"), "{other}");
}

#[test]
fn training_budgets_are_read_from_metrics_and_the_readmes_command() {
    use hrlnav::report::seeds::{last_step_and_wall, threads_from_readme};
    // The threads of a stops.json's last stop (what the report reads before a README).
    let threads_from_stops = |text: &str| hrlnav::train::stop::parse(text).map(|stops| stops.last().and_then(|s| s.threads));
    let stops =
        r#"[{"reason": "minutes", "step": 5, "wall_s": 60.0, "minutes": 1.0}, {"reason": "steps", "step": 9, "wall_s": 99.0, "minutes": null, "threads": 1}]"#;
    assert_eq!(threads_from_stops(stops).unwrap(), Some(1), "the last stop's");
    assert_eq!(threads_from_stops(r#"[{"reason": "steps", "step": 9, "wall_s": 9.0, "minutes": null}]"#).unwrap(), None, "runs before the field");
    assert!(threads_from_stops("{").is_err(), "a corrupt record says so");
    let csv = "step,episodes,wall_s,sim_s\n51200,1912,9.0,1.3\n4505600,40460,925.6,0.98\n\n";
    assert_eq!(last_step_and_wall(csv), Some((4_505_600, 925.6)));
    assert_eq!(last_step_and_wall("step,episodes\n1,2\n"), None, "no wall_s column");
    assert_eq!(last_step_and_wall("step,wall_s\n"), None, "no row");
    let readme = "# A run\n\nTrained: `hrlnav train --config c.toml --out r\n--threads 1` (the\nshipped encoders)\n\nLater: --threads 4\n";
    assert_eq!(threads_from_readme(readme), Some(1));
    assert_eq!(threads_from_readme("Trained: `scripts/cell-runs.sh`\n\nbench --threads 2\n"), None, "only the Trained: paragraph counts");
    assert_eq!(threads_from_readme("no command\n"), None);
}

#[test]
fn the_report_evaluates_every_seed_k_sibling_on_the_same_trials() {
    // The committed paper-design hierarchy, and a copy of it as a further seed (its config's
    // train.seed changed): two evaluations of one trial each, no training.
    let results = std::env::temp_dir().join(format!("hrlnav-report-two-seeds-{}", std::process::id()));
    for name in ["rooms", "rooms-seed1"] {
        let dir = results.join("hrl-paper").join(name);
        std::fs::create_dir_all(&dir).unwrap();
        // The files a run deploys from, not its failures/ pictures.
        for path in std::fs::read_dir("results/hrl-paper/rooms").unwrap().map(|e| e.unwrap().path()).filter(|p| p.is_file()) {
            std::fs::copy(&path, dir.join(path.file_name().unwrap())).unwrap();
        }
    }
    let config = results.join("hrl-paper/rooms-seed1/config.toml");
    let text = std::fs::read_to_string(&config).unwrap();
    let train = text.find("\n[train]\n").expect("a [train] table");
    let seed = train + text[train..].find("\nseed = 0\n").expect("train.seed = 0");
    std::fs::write(&config, format!("{}\nseed = 1\n{}", &text[..seed], &text[seed + "\nseed = 0\n".len()..])).unwrap();
    let req = one_trial(&results, None);
    let md = hrlnav::report::run(&req).unwrap();
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(results.join("table.json")).unwrap()).unwrap();
    for world in ["rooms", "lab"] {
        let cell = json.as_array().unwrap().iter().find(|c| c["agent"] == "hrl-paper" && c["world"] == world).unwrap();
        let runs: Vec<&str> = cell["seeds"].as_array().unwrap().iter().map(|s| s["run"].as_str().unwrap()).collect();
        assert!(runs.len() == 2 && runs[0].ends_with("hrl-paper/rooms") && runs[1].ends_with("hrl-paper/rooms-seed1"), "{world}: {runs:?}");
        assert_eq!(cell["seeds"][1]["training"]["seed"], 1);
        assert_eq!(cell["mean"]["seeds"], 2);
        // The same policy on the same trial: the seeds agree, and the mean is theirs.
        assert_eq!(cell["seeds"][0]["summary"]["success"], cell["seeds"][1]["summary"]["success"]);
        assert_eq!(cell["mean"]["success"]["mean"], cell["seeds"][0]["summary"]["success"]);
    }
    assert!(row(&md, "| rooms | success |").contains(" (2 seeds) / 0.969"), "{md}");
    for file in ["trials/hrl-paper-rooms-seed1.csv", "trials/hrl-paper-rooms-seed1-p3-stop.csv", "trials/hrl-paper-lab-seed1.csv"] {
        assert!(results.join(file).is_file(), "{file}");
    }
    for file in ["eval.json", "eval-p3-stop.json", "eval-lab.json"] {
        assert!(results.join("hrl-paper/rooms-seed1").join(file).is_file(), "{file}");
    }
    std::fs::remove_dir_all(&results).unwrap();
}

/// The report of one trial per cell over the run folders under `results`.
fn one_trial(results: &std::path::Path, shield_margin: Option<f32>) -> hrlnav::report::ReportRequest {
    hrlnav::report::ReportRequest {
        results: results.to_path_buf(),
        trials: Some(1),
        seed: None,
        out: results.join("table.md"),
        shield_margin,
        reuse_evaluations: false,
    }
}

//! `hrlnav report`'s table: ours beside the paper's Table 1, shortfalls marked, missing runs
//! shown as such.

use hrlnav::eval::Summary;
use hrlnav::report::{Cell, PAPER, table_md};
use hrlnav::sim::EpisodeInfo;

fn summary(agent: &str, world: &str, successes: usize, trials: usize) -> Summary {
    let ep =
        |success: bool| EpisodeInfo { success, collision: !success, timeout: false, steps: 10, return_env: 0.0, path_length: 2.0, shortest_path: Some(1.0) };
    let episodes: Vec<EpisodeInfo> = (0..trials).map(|k| ep(k < successes)).collect();
    Summary::new(agent, world, 1_000_000, &episodes)
}

#[test]
fn the_table_puts_both_designs_beside_the_paper_and_bolds_only_what_reaches_it() {
    let cell = |agent: &str, world: &str, run: Option<&str>, beyond: &str, s: Option<Summary>| Cell {
        agent: agent.into(),
        world: world.into(),
        run: run.map(Into::into),
        beyond_paper: beyond.into(),
        summary: s,
        p3_stop: None,
    };
    let cells = vec![
        cell("random", "rooms", None, "", Some(summary("random", "rooms", 1, 10))),
        cell("hrl-paper", "rooms", Some("results/hrl-paper/rooms"), "", Some(summary("hrl", "rooms", 10, 10))),
        cell("hrl", "rooms", Some("results/hrl/rooms"), "safety filter (3 cm)", Some(summary("hrl", "rooms", 5, 10))),
        cell("flat", "mazes", Some("results/flat/mazes"), "", None),
        cell("frontier", "mazes", None, hrlnav::report::FRONTIER, Some(summary("frontier", "mazes", 8, 10))),
        Cell {
            p3_stop: Some(summary("hrl", "lab", 9, 10)),
            ..cell("hrl", "lab", Some("results/hrl/rooms"), "safety filter (3 cm)", Some(summary("hrl", "lab", 10, 10)))
        },
    ];
    let md = table_md(&cells, "cargo run --release -- report");
    let row = |prefix: &str| md.lines().find(|l| l.starts_with(prefix)).unwrap_or_else(|| panic!("no row {prefix:?} in\n{md}")).to_string();
    let header = row("| env | metric |");
    let order = ["random walker", "flat, paper's design", "hierarchical, paper's design", "flat, beyond the paper", "hierarchical, beyond the paper"];
    let at: Vec<usize> = order.iter().map(|l| header.find(&format!(" {l} (ours / paper) |")).unwrap_or_else(|| panic!("{l}: {header}"))).collect();
    assert!(at.windows(2).all(|w| w[0] < w[1]), "the paper's design comes first: {header}");
    let rooms_success: Vec<String> = row("| rooms | success |").split('|').map(|c| c.trim().to_string()).collect();
    // Cells: "", env, metric, then the five columns.
    assert_eq!(rooms_success[3], "0.100 / 0.016", "the random walker calibrates the worlds: neither bold nor short");
    assert_eq!(rooms_success[4], "not trained / 0.664");
    assert_eq!(rooms_success[5], "**1.000** / 0.969");
    assert_eq!(rooms_success[7], "0.500 / 0.969 (short)", "short of the paper: not bold");
    // SPL of a success with path 2 m against a shortest 1 m is 0.5 per success.
    assert!(row("| rooms | SPL |").contains("| 0.250 / 0.782 (short) |"));
    assert!(row("| mazes | success |").contains("not trained / 0.342"));
    assert!(md.contains("Every cell: 10 trials, evaluation seeds 1000000…1000009"), "the trials are stated: {md}");
    assert!(md.contains("What the columns beyond the paper add: rooms hierarchical, beyond the paper: safety filter (3 cm)."), "{md}");
    assert!(row("| rooms | hierarchical, beyond the paper |").contains("| safety filter (3 cm) | 0.500 |"), "{md}");
    // Every summary's trials lie 1 m from the target: all in the first band.
    assert!(md.contains("| env | agent | 0-5 m | 5-10 m | 10-15 m | 15-20 m | 20+ m |\n"), "{md}");
    assert!(md.contains("| rooms | hierarchical, paper's design | 1.000 (10) | — | — | — | — |\n"), "{md}");
    // The explorer has no paper cell: a Details row and a sentence, no column of Table 1.
    assert!(row("| mazes | frontier explorer | — | not learned").contains("| 0.800 | 0.400 |"), "{md}");
    assert!(md.contains("yardstick that is not learned") && !header.contains("frontier"), "{md}");
    assert_eq!(PAPER.len(), 6);
    // §4.3: the lab room's own section, beside the paper's 1.0 / 0.738, with p3 stopping it.
    let lab = row("| hierarchical, beyond the paper | `results/hrl/rooms` |");
    assert!(lab.contains("| **1.000** / 1.000 | 0.500 / 0.738 (short) | 0.000 | 0.000 | 0.900 / 0.450 |"), "{lab}");
    assert!(row("| lab | hierarchical, beyond the paper |").ends_with("| 0.900 / 0.450 |"), "the Details' p3 stops column: {md}");
    assert!(!row("| rooms | hierarchical, beyond the paper |").ends_with("/ 0.450 |"), "no p3 stops evaluated: an empty cell");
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
    let req = hrlnav::report::ReportRequest { results: results.clone(), trials: Some(1), seed: None, out: results.join("table.md"), shield_margin: Some(0.03) };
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

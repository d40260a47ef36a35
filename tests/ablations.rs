//! `hrlnav ablations`: the ablation table is generated from the run folders' own records
//! (README heading, config, eval.json, metrics.csv), one row per folder, and the committed
//! `docs/ablations.md` is what the command writes from the committed `results/`.

mod common;

use std::fs;
use std::path::Path;

use hrlnav::ablations::{collect, relative, table_md, write};
use hrlnav::eval::Summary;
use hrlnav::sim::EpisodeInfo;

fn run_folder(dir: &Path, config: &str, readme: &str, eval: Option<&str>, metrics: Option<&str>) {
    fs::create_dir_all(dir).unwrap();
    fs::write(dir.join("config.toml"), config).unwrap();
    fs::write(dir.join("README.md"), readme).unwrap();
    if let Some(e) = eval {
        fs::write(dir.join("eval.json"), e).unwrap();
    }
    if let Some(m) = metrics {
        fs::write(dir.join("metrics.csv"), m).unwrap();
    }
}

const EVAL: &str = r#"{"agent":"hrl","env":"mazes","trials":200,"success":0.5,"spl":0.25,"collision":0.125,"timeout":0.375,"mean_path_length":1.0}"#;

/// A results folder: one headline run, an evaluated ablation in mazes, an unevaluated one in
/// rooms, a flat one, and one evaluated on the worlds of another config.
fn fixture(name: &str) -> std::path::PathBuf {
    let root = common::scratch("ablations", name);
    let results = root.join("results");
    run_folder(
        &results.join("hrl/rooms"),
        "agent = \"hrl\"\n[hrl]\nl2_lidar_sectors = 16\nshield_margin = 0.03\n",
        "# The headline rooms run\n\nEvaluated: `hrlnav eval --env rooms --agent hrl --run results/hrl/rooms --trials 1000 --json`\n",
        Some(EVAL),
        Some("step,episodes,wall_s\n5000,10,12.5\n1600000,900,4686.2\n"),
    );
    run_folder(
        &results.join("ablations/hrl-trail/mazes"),
        "agent = \"hrl\"\n[hrl]\nl3_trail = 8\n",
        "# Does a memory of its last goals help L3 explore?\n\nBaseline: the headline run.\n\n\
         Evaluated: `hrlnav eval --env mazes --agent hrl --run . --trials 200 --json --shield-margin 0.03`\n",
        Some(EVAL),
        Some("step,wall_s\n3820000,7298.4\n"),
    );
    run_folder(&results.join("ablations/hrl-trail/rooms"), "agent = \"hrl\"\n", "# Unevaluated | with a bar\n", None, None);
    run_folder(&results.join("ablations/flat-paper-obs/mazes"), "agent = \"flat\"\n", "# The paper's flat observation\n", Some(EVAL), None);
    run_folder(
        &results.join("ablations/hrl-old/rooms"),
        "agent = \"hrl\"\n",
        "# On older worlds?\n\nEvaluated: `hrlnav eval --env rooms --agent hrl --run . --trials 1000 --json --config configs/worlds-uncalibrated.toml`\n",
        Some(EVAL),
        None,
    );
    root
}

#[test]
fn every_run_folder_is_one_row_read_from_its_own_records() {
    let root = fixture("rows");
    let out = root.join("docs/ablations.md");
    let md = write(&root.join("results"), &out).unwrap();
    assert_eq!(fs::read_to_string(&out).unwrap(), md, "the page is written to --out");
    let rows: Vec<&str> = md.lines().filter(|l| l.starts_with("| rooms |") || l.starts_with("| mazes |")).collect();
    assert_eq!(rows.len(), 5, "{md}");
    // Headline first, then rooms before mazes, names sorted within a world.
    assert!(rows[0].starts_with("| rooms | [**hrl/rooms** (headline)](../results/hrl/rooms) | The headline rooms run |"), "{}", rows[0]);
    assert!(rows[0].contains("| L2 sees 16 lidar sectors; safety filter (3 cm) |"), "{}", rows[0]);
    assert!(rows[0].ends_with("| 0.500 | 0.250 | 0.125 | 0.375 | 200 | 1.60 M | 4686 s |"), "{}", rows[0]);
    assert!(rows[1].starts_with("| rooms | [hrl-trail](../results/ablations/hrl-trail/rooms) | Unevaluated \\| with a bar |"), "{}", rows[1]);
    assert!(rows[1].contains("| not evaluated | | | | | — | — |"), "{}", rows[1]);
    assert!(rows[2].starts_with("| mazes | [flat-paper-obs](../results/ablations/flat-paper-obs/mazes) | The paper's flat observation |  |"), "{}", rows[2]);
    assert!(
        rows[3].starts_with("| mazes | [hrl-trail](../results/ablations/hrl-trail/mazes) | Does a memory of its last goals help L3 explore? |"),
        "{}",
        rows[3]
    );
    // The README's eval line names the margin it was deployed behind.
    assert!(rows[3].contains("| L3 sees where it issued its last 8 goals; safety filter at evaluation only (3 cm) |"), "{}", rows[3]);
    assert!(rows[3].ends_with("| 3.82 M | 7298 s |"), "{}", rows[3]);
    // A run evaluated on other worlds is in a section of its own, after the defaults' rows.
    assert!(rows[4].starts_with("| rooms | [hrl-old](../results/ablations/hrl-old/rooms) | On older worlds? |"), "{}", rows[4]);
    let defaults = md.find("\n## On the embedded defaults' worlds\n").expect("the defaults' section");
    let other = md.find("\n## On the worlds of `configs/worlds-uncalibrated.toml`\n").expect("a section per --config");
    assert!(defaults < md.find(rows[0]).unwrap() && md.find(rows[3]).unwrap() < other && other < md.find(rows[4]).unwrap(), "{md}");
    assert_eq!(md.matches("| world | run |").count(), 2, "one table per section: {md}");
}

#[test]
fn a_searchs_record_is_no_row() {
    // examples/ray_search.py's record: judged on validation seeds, with trial folders below.
    let root = fixture("search");
    let search = root.join("results/ablations/search-hrl-paper/rooms");
    fs::create_dir_all(search.join("trials/t0")).unwrap();
    fs::write(search.join("space.json"), "{}").unwrap();
    let rows = collect(&root.join("results")).unwrap();
    assert!(rows.iter().all(|r| r.name != "search-hrl-paper"), "{:?}", rows.iter().map(|r| &r.name).collect::<Vec<_>>());
    assert_eq!(rows.len(), 5, "the fixture's rows alone");
    // Without the record's mark the folder is a run, and an incomplete one an error.
    fs::remove_file(search.join("space.json")).unwrap();
    assert!(collect(&root.join("results")).is_err());
}

#[test]
fn a_folder_without_a_question_or_with_a_broken_eval_json_is_an_error_naming_the_file() {
    let root = fixture("errors");
    let readme = root.join("results/ablations/hrl-trail/rooms/README.md");
    fs::write(&readme, "no heading here\n").unwrap();
    let err = format!("{:#}", collect(&root.join("results")).unwrap_err());
    assert!(err.contains(&readme.display().to_string()) && err.contains("heading"), "{err}");
    fs::write(&readme, "# Fixed\n").unwrap();
    let eval = root.join("results/ablations/hrl-trail/mazes/eval.json");
    fs::write(&eval, "{\"success\": 1.0}").unwrap();
    let err = format!("{:#}", collect(&root.join("results")).unwrap_err());
    assert!(err.contains(&eval.display().to_string()), "{err}");
}

#[test]
fn the_report_records_what_it_evaluated_as_the_run_folders_eval_json() {
    let root = fixture("write-eval");
    let dir = root.join("results/ablations/hrl-trail/rooms");
    let ep =
        |success: bool| EpisodeInfo { success, collision: false, timeout: !success, steps: 10, return_env: 0.0, path_length: 2.0, shortest_path: Some(1.0) };
    let episodes: Vec<EpisodeInfo> = (0..8).map(|k| ep(k < 6)).collect();
    let summary = Summary::new("hrl", "rooms", 1_000_000, &episodes);
    hrlnav::report::write_eval(&dir.join("eval.json"), &summary).unwrap();
    let text = fs::read_to_string(dir.join("eval.json")).unwrap();
    assert_eq!(text, format!("{}\n", serde_json::to_string(&summary).unwrap()), "the line `hrlnav eval --json` prints");
    let rows = collect(&root.join("results")).unwrap();
    let row = rows.iter().find(|r| r.name == "hrl-trail" && r.world == "rooms").unwrap();
    let eval = row.eval.as_ref().expect("read back");
    assert_eq!((eval.trials, eval.success, eval.timeout), (8, 0.75, 0.25));
}

#[test]
fn links_are_relative_to_the_page() {
    assert_eq!(relative(Path::new("docs"), Path::new("results/hrl/rooms")), Path::new("../results/hrl/rooms"));
    assert_eq!(relative(Path::new("."), Path::new("results/hrl/rooms")), Path::new("results/hrl/rooms"));
    assert_eq!(relative(Path::new("results/hrl"), Path::new("results/ablations/x")), Path::new("../ablations/x"));
}

#[test]
fn the_committed_ablation_table_is_what_the_command_writes() {
    let rows = collect(Path::new("results")).unwrap();
    assert!(rows.iter().filter(|r| !r.headline).count() >= 20, "every ablation folder is a row");
    let committed = fs::read_to_string("docs/ablations.md").unwrap();
    assert_eq!(committed, table_md(&rows, Path::new("docs")), "docs/ablations.md is stale: run `hrlnav ablations`");
}

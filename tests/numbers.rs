//! The figures README.md and docs/*.md copy from a result file are that file's. A copy is a
//! Markdown link whose text is the figures and whose target says where they are:
//!
//! - `[0.984 / 0.880](results/table.md#hrl-rooms)`: Table 1's cell of the column `hrl` in
//!   `rooms`, success / SPL (one figure: success), read from `results/table.json` beside it
//!   as `table.md` shows it (the mean over the cell's seeds). `#<column>-<world>-<figures>`
//!   names the figures, comma-separated, from `success`, `spl`, `collision`, `timeout`,
//!   `p3_stop_success`, `p3_stop_spl` (`#hrl-lab-timeout`); `-p3_stop` is the last two, the
//!   figures of the episodes `p3` stopped (`#hrl-lab-p3_stop`).
//! - `[0.515](results/vae/far/eval.json#occupied_iou)`: the fields of a JSON object file (a
//!   run's `eval.json`), one per figure, comma-separated.
//!
//! A figure agrees when the file's value, rounded to the figure's decimals, reads the same.
//! Figures from other worlds or trials say so in words beside them and are not checked here;
//! but a success / SPL pair that is some Table 1 cell's and not linked to it is taken for an
//! unmarked copy of it.

use std::path::{Path, PathBuf};

use hrlnav::eval::Summary;
use hrlnav::report::{COLUMNS, Cell, CellFigures, FIGURES, SHORT, SeedRun, read_table, table_md};
use hrlnav::sim::EpisodeInfo;

/// README.md and docs/*.md.
fn markdown_files() -> Vec<PathBuf> {
    let mut files = vec![PathBuf::from("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir("docs").unwrap().map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|e| e == "md")).collect();
    docs.sort();
    files.extend(docs);
    files
}

/// A Markdown link: the line it starts on, its text (whitespace folded) and its target.
#[derive(Debug, Clone, PartialEq)]
struct Link {
    line: usize,
    text: String,
    target: String,
}

/// The links `[text](target)` of `md`, a text wrapped over lines included.
fn links(md: &str) -> Vec<Link> {
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(k) = md[from..].find("](") {
        let mid = from + k;
        let Some(close) = md[mid + 2..].find(')') else { break };
        if let Some(open) = md[from..mid].rfind('[').map(|o| from + o) {
            out.push(Link {
                line: md[..open].matches('\n').count() + 1,
                text: md[open + 1..mid].split_whitespace().collect::<Vec<_>>().join(" "),
                target: md[mid + 2..mid + 2 + close].trim().to_string(),
            });
        }
        from = mid + 2 + close;
    }
    out
}

/// The figures of a link's text, `0.984 / **0.880**` → `["0.984", "0.880"]`; `None` where
/// the text is not figures alone.
fn figures(text: &str) -> Option<Vec<String>> {
    let plain = text.replace(['*', '`'], "");
    let parts: Vec<String> = plain.split(" / ").map(|p| p.trim().to_string()).collect();
    let number = |p: &str| {
        let digits = p.strip_prefix('-').unwrap_or(p);
        !digits.is_empty() && digits.split('.').count() <= 2 && digits.split('.').all(|d| !d.is_empty() && d.chars().all(|c| c.is_ascii_digit()))
    };
    parts.iter().all(|p| number(p)).then_some(parts)
}

/// `value` read as `figure` reads: rounded to its decimals.
fn agrees(figure: &str, value: f64) -> bool {
    let decimals = figure.split('.').nth(1).map_or(0, str::len);
    format!("{value:.decimals$}") == figure
}

/// The column, world and figure names of a fragment `<column>-<world>[-<figures>]`, for
/// `n` figures.
fn cell_address(fragment: &str, n: usize) -> Result<(&'static str, &'static str, Vec<String>), String> {
    for world in ["rooms", "mazes", "lab"] {
        for col in &COLUMNS {
            let Some(rest) = fragment.strip_prefix(col.key).and_then(|r| r.strip_prefix('-')).and_then(|r| r.strip_prefix(world)) else { continue };
            let names: Vec<String> = match rest.strip_prefix('-') {
                Some("p3_stop") => ["p3_stop_success", "p3_stop_spl"][..n.min(2)].iter().map(|s| s.to_string()).collect(),
                Some(list) => list.split(',').map(str::to_string).collect(),
                None if rest.is_empty() => FIGURES[..n.min(2)].iter().map(|s| s.to_string()).collect(),
                None => continue,
            };
            if let Some(bad) = names.iter().find(|f| !FIGURES.contains(&f.as_str())) {
                return Err(format!("no figure {bad:?} (one of {FIGURES:?})"));
            }
            if names.len() != n {
                return Err(format!("{n} figures in the text, {} named ({})", names.len(), names.join(", ")));
            }
            return Ok((col.key, world, names));
        }
    }
    Err("not `<column>-<world>[-<figures>]` with a column of Table 1 and rooms, mazes or lab".into())
}

/// What one quote of `file` says against its source, `Ok(true)` where it is a quote and agrees,
/// `Ok(false)` where the link is no quote.
fn check_quote(file: &Path, link: &Link) -> Result<bool, String> {
    let Some((path, fragment)) = link.target.split_once('#') else { return Ok(false) };
    let (table, json) = (path.ends_with("table.md"), path.ends_with(".json"));
    if !table && !json {
        return Ok(false);
    }
    let figures = figures(&link.text).ok_or("a quote's text is its figures, `a` or `a / b`")?;
    let mut source = file.parent().unwrap_or(Path::new("")).join(path);
    let values: Vec<(String, Option<f64>)> = if table {
        let (col, world, names) = cell_address(fragment, figures.len())?;
        source.set_extension("json");
        let json = &source;
        let text = std::fs::read_to_string(json).map_err(|e| format!("{}: {e}", json.display()))?;
        let cells = read_table(&text).map_err(|e| format!("{}: {e:#}", json.display()))?;
        let cell: &CellFigures =
            cells.iter().find(|c| c.agent == col && c.world == world).ok_or_else(|| format!("{} has no cell {col} in {world}", json.display()))?;
        names.iter().map(|n| (format!("{col} {world} {n}"), cell.figure(n))).collect()
    } else {
        let text = std::fs::read_to_string(&source).map_err(|e| format!("{}: {e}", source.display()))?;
        let value: serde_json::Value = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", source.display()))?;
        let keys: Vec<&str> = fragment.split(',').collect();
        if keys.len() != figures.len() {
            return Err(format!("{} figures in the text, {} fields named", figures.len(), keys.len()));
        }
        keys.iter().map(|k| (k.to_string(), value.get(k).and_then(serde_json::Value::as_f64))).collect()
    };
    for (figure, (name, value)) in figures.iter().zip(&values) {
        match value {
            None => return Err(format!("{} has no figure {name}", source.display())),
            Some(v) if !agrees(figure, *v) => return Err(format!("{figure} where {} has {name} = {v}", source.display())),
            Some(_) => {}
        }
    }
    Ok(true)
}

/// The quotes of `file` (text `md`) checked: how many, per source kind (table, JSON), and
/// every disagreement as `file:line: [text](target): why`.
fn check_file(file: &Path, md: &str) -> ([usize; 2], Vec<String>) {
    let mut counts = [0, 0];
    let mut problems = Vec::new();
    for link in links(md) {
        match check_quote(file, &link) {
            Ok(true) => counts[usize::from(!link.target.split('#').next().unwrap().ends_with("table.md"))] += 1,
            Ok(false) => {}
            Err(why) => problems.push(format!("{}:{}: [{}]({}): {why}", file.display(), link.line, link.text, link.target)),
        }
    }
    (counts, problems)
}

#[test]
fn every_quoted_figure_is_its_result_files() {
    let mut counts = [0, 0];
    let mut problems = Vec::new();
    for file in markdown_files() {
        let (c, p) = check_file(&file, &std::fs::read_to_string(&file).unwrap());
        counts = [counts[0] + c[0], counts[1] + c[1]];
        problems.extend(p);
    }
    assert!(problems.is_empty(), "quotes that disagree with their source (copy the figure from it, or say where else it comes from):\n{}", problems.join("\n"));
    assert!(counts[0] >= 20 && counts[1] >= 5, "only {counts:?} quotes of table.md and JSON files found: is the parser broken?");
}

/// The success / SPL pairs `a / b` of a line, three decimals each, bold marks dropped.
fn pairs(line: &str) -> Vec<(String, String)> {
    let plain = line.replace('*', "");
    let words: Vec<&str> = plain.split_whitespace().collect();
    let three = |w: &str| {
        let w = w.trim_matches(|c: char| !c.is_ascii_digit());
        (w.len() == 5 && w.as_bytes()[1] == b'.' && w.chars().filter(|c| c.is_ascii_digit()).count() == 4).then(|| w.to_string())
    };
    words.windows(3).filter(|w| w[1] == "/").filter_map(|w| Some((three(w[0])?, three(w[2])?))).collect()
}

#[test]
fn no_table_cell_is_copied_without_its_link() {
    let cells = read_table(&std::fs::read_to_string("results/table.json").unwrap()).unwrap();
    let shown: Vec<(String, String, &CellFigures)> = cells.iter().map(|c| (format!("{:.3}", c.success), format!("{:.3}", c.spl), c)).collect();
    let mut unmarked = Vec::new();
    for file in markdown_files() {
        let md = std::fs::read_to_string(&file).unwrap();
        // The quotes' own text goes, so that what is left is unmarked.
        let mut rest = md.clone();
        for link in links(&md).iter().filter(|l| l.target.contains("table.md#")) {
            rest = rest.replacen(&format!("[{}]", link.text), "[quote]", 1);
        }
        for (k, line) in rest.lines().enumerate() {
            for (a, b) in pairs(line) {
                if a == b {
                    continue; // 0.000 / 0.000, 1.000 / 1.000: too common to be a copy
                }
                if let Some((_, _, c)) = shown.iter().find(|(s, p, _)| *s == a && *p == b) {
                    unmarked.push(format!(
                        "{}:{}: {a} / {b} is {} in {}: link it, [{a} / {b}](…results/table.md#{}-{})",
                        file.display(),
                        k + 1,
                        c.agent,
                        c.world,
                        c.agent,
                        c.world
                    ));
                }
            }
        }
    }
    assert!(unmarked.is_empty(), "copies of Table 1 cells without their link:\n{}", unmarked.join("\n"));
}

#[test]
fn the_quote_parser_reads_links_and_figures() {
    let md = "see [0.984 / **0.880**](results/table.md#hrl-rooms) and\n[a wrapped\nlink](docs/x.md), not (plain) text";
    let found = links(md);
    assert_eq!(found.len(), 2);
    assert_eq!(found[0], Link { line: 1, text: "0.984 / **0.880**".into(), target: "results/table.md#hrl-rooms".into() });
    assert_eq!((found[1].line, found[1].text.as_str()), (2, "a wrapped link"));
    assert_eq!(figures("0.984 / **0.880**"), Some(vec!["0.984".to_string(), "0.880".to_string()]));
    assert_eq!(figures("`hrl/rooms`"), None);
    assert_eq!(figures("0.9 / x"), None);
    assert!(agrees("0.880", 0.8802818) && agrees("0.88", 0.8802818) && !agrees("0.881", 0.8802818));
    assert_eq!(cell_address("hrl-paper-mazes", 2), Ok(("hrl-paper", "mazes", vec!["success".into(), "spl".into()])));
    assert_eq!(cell_address("hrl-lab-p3_stop_success,p3_stop_spl", 2).unwrap().2, ["p3_stop_success", "p3_stop_spl"]);
    assert_eq!(cell_address("hrl-lab-p3_stop", 2).unwrap().2, ["p3_stop_success", "p3_stop_spl"]);
    assert!(cell_address("hrl-rooms-spl", 2).is_err() && cell_address("sac-rooms", 1).is_err() && cell_address("hrl-rooms-speed", 1).is_err());
    assert_eq!(pairs("rooms **0.741** / 0.625, mazes 0.337 / 0.209; 3.17 / 3.70"), [("0.741".into(), "0.625".into()), ("0.337".into(), "0.209".into())]);
}

/// `trials` episodes of which the first `successes` reach the target (path 2 m against a
/// shortest 1 m: SPL's term 0.5) and the others collide.
fn seed(agent: &str, world: &str, index: u32, successes: usize, trials: usize) -> SeedRun {
    let ep =
        |success: bool| EpisodeInfo { success, collision: !success, timeout: false, steps: 10, return_env: 0.0, path_length: 2.0, shortest_path: Some(1.0) };
    let episodes: Vec<EpisodeInfo> = (0..trials).map(|k| ep(k < successes)).collect();
    let summary = Summary::new(agent, world, 1_000_000, &episodes);
    SeedRun { run: Some(format!("results/hrl/{world}").into()), index, training: None, summary, p3_stop: None, episodes, p3_episodes: Vec::new() }
}

/// A results folder with a table.json of the report's present layout: `hrl` in rooms over
/// two seeds (0.6 and 0.8 success, SPL half that), `flat` in mazes not trained.
fn fixture(name: &str) -> PathBuf {
    let root = std::env::temp_dir().join(format!("hrlnav-numbers-{name}-{}", std::process::id()));
    std::fs::create_dir_all(root.join("results")).unwrap();
    std::fs::create_dir_all(root.join("docs")).unwrap();
    let cells = vec![
        Cell::new("hrl", "rooms", Some("results/hrl/rooms".into()), "", vec![seed("hrl", "rooms", 0, 6, 10), seed("hrl", "rooms", 1, 8, 10)]),
        Cell::new("flat", "mazes", Some("results/flat/mazes".into()), "", vec![]),
    ];
    std::fs::write(root.join("results/table.json"), serde_json::to_string_pretty(&cells).unwrap()).unwrap();
    std::fs::write(root.join("results/table.md"), table_md(&cells, "cmd")).unwrap();
    std::fs::write(root.join("results/eval.json"), r#"{"success":0.5,"spl":0.25}"#).unwrap();
    root
}

#[test]
fn a_wrong_or_misaddressed_quote_is_caught() {
    let root = fixture("caught");
    let doc = root.join("docs/page.md");
    let check = |md: &str| check_file(&doc, md);
    // The mean over the two seeds: 0.7 / 0.35.
    assert_eq!(check("[0.700 / 0.350](../results/table.md#hrl-rooms), [**0.70**](../results/table.md#hrl-rooms)"), ([2, 0], vec![]));
    assert_eq!(check("[0.350](../results/table.md#hrl-rooms-spl) [0.300 / 0.000](../results/table.md#hrl-rooms-collision,timeout)"), ([2, 0], vec![]));
    assert_eq!(check("[0.25 / 0.5](../results/eval.json#spl,success) and [plain](../results/table.md)"), ([0, 1], vec![]));
    for (md, why) in [
        ("[0.600 / 0.350](../results/table.md#hrl-rooms)", "0.600 where"),
        ("[0.700](../results/table.md#flat-mazes)", "has no cell flat in mazes"),
        ("[0.700 / 0.350](../results/table.md#hrl-lab)", "has no cell hrl in lab"),
        ("[0.700 / 0.350](../results/table.md#hrl-rooms-success)", "2 figures in the text, 1 named"),
        ("[0.700](../results/table.md#hrl-rooms-p3_stop_success)", "has no figure hrl rooms p3_stop_success"),
        ("[seventy](../results/table.md#hrl-rooms)", "a quote's text is its figures"),
        ("[0.5](../results/eval.json#mean_steps)", "has no figure mean_steps"),
        ("[0.5](../results/none.json#success)", "none.json"),
    ] {
        let (_, problems) = check(md);
        assert!(problems.len() == 1 && problems[0].contains(why), "{md}: {problems:?}");
        assert!(problems[0].starts_with(&format!("{}:1: ", doc.display())), "{problems:?}");
    }
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn table_json_reads_in_either_layout_the_report_has_written() {
    let root = fixture("layouts");
    let present = read_table(&std::fs::read_to_string(root.join("results/table.json")).unwrap()).unwrap();
    assert_eq!(present.len(), 1, "the cell not trained has no figures: {present:?}");
    let c = &present[0];
    assert_eq!((c.agent.as_str(), c.world.as_str(), c.seeds), ("hrl", "rooms", 2));
    assert!((c.success - 0.7).abs() < 1e-12 && (c.spl - 0.35).abs() < 1e-12 && (c.collision - 0.3).abs() < 1e-12 && c.p3_stop.is_none(), "{c:?}");
    // The table shows the same mean.
    let md = std::fs::read_to_string(root.join("results/table.md")).unwrap();
    assert!(md.contains("| 0.700 [") && md.contains("(2 seeds) / 0.969 (short)"), "{md}");
    // The layout before seeds were averaged: one evaluation per cell, p3's beside.
    let earlier = r#"[{"agent":"hrl","world":"lab","run":"results/hrl/rooms","beyond_paper":"",
        "summary":{"agent":"hrl","env":"lab","trials":1000,"success":0.999,"spl":0.856,"collision":0.0,"timeout":0.001,"p3_recall":1.0},
        "p3_stop":{"agent":"hrl","env":"lab","trials":1000,"success":0.998,"spl":0.845,"collision":0.0,"timeout":0.002}}]"#;
    let earlier = read_table(earlier).unwrap();
    assert_eq!(earlier.len(), 1);
    assert_eq!((earlier[0].seeds, earlier[0].success, earlier[0].p3_stop), (1, 0.999, Some([0.998, 0.845])));
    assert!(read_table(r#"[{"agent":"hrl","world":"lab"}]"#).is_err(), "neither layout");
    // The committed table reads, whichever layout it is in, and holds every cell quoted.
    let committed = read_table(&std::fs::read_to_string("results/table.json").unwrap()).unwrap();
    for world in ["rooms", "mazes"] {
        for col in &COLUMNS {
            assert!(committed.iter().any(|c| c.agent == col.key && c.world == world), "{} {world}", col.key);
        }
    }
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn the_table_says_what_short_means() {
    let root = fixture("short");
    let md = std::fs::read_to_string(root.join("results/table.md")).unwrap();
    assert!(md.contains("(short)") && md.contains(SHORT), "{md}");
    std::fs::remove_dir_all(&root).unwrap();
    let committed = std::fs::read_to_string("results/table.md").unwrap();
    let first = committed.split("\n\n").nth(1).unwrap();
    assert!(first.contains(SHORT), "results/table.md's first paragraph defines \"(short)\": {first}");
}

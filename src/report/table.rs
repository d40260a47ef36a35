//! `results/table.md`: Table 1, ours beside the paper's, each learned cell the mean over its
//! training seeds with a 95 % interval, the budget the seeds trained under, the lab room, every
//! seed's figures and success by distance.

use super::cell::Cell;
use super::columns::{COLUMNS, Column, PAPER_LAB, column, label, paper};
use super::seeds::Training;
use crate::eval::Agent;
use crate::eval::bootstrap::{Interval, RESAMPLES};

/// What "(short)" after the paper's figure means, as the table's first paragraph says it.
pub const SHORT: &str = "\"(short)\" after the paper's figure: our mean falls short of it";

/// The Markdown table: per column and world, ours beside the paper's, success and SPL; bold
/// where our mean over seeds reaches the paper's, [`SHORT`] where it does not.
pub fn table_md(cells: &[Cell], command: &str) -> String {
    let mut s = String::from("# Table 1: ours beside the paper's\n\n");
    if let Some(first) = cells.iter().find_map(Cell::first) {
        let (n, seed) = (first.trials, first.seed);
        s += &format!(
            "Every cell: {n} trials, evaluation seeds {seed}…{} (disjoint from training), on the embedded defaults' worlds (calibrated to the \
                paper's random walker), deterministic policies, no curriculum. Ours: for a learned cell the mean over its training seeds (its run \
                folder `<env>` and the siblings `<env>-seed<k>`, their number in parentheses), else the one evaluation; each with a 95 % interval \
                [low, high] from a stratified bootstrap over seeds and trials ({RESAMPLES} resamples, fixed RNG seed; with one seed, over its \
                trials alone). The paper's design is evaluated as the paper built it: its observations only, no safety filter. The \
                columns beyond the paper add what the Details' column \"beyond the paper\" names. Bold: our mean reaches the paper's; {SHORT}; \
                the random walker, which calibrates the worlds, is not marked. Regenerate with `{command}`.\n\n",
            seed + n as u64 - 1
        );
    }
    s += &main_table(cells);
    s += &budget_section(cells);
    let additions: Vec<String> = cells
        .iter()
        .filter(|c| column(&c.agent).is_some_and(|col| col.runs.is_some() && !col.paper_design) && c.mean.is_some() && c.world != "lab")
        .map(|c| format!("{} {}: {}", c.world, label(&c.agent), if c.beyond_paper.is_empty() { "nothing" } else { &c.beyond_paper }))
        .collect();
    if !additions.is_empty() {
        s += &format!("\nWhat the columns beyond the paper add: {}.\n", additions.join("; "));
    }
    if cells.iter().any(|c| c.agent == "frontier" && c.mean.is_some()) {
        s += "\nBeyond the paper, a yardstick that is not learned: the frontier explorer (`hrlnav eval --agent frontier`) maps everything its lidar \
            has shown it this episode and recognises the target without error; its rows below show what exploring without the target's position costs \
            in these worlds.\n";
    }
    s += &lab_section(cells);
    s += &details_section(cells);
    s += &bands_section(cells);
    s
}

/// `0.741 [0.713, 0.768]`, the mean bold where `bold`.
fn with_interval(i: &Interval, bold: bool) -> String {
    let mean = if bold { format!("**{:.3}**", i.mean) } else { format!("{:.3}", i.mean) };
    format!("{mean} [{:.3}, {:.3}]", i.low, i.high)
}

/// A learned cell's figure beside the paper's `p`: bold where the mean reaches it, else
/// "(short)"; the number of seeds where the agent is trained. The random walker calibrates the
/// worlds (results/random gives its band): neither a target to reach nor a shortfall.
fn beside_paper(i: &Interval, p: f64, col: &Column, seeds: usize) -> String {
    let seeds = match (col.runs, seeds) {
        (None, _) => String::new(),
        (Some(_), 1) => " (1 seed)".into(),
        (Some(_), k) => format!(" ({k} seeds)"),
    };
    if col.agent == Agent::Random {
        format!("{}{seeds} / {p:.3}", with_interval(i, false))
    } else if i.mean >= p {
        format!("{}{seeds} / {p:.3}", with_interval(i, true))
    } else {
        format!("{}{seeds} / {p:.3} (short)", with_interval(i, false))
    }
}

/// Table 1 itself: the columns the paper has, ours / paper.
fn main_table(cells: &[Cell]) -> String {
    let compared: Vec<&Column> = COLUMNS.iter().filter(|c| c.paper.is_some()).collect();
    let mut s = String::from("| env | metric |");
    for c in &compared {
        s += &format!(" {} (ours / paper) |", c.label);
    }
    s += &format!("\n| --- | --- |{}\n", " --- |".repeat(compared.len()));
    for world in ["rooms", "mazes"] {
        for (metric, pick) in [("success", 0usize), ("SPL", 1)] {
            s += &format!("| {world} | {metric} |");
            for c in &compared {
                let p = paper(c.paper.expect("compared"), world);
                let p = if pick == 0 { p.0 } else { p.1 };
                let mean = cells.iter().find(|x| x.agent == c.key && x.world == world).and_then(|x| x.mean.as_ref());
                s += &match mean {
                    Some(m) => format!(" {} |", beside_paper(if pick == 0 { &m.success } else { &m.spl }, p, c, m.seeds)),
                    None => format!(" not trained / {p:.3} |"),
                };
            }
            s.push('\n');
        }
    }
    s
}

/// `a–b unit`, or `a unit` where both round alike.
fn range(lo: f64, hi: f64, unit: &str) -> String {
    let (a, b) = (format!("{lo:.0}"), format!("{hi:.0}"));
    if a == b { format!("{a} {unit}") } else { format!("{a}–{b} {unit}") }
}

/// The budget `runs` trained under, in words: wall minutes and threads.
fn budget(runs: &[&Training]) -> String {
    let minutes: Vec<f64> = runs.iter().filter_map(|t| t.wall_s).map(|w| w / 60.0).collect();
    let threads: Vec<usize> = runs.iter().filter_map(|t| t.threads).collect();
    let fold = |xs: &[f64]| (xs.iter().copied().fold(f64::INFINITY, f64::min), xs.iter().copied().fold(0.0, f64::max));
    let mut parts = Vec::new();
    match minutes.len() {
        0 => parts.push("wall clock not recorded".to_string()),
        k => {
            let (lo, hi) = fold(&minutes);
            parts.push(range(lo, hi, "min"));
            if k < runs.len() {
                parts.push(format!("wall clock not recorded for {}", runs.len() - k));
            }
        }
    }
    let as_f64: Vec<f64> = threads.iter().map(|&t| t as f64).collect();
    match threads.len() {
        0 => parts.push("threads not recorded".into()),
        k => {
            let (lo, hi) = fold(&as_f64);
            parts.push(range(lo, hi, if hi > 1.0 { "threads" } else { "thread" }));
            if k < runs.len() {
                parts.push(format!("threads not recorded for {}", runs.len() - k));
            }
        }
    }
    parts.join(", ")
}

/// Per world, the budget its learned cells' seeds trained under, so that a reader sees
/// whether the columns are like for like.
fn budget_section(cells: &[Cell]) -> String {
    let mut lines = Vec::new();
    for world in ["rooms", "mazes"] {
        let learned: Vec<&Cell> = cells.iter().filter(|c| c.world == world && c.seeds.iter().any(|s| s.training.is_some())).collect();
        let all: Vec<&Training> = learned.iter().flat_map(|c| c.seeds.iter().filter_map(|s| s.training.as_ref())).collect();
        if all.is_empty() {
            continue;
        }
        let per_cell: Vec<String> = learned
            .iter()
            .map(|c| {
                let runs: Vec<&Training> = c.seeds.iter().filter_map(|s| s.training.as_ref()).collect();
                let seeds = if runs.len() == 1 { "1 seed".to_string() } else { format!("{} seeds", runs.len()) };
                format!("{}: {seeds}, {}", label(&c.agent), budget(&runs))
            })
            .collect();
        lines.push(format!("- {world}, every seed: {}. By column: {}.", budget(&all), per_cell.join("; ")));
    }
    if lines.is_empty() {
        return String::new();
    }
    format!(
        "\nThe budget each cell's seeds trained under (wall clock: the last `wall_s` of a run's `metrics.csv`, resumed sessions included; \
            threads where the run's README names its `--threads`):\n\n{}\n",
        lines.join("\n")
    )
}

/// The lab room's rows (§4.3), where the report evaluated the rooms hierarchies there.
fn lab_section(cells: &[Cell]) -> String {
    let lab: Vec<&Cell> = cells.iter().filter(|c| c.world == "lab" && c.mean.is_some()).collect();
    if lab.is_empty() {
        return String::new();
    }
    let (ps, pspl) = PAPER_LAB;
    let mut s = format!(
        "\n## The lab room (§4.3)\n\nThe rooms hierarchies in one room shaped like the paper's lab (`[world.lab]`, our reading of its Fig. 5), the \
            same trials' seeds, the mean over the cell's seeds; the paper: {ps:.3} / {pspl:.3} over 1000 simulated trials (1.0 / 0.742 on the \
            real robot over 15).\n\n| agent | runs | success (ours / paper) | SPL (ours / paper) | collision | timeout | success / SPL, p3 stops |\n\
            | --- | --- | --- | --- | --- | --- | --- |\n"
    );
    for c in lab {
        let m = c.mean.as_ref().expect("filtered");
        let col = column(&c.agent).expect("a column of the table");
        let runs: Vec<String> = c.seeds.iter().filter_map(|s| s.run.as_ref()).map(|r| format!("`{}`", r.display())).collect();
        let runs = if runs.is_empty() { "—".into() } else { runs.join(", ") };
        let stop = m.p3_stop.map_or(String::new(), |[su, spl]| format!("{:.3} / {:.3}", su.mean, spl.mean));
        s += &format!(
            "| {} | {runs} | {} | {} | {:.3} | {:.3} | {stop} |\n",
            label(&c.agent),
            beside_paper(&m.success, ps, col, m.seeds),
            beside_paper(&m.spl, pspl, col, m.seeds),
            m.collision,
            m.timeout
        );
    }
    s
}

/// A seed's training in a few words: wall minutes, env steps, its `train.seed`, threads.
fn trained(t: &Training) -> String {
    let mut parts = vec![t.wall_s.map_or("wall clock not recorded".into(), |w| format!("{:.1} min", w / 60.0))];
    parts.extend(t.steps.map(|n| format!("{:.2} M steps", n as f64 / 1e6)));
    parts.push(format!("seed {}", t.seed));
    parts.extend(t.threads.map(|n| if n == 1 { "1 thread".to_string() } else { format!("{n} threads") }));
    parts.join(", ")
}

/// Every seed's figures, run folder, training and additions: one row per seed.
fn details_section(cells: &[Cell]) -> String {
    let mut s = String::new();
    s += "\n## Details\n\nOne row per training seed. `success, p3 would stop` counts the trials that `p3` would have ended in success had it ended \
        them (silent until the target, firing there); `success / SPL, p3 stops` are the same trials where it did (`eval --stop p3`: the episode ends \
        when it fires, a firing away from the target is a failure).\n\n| env | agent | run | trained | beyond the paper | success | SPL | collision | \
        timeout | mean path [m] | p3 precision | p3 recall | success, p3 would stop | success / SPL, p3 stops |\n\
        | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
    let extra = |sum: &crate::eval::Summary, k: &str| sum.extra.get(k).map_or("".into(), |v| if v.is_finite() { format!("{v:.3}") } else { "n/a".into() });
    for c in cells {
        if c.seeds.is_empty() {
            let run = c.run.as_ref().map_or("—".into(), |r| format!("`{}`", r.display()));
            s += &format!("| {} | {} | {run} | | | not trained | | | | | | | | |\n", c.world, label(&c.agent));
        }
        for (k, seed) in c.seeds.iter().enumerate() {
            let o = &seed.summary;
            let run = seed.run.as_ref().map_or("—".into(), |r| format!("`{}`", r.display()));
            let training = seed.training.as_ref().map_or(String::new(), trained);
            // The seeds of a cell share one recipe (the report checks): its additions once.
            let beyond = if k == 0 { c.beyond_paper.as_str() } else { "as above" };
            let stop = seed.p3_stop.as_ref().map_or(String::new(), |p| format!("{:.3} / {:.3}", p.success, p.spl));
            s += &format!(
                "| {} | {} | {run} | {training} | {beyond} | {:.3} | {:.3} | {:.3} | {:.3} | {:.2} | {} | {} | {} | {stop} |\n",
                c.world,
                label(&c.agent),
                o.success,
                o.spl,
                o.collision,
                o.timeout,
                o.mean_path_length,
                extra(o, "p3_precision"),
                extra(o, "p3_recall"),
                extra(o, "success_p3_stop")
            );
        }
    }
    s
}

/// Success per band of geodesic start–target distance, the mean over each cell's seeds (they
/// play the same trials, so a band holds the same trials for every seed).
fn bands_section(cells: &[Cell]) -> String {
    let Some(bands) = cells.iter().find_map(Cell::first).map(|o| &o.by_distance) else { return String::new() };
    let mut s = String::from(
        "\n## Success by geodesic start–target distance\n\nSuccess rate (trials) per band, the mean over the cell's seeds; one row per trial is \
            in `trials/<column>-<env>.csv` beside this file (`trials/<column>-<env>-seed<k>.csv` for the seed `<env>-seed<k>`).\n\n| env | agent |",
    );
    for b in bands {
        s += &format!(" {} |", b.label());
    }
    s += &format!("\n| --- | --- |{}\n", " --- |".repeat(bands.len()));
    for c in cells.iter().filter(|c| !c.seeds.is_empty()) {
        s += &format!("| {} | {} |", c.world, label(&c.agent));
        for (k, b) in c.seeds[0].summary.by_distance.iter().enumerate() {
            let success = c.seeds.iter().map(|seed| seed.summary.by_distance[k].success).sum::<f64>() / c.seeds.len() as f64;
            s += &if b.trials == 0 { " — |".to_string() } else { format!(" {success:.3} ({}) |", b.trials) };
        }
        s.push('\n');
    }
    s
}

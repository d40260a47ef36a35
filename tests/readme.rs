//! The README stays a manual (at most 250 lines) whose results table is the one `hrlnav report`
//! wrote, and every relative link in README.md, docs/*.md and the run folders' README.md files
//! points to a file or folder that exists.

use std::path::{Path, PathBuf};

const MAX_README_LINES: usize = 250;

#[test]
fn the_readme_is_a_manual_of_at_most_250_lines() {
    let lines = std::fs::read_to_string("README.md").unwrap().lines().count();
    assert!(lines <= MAX_README_LINES, "README.md has {lines} lines; findings go to docs/experiments.md, figures to docs/benchmarks.md");
}

/// The targets of the Markdown links `[text](target)` in `text`.
fn link_targets(text: &str) -> Vec<String> {
    let mut targets = Vec::new();
    let mut rest = text;
    while let Some(k) = rest.find("](") {
        rest = &rest[k + 2..];
        if let Some(end) = rest.find(')') {
            targets.push(rest[..end].trim().to_string());
            rest = &rest[end..];
        }
    }
    targets
}

fn markdown_files() -> Vec<PathBuf> {
    let mut files = vec![PathBuf::from("README.md")];
    let mut dirs = vec![PathBuf::from("docs"), PathBuf::from("results")];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                dirs.push(path);
            } else if path.extension().is_some_and(|e| e == "md") && (dir.starts_with("docs") || path.file_name().is_some_and(|n| n == "README.md")) {
                files.push(path);
            }
        }
    }
    files
}

#[test]
fn every_relative_link_points_to_an_existing_file() {
    let files = markdown_files();
    assert!(files.iter().any(|f| f.starts_with("docs")), "docs/*.md are checked too");
    let mut broken = Vec::new();
    let mut checked = 0;
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap();
        let base = file.parent().unwrap_or(Path::new(""));
        for target in link_targets(&text) {
            if target.contains("://") || target.starts_with('#') || target.starts_with("mailto:") || target.is_empty() {
                continue;
            }
            let path = target.split('#').next().unwrap();
            checked += 1;
            if !base.join(path).exists() {
                broken.push(format!("{}: {target}", file.display()));
            }
        }
    }
    assert!(checked > 20, "only {checked} relative links found: is the parser broken?");
    assert!(broken.is_empty(), "links to nothing:\n{}", broken.join("\n"));
}

#[test]
fn the_link_parser_finds_links_and_a_missing_target_is_caught() {
    let targets = link_targets("see [a](src/cli.rs) and [b](docs/none.md#x), not (plain) text");
    assert_eq!(targets, ["src/cli.rs", "docs/none.md#x"]);
    assert!(Path::new("src/cli.rs").exists() && !Path::new("docs/none.md").exists());
}

#[test]
fn the_readmes_results_table_is_the_one_report_wrote() {
    let readme = std::fs::read_to_string("README.md").unwrap();
    let table = std::fs::read_to_string("results/table.md").unwrap();
    let rows: Vec<&str> = readme.lines().filter(|l| l.starts_with("| rooms | ") || l.starts_with("| mazes | ")).collect();
    assert_eq!(rows.len(), 4, "success and SPL per world");
    for row in rows {
        assert!(table.lines().any(|l| l == row), "README row {row:?} is not in results/table.md: copy it from there");
    }
}

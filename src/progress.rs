//! The progress bars of the long commands (indicatif); hidden where stderr is no terminal.

use indicatif::{ProgressBar, ProgressStyle};

/// A bar of `len` steps counted in `unit`, with elapsed time and the estimate of what is left.
pub fn bar(len: u64, unit: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    let template = format!("{{bar:40}} {{pos}}/{{len}} {unit} [{{elapsed_precise}}, eta {{eta}}] {{msg}}");
    bar.set_style(ProgressStyle::with_template(&template).expect("valid template"));
    bar
}

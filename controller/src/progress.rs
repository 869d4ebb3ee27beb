//! Progress of the long runs (`rgf-bench safety`, `rgf-sim --batch`, `rgf-planner-bench`):
//! one bar on stderr, drawn only when stderr is a terminal (indicatif hides it otherwise,
//! so logs and CI output stay clean). Never used on the real-time path.

use indicatif::{ProgressBar, ProgressStyle};

/// A bar for `total` items of `what` (e.g. "episodes"), labelled `label`.
pub fn bar(label: &str, total: u64, what: &str) -> ProgressBar {
    let template = format!(
        "{{prefix}} [{{bar:32}}] {{pos}}/{{len}} {what} · {{elapsed_precise}} · eta {{eta}}"
    );
    let style = ProgressStyle::with_template(&template)
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
    ProgressBar::new(total)
        .with_style(style)
        .with_prefix(label.to_owned())
}

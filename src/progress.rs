//! Progress bars (stderr) for long commands.

use indicatif::{ProgressBar, ProgressStyle};

/// A bar with elapsed time, position and ETA; hidden when stderr is not a terminal.
pub fn bar(message: &'static str, len: u64) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{elapsed_precise}] {wide_bar} {pos}/{len} (ETA {eta})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_message(message);
    bar
}

/// A counter with elapsed time and rate, for work of unknown length.
pub fn spinner(message: &'static str) -> ProgressBar {
    let bar = ProgressBar::new_spinner();
    bar.set_style(
        ProgressStyle::with_template("{spinner} {msg} [{elapsed_precise}] {pos} ({per_sec})").expect("valid template"),
    );
    bar.set_message(message);
    bar
}

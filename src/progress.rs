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

/// Progress over the frames of a trajectory: a bar with ETA when the count is known (a
/// complete file's summary), else a counter with the rate.
pub fn frames_bar(message: &'static str, frames: Option<u64>) -> ProgressBar {
    match frames {
        Some(n) => bar(message, n),
        None => {
            let bar = ProgressBar::new_spinner();
            bar.set_style(
                ProgressStyle::with_template("{spinner} {msg} [{elapsed_precise}] {pos} frames ({per_sec})")
                    .expect("valid template"),
            );
            bar.set_message(message);
            bar
        }
    }
}

//! Progress bars of the long commands (indicatif, on stderr; hidden when stderr is not a
//! terminal, so logs stay clean).

use indicatif::{ProgressBar, ProgressStyle};

pub struct Progress(ProgressBar);

impl Progress {
    /// A bar of `total` steps (0: set by the first update).
    pub fn new(title: &str, total: usize) -> Self {
        let bar = ProgressBar::new(total as u64);
        bar.set_style(
            ProgressStyle::with_template(
                "{prefix} [{bar:30}] {pos}/{len} {per_sec} eta {eta} {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        bar.set_prefix(title.to_owned());
        Progress(bar)
    }

    pub fn update(&mut self, done: usize, total: usize, msg: &str) {
        if self.0.length() != Some(total as u64) {
            self.0.set_length(total as u64);
        }
        self.0.set_position(done as u64);
        if !msg.is_empty() {
            self.0.set_message(msg.to_owned());
        }
    }

    /// Prints a line above the bar (plain stderr when the bar is hidden).
    pub fn println(&self, line: &str) {
        if self.0.is_hidden() {
            eprintln!("{line}");
        } else {
            self.0.println(line);
        }
    }

    pub fn finish(&mut self) {
        self.0.finish_and_clear();
    }
}

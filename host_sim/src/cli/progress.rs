//! The progress bar the subcommands draw for a job's [`Progress`] reports.

use crate::progress::Progress;
use indicatif::{ProgressBar, ProgressStyle};
use std::sync::OnceLock;

/// An indicatif bar on stderr, drawn from the job's first
/// [`Progress::start`]; the job's messages are printed on stderr.
pub struct Bar {
    /// The bar's template (indicatif syntax).
    template: &'static str,
    /// The bar's text before the job's first note.
    message: String,
    /// Whether the bar is removed when the work is complete (else it stays).
    clear: bool,
    /// The bar, once the work has begun.
    bar: OnceLock<ProgressBar>,
}

/// The bar of the depth and map jobs.
pub const FRAMES: &str = "{bar:40} {pos}/{len} frames {elapsed_precise} ETA {eta} {msg}";

impl Bar {
    /// A bar of `template` that stays when the work is complete.
    pub fn new(template: &'static str) -> Self {
        Self {
            template,
            message: String::new(),
            clear: false,
            bar: OnceLock::new(),
        }
    }

    /// The same bar, showing `message` until the job's first note.
    pub fn with_message(mut self, message: String) -> Self {
        self.message = message;
        self
    }

    /// The same bar, removed when the work is complete.
    pub fn cleared(mut self) -> Self {
        self.clear = true;
        self
    }
}

impl Progress for Bar {
    fn message(&self, line: &str) {
        match self.bar.get() {
            Some(bar) => bar.suspend(|| eprintln!("{line}")),
            None => eprintln!("{line}"),
        }
    }

    fn start(&self, total: usize) {
        let bar = ProgressBar::new(total as u64);
        bar.set_style(
            ProgressStyle::with_template(self.template)
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar.set_message(self.message.clone());
        let _ = self.bar.set(bar);
    }

    fn advance(&self, done: usize, note: &str) {
        if let Some(bar) = self.bar.get() {
            if !note.is_empty() {
                bar.set_message(note.to_string());
            }
            bar.set_position(done as u64);
        }
    }

    fn finish(&self) {
        if let Some(bar) = self.bar.get() {
            if self.clear {
                bar.finish_and_clear();
            } else {
                bar.finish();
            }
        }
    }
}

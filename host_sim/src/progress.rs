//! How a long job (a simulated sequence, depth over a dataset, a fused
//! map) tells whoever runs it how far it is: the jobs call a [`Progress`],
//! the CLI draws a bar from it, tests pass [`Silent`].

/// What a job reports while it runs. Every method has a default that does
/// nothing, so an implementation takes only what it shows.
pub trait Progress: Sync {
    /// A line for the person running the job: what is being prepared, a
    /// warning (`warning: …`). Shown as it comes.
    fn message(&self, line: &str) {
        let _ = line;
    }

    /// The counted work begins: `total` units (frames, frame sets).
    fn start(&self, total: usize) {
        let _ = total;
    }

    /// `done` units of the total are complete; `note` is a short status of
    /// the last one (`0.52 s/frame`), empty when there is none.
    fn advance(&self, done: usize, note: &str) {
        let _ = (done, note);
    }

    /// The counted work is complete (not called when the job stops on an
    /// error).
    fn finish(&self) {}
}

/// A [`Progress`] that shows nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct Silent;

impl Progress for Silent {}

//! The vocabulary of place recognition on the host: training one from our
//! own images (`omnislam vocab train`), the default one built into the
//! binary, and the place-recognition evaluation on simulated sequences.
//!
//! * [`default_vocabulary`] — the vocabulary built into the binary;
//! * [`features`] — the rig-level ORB descriptors of a dataset's frame
//!   sets, extracted from the hybrid images as the odometry does;
//! * [`kmeans`] — hierarchical k-medians of binary descriptors;
//! * [`mod@train`] — the training job: descriptors, tree, IDF, file;
//! * [`places`] — recall of true revisits over a simulated sequence.
//!
//! The format and the run-time side are in
//! [`omnislam_core::loop_closure`]; figures in
//! `docs/loop-closure-vocabulary.md`.

mod default;
pub mod features;
pub mod kmeans;
pub mod places;
pub mod train;

#[cfg(test)]
mod tests;

pub use default::{default_vocabulary, DEFAULT_VOCABULARY};
pub use features::{RigDescriptors, MAX_FEATURES};
pub use places::{
    evaluate_places, rig_vectors, PlaceEval, PlaceQuery, PlaceReport, QueryTimes, RigBow,
};
pub use train::{train, TrainJob, TrainReport};

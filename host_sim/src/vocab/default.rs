//! The default vocabulary, trained from the simulator's scenes and the
//! real samples (`host_sim/assets/vocabulary/PROVENANCE.md` says how) and
//! built into the binary.

use omnislam_core::loop_closure::vocabulary::{Vocabulary, VocabularyError};

/// The bytes of the built-in vocabulary file.
pub static DEFAULT_VOCABULARY: &[u8] = include_bytes!("../../assets/vocabulary/default.vocab");

/// The built-in vocabulary, checked (an error only if the file in the
/// repository is broken, which the tests rule out).
pub fn default_vocabulary() -> Result<Vocabulary<'static>, VocabularyError> {
    Vocabulary::from_bytes(DEFAULT_VOCABULARY)
}

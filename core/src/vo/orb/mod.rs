//! ORB features (Rublee et al., 2011, as ORB-SLAM extracts them): FAST-9
//! corners on a scale pyramid, ranked by Harris response and spread over a
//! grid of cells, oriented by their intensity centroid and described by 256
//! rotated binary tests; a brute-force Hamming matcher with ratio test.
//!
//! The entry point is [`OrbExtractor::extract`]: one camera image (and an
//! optional validity mask) in, up to the budget of [`Keypoint`]s out, with
//! all working memory in a caller buffer of [`scratch_len`] bytes. The
//! pieces (FAST, Harris, orientation, BRIEF, bucketing) are public for the
//! tracker, which re-fills only the cells tracking left empty.
//!
//! Figures and the choices behind them: `docs/vo-orb.md`.

mod blur;
mod brief;
mod brief_pattern;
mod descriptor;
mod extractor;
mod fast;
mod grid;
mod mask;
mod orientation;
mod score;
#[cfg(test)]
mod test_images;

pub use blur::{gaussian_blur_7x7, BLUR_RADIUS, KERNEL_Q8};
pub use brief::{steered_brief, BRIEF_MARGIN};
pub use brief_pattern::{PATTERN, PATTERN_BITS, PATTERN_RADIUS, PATTERN_SEED};
pub use descriptor::{
    match_brute_force, match_brute_force_distinct, Descriptor, Match, MatchError,
};
pub use extractor::{
    scratch_len, Keypoint, OrbError, OrbExtractor, OrbParams, EDGE, MIN_LEVEL_SIDE,
};
pub use fast::{
    fast_score_at, fast_score_map, for_each_local_maximum, score_from_ring, subpixel_peak, CIRCLE,
    RADIUS,
};
pub use grid::{
    cell_store_len, level_budgets, Candidate, CellGrid, CellStore, CELL_FEATURES, MAX_LEVELS, SLOTS,
};
pub use mask::chessboard_distance;
pub use orientation::{intensity_centroid_angle, HALF_PATCH, UMAX};
pub use score::{harris_response, HARRIS_BLOCK, HARRIS_MARGIN};

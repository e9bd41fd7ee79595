//! # omnislam-tests
//!
//! End-to-end and cross-crate tests (in `tests/tests/`) and the
//! hardware-in-the-loop scripts (in `tests/hil/`). This library holds the
//! helpers they share, such as locating the real samples.

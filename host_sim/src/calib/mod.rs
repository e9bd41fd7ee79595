//! Calibration I/O.

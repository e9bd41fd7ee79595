//! File formats shared by the host tools: single-page float32 TIFF maps
//! (depth outputs and the public datasets' ground truth), the depth-output
//! folder ([`depth_output`]) and TUM trajectories.
#![allow(non_snake_case)] // frame-annotated names such as `T_world_rig`

pub mod depth_output;
pub mod entries;
pub mod tiff_f32;
pub mod tum;

pub use entries::{remove_entries, OwnedDir};
pub use tiff_f32::{read_tiff_f32, write_tiff_f32, MapF32, TiffF32Error};
pub use tum::{read_tum, write_tum, TumError, TumPose};

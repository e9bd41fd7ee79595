//! # omnislam-core
//!
//! The `no_std`, no-`alloc` heart of omnislam: everything that runs on the
//! vehicle compute module as well as on the host.
//!
//! * [`math`] — rigid-body transforms ([`math::So3`], [`math::Se3`]) with
//!   exp/log, adjoint and interpolation; small fixed-size dense solvers
//!   (LDLᵀ, Gauss–Newton / Levenberg–Marquardt steps).
//! * [`camera`] — fisheye camera models behind one trait
//!   ([`camera::CameraModel`]): OCamCalib ([`camera::Ocam`]), double sphere,
//!   Kannala–Brandt and extended unified; the run-time variant
//!   [`camera::Camera`] and the multi-camera [`camera::Rig`].
//! * [`image`] — borrowed 8-bit grey image views.
//! * [`sweep`] — equirectangular ray grid and inverse-depth hypotheses.
//! * [`nn`] — the learned depth networks' layers (CPU reference).
//! * [`vo`] — visual odometry of the rig (features, tracking, P3P RANSAC,
//!   bundle adjustment).
//! * [`pipeline`] — the system of a run: odometry, depth on the frame sets
//!   that get it, and their fusion at the estimated poses.
//! * [`loop_closure`] — place recognition (vocabulary tree, keyframe
//!   database) and the pose graph for closing loops.
//! * [`tsdf`] — TSDF fusion of omnidirectional depth (block-hashed voxels,
//!   ray casting with carving, drop-off weights, observation counts) and
//!   marching cubes.
//!
//! ## Conventions
//! * Camera frame: x right (image columns), y down (rows), z forward.
//! * Pixels are `(col, row)`, 0-based, pixel centres on integers.
//! * A transform `T_a_b` maps points from frame `b` into frame `a`:
//!   `p_a = T_a_b · p_b`. So a camera's `T_rig_cam` is its cam→rig pose.
//! * Lengths in metres, angles in radians, unless a name says otherwise.
//!
//! Every buffer has a compile-time capacity; capacity exhaustion and bad
//! input are typed errors, never panics.
#![no_std]
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]
#![allow(non_snake_case)]
// frame-annotated names such as `T_rig_cam`
// `!(x > 0.0)` is deliberate throughout: unlike `x <= 0.0` it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::nonminimal_bool)]

pub mod camera;
pub mod image;
pub mod loop_closure;
pub mod math;
pub mod nn;
pub mod pipeline;
pub mod sweep;
pub mod tsdf;
pub mod vo;

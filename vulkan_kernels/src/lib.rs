//! # omnislam-vulkan
//!
//! omnislam's GPU side on raw Vulkan through `ash`: instance, device and
//! queue selection ([`Context`], environment variable
//! [`context::DEVICE_ENV`]), buffers, compute kernels, and the
//! spherical-sweep pipeline ([`GpuSweep`]: lookup tables, normalisation,
//! fused warp and matching cost, window filter, per-ray confidence
//! scaling, 8-path SGM, soft-argmin regression) and the TSDF integration
//! ([`GpuTsdf`]: block allocation from the depth map and the per-voxel
//! projective update, the voxels in device memory).
//!
//! Every kernel is a GLSL compute shader in `shaders/` (compiled by `glslc`
//! in `build.rs`, validated by `spirv-val`) and has a CPU twin in
//! `omnislam_core::sweep` (the TSDF's in `omnislam_core::tsdf`) with the
//! same buffer layout; the parity tests in `tests/tests/depth_parity.rs`
//! (and `omnislam-sim`'s `map::gpu` tests for the TSDF) hold the two
//! together on lavapipe.
//!
//! Ownership: one owner type per Vulkan object ([`context::Instance`],
//! [`context::Device`], [`buffer::Buffer`] + [`buffer::Memory`],
//! [`kernel::ShaderModule`], [`kernel::DescriptorSetLayout`],
//! [`kernel::PipelineLayout`], [`kernel::Pipeline`],
//! [`commands::CommandPool`], [`commands::Fence`],
//! [`commands::DescriptorPool`]), each destroying its object on `Drop`;
//! children keep the device alive through an `Arc`. No global state.
//!
//! Diagnosis: with [`commands::PROFILE_ENV`] set, every dispatch is timed on
//! its own and per-kernel totals are printed to stderr.
//!
//! Without a Vulkan loader, driver or device, [`Context::new`] returns
//! [`VkError::NoVulkan`] with an installation hint.
//!
//! What each memory path and kernel shape costs on lavapipe, the measurements
//! the kernels are written around: `docs/vulkan.md`.
#![allow(non_snake_case)]

pub mod buffer;
pub mod commands;
pub mod context;
mod error;
pub mod kernel;
pub mod nn;
pub mod shaders;
pub mod sweep;
pub mod tsdf;

pub use context::Context;
pub use error::VkError;
pub use sweep::{GpuStageTimes, GpuSweep};
pub use tsdf::{GpuTsdf, GpuTsdfError, GpuTsdfTimes};

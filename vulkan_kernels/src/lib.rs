//! # omnislam-vulkan
//!
//! omnislam's GPU side on raw Vulkan through `ash`: instance, device and
//! queue selection ([`Context`], environment variable
//! [`context::DEVICE_ENV`]), buffers, compute kernels, and the
//! spherical-sweep pipeline ([`GpuSweep`]: lookup tables, normalisation,
//! fused warp and matching cost, window filter, 8-path SGM, soft-argmin regression).
//!
//! Every kernel is a GLSL compute shader in `shaders/` (compiled by `glslc`
//! in `build.rs`, validated by `spirv-val`) and has a CPU twin in
//! `omnislam_core::sweep` with the same buffer layout; the parity tests in
//! `host_sim/tests/depth_parity.rs` hold the two together on lavapipe.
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
//! # What costs what on lavapipe
//!
//! Measured with `examples/lvp_micro.rs` and `OMNISLAM_VK_PROFILE=1` on the
//! 2-core CI machine kind (llvmpipe, LLVM 15, 256-bit vectors: subgroups of
//! 8 lanes); micro-benchmark figures are noisy, treat them as orders of
//! magnitude. The kernels are written around them:
//! - a texel-buffer fetch costs about 2–3 ns per lane, a storage-buffer
//!   `vec4` store about 6 ns per lane, and storage-buffer loads run as a
//!   loop over the lanes (about 4 ns per component);
//! - arrays indexed in loops (even with a specialization-constant bound)
//!   are kept in memory and run about 2× slower than the same values
//!   written out: `warp_cost.comp` spells its per-camera terms out with
//!   macros (its arithmetic went from ~1.05 to ~0.26 CPU-s per frame);
//! - integer division runs lane by lane;
//! - a uniform `if` is not skipped, a per-lane `if` saves about 40 % when
//!   a whole group of lanes is false (`warp_cost` skips a camera's taps
//!   when none of an invocation's samples lies in it);
//! - `imageStore` and 64-bit stores are slower than plain stores;
//! - fully unrolling an SGM step over 48 `vec4` took ~30 s to compile.
//!
//! `sgm_path.comp` therefore runs one 8-lane subgroup per scanline, each
//! lane holding up to 8 `vec4` of hypotheses in registers, with neighbours
//! from subgroup shuffles and the minimum from `subgroupMin`, all steps of
//! a line in one dispatch. `omnislam bench depth --repeat 2`, idle:
//! 1.96 s per frame (normalise 0.31, warp 0.66, window 0.27, SGM 0.67,
//! regression 0.05), against 3.40 s before these changes; the CPU
//! reference takes 1.76 s.
#![allow(non_snake_case)]

pub mod buffer;
pub mod commands;
pub mod context;
mod error;
pub mod kernel;
pub mod shaders;
pub mod sweep;

pub use context::Context;
pub use error::VkError;
pub use sweep::{GpuStageTimes, GpuSweep};

//! # omnislam-vulkan
//!
//! omnislam's GPU side on raw Vulkan through `ash`: instance, device and
//! queue selection ([`Context`], environment variable
//! [`context::DEVICE_ENV`]), buffers, compute kernels, and the
//! spherical-sweep pipeline ([`GpuSweep`]: lookup tables, normalisation,
//! fused warp and matching cost, window filter, per-ray confidence
//! scaling, 8-path SGM, soft-argmin regression).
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
//!
//! Later measurements (process CPU seconds per kernel with
//! [`commands::PROFILE_ENV`], `examples/sweep_stages.rs`, machine load
//! 4–6 from other work, so ±15 % between runs; `examples/lvp_micro.rs`
//! for the per-lane figures):
//! - stores dominate: a `vec4` storage-buffer store costs ~12 ns per lane
//!   in a flat kernel and ~20 ns inside SGM's step loop, an empty
//!   64-invocation workgroup ~0.5–0.9 µs; SGM storing only at the last
//!   step took 0.55 instead of 1.38 CPU-s per frame, so the 8 aggregate
//!   read-modify-writes are ~60 % of SGM (its texel reads of the aggregate
//!   cost little). Neither lane-interleaved addresses (128 contiguous bytes
//!   per store) nor moving the stores out from under a branch (a separate
//!   warm-up loop) changed that; `imageStore` on an `rgba32f` storage
//!   texel buffer is 2–3× slower still. Hence the regression runs inside
//!   the last SGM path (no 8th volume store, no `regress` pass) and the
//!   first path reads no aggregate: SGM + regression 5–15 % less CPU;
//! - in `warp_cost` the bilinear tap fetches are ~60 % (without them 1.55
//!   instead of 3.6 CPU-s over 3 frames): ~17 ns per lane for these
//!   scattered fetches against ~5 ns for sequential ones. It is not the
//!   TLB: huge pages (`MADV_HUGEPAGE` on every mapping, 0.9 GB of them in
//!   use) changed nothing measurable; nor the lookups: a per-(ray,
//!   32 hypotheses) camera-visibility mask skipping them (2.15 of 4
//!   cameras see such a group on average, 2.5 per ray) changed nothing
//!   measurable either; local size 256 instead of 64 neither;
//! - loops are not free: the horizontal window fused into the warp (one
//!   invocation sliding along a row, the pointwise costs never stored) ran
//!   slower than the two kernels (3.3–4.5 against 3.2 CPU-s over 3
//!   frames), and a flat store kernel is 2–3× cheaper per element than
//!   the same stores in a loop;
//! - `LP_NATIVE_VECTOR_WIDTH=512` on this AVX-512 CPU changed nothing
//!   (LLVM 15 lavapipe stays at 256 bits).
//!
//! At load 3–6, `omnislam bench depth --repeat 2 --backend vulkan` gave
//! 2.9–5.7 s per frame for this code and 3.6–5.6 s for the code before
//! the fused regression, interleaved (the 1.0 s goal is not met; the
//! remaining floor is about 8 volume stores in SGM, 3 in the cost
//! stages and the warp's scattered tap fetches).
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

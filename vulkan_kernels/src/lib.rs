//! # omnislam-vulkan
//!
//! Will own omnislam's GPU side: Vulkan instance, device and queue selection,
//! buffers, compute pipelines, and the spherical-sweep kernels (warp, matching
//! cost, aggregation, soft-argmin regression) with their host-side API. Each
//! kernel has a CPU twin in `omnislam_core` and a parity test that holds the
//! two together on Mesa's lavapipe.
//!
//! Nothing is implemented yet: the kernels arrive with the spherical-sweep
//! depth issue.

//! Inference of the learned depth networks (OmniMVS+, Small+, Tiny+ of the
//! OmniSLAM paper): the CPU reference of every layer, over caller slices.
//!
//! | layer | module |
//! |---|---|
//! | 2D conv (+ bias, ReLU, residual) | [`conv2d`] |
//! | 3D conv | [`conv3d`] |
//! | 3D transposed conv | [`deconv3d`] |
//! | BN folded into the conv before it | [`batch_norm`] |
//! | what follows a conv: identity, ReLU, residual + ReLU | [`epilogue`] |
//! | features sampled on the sweep spheres | [`feature_sweep`] |
//! | the layers, their names and shapes, parameter counts | [`architecture`] |
//!
//! The sweep's lookup tables ([`crate::sweep::lookup`]), its bilinear
//! sampler ([`crate::sweep::warp::sample_bilinear`]) and its soft-argmin
//! regression ([`crate::sweep::regression`]) are the classical path's. The
//! PyTorch reference is `training/omnimvs/model.py`; the host's parity test
//! against its fixture and the network runner are in `host_sim`
//! (`depth::net_*`). Tensor layouts: [`shape`].
//!
//! Each layer computes a range of output channels, so that a host can run
//! disjoint ranges in parallel; none allocates.

pub mod architecture;
pub mod batch_norm;
pub mod conv2d;
pub mod conv3d;
pub mod deconv3d;
pub mod epilogue;
mod error;
pub mod feature_sweep;
pub mod shape;

pub use architecture::{LayerKind, LayerSpec, NetworkSize, Width, LAYERS};
pub use batch_norm::{fold_batch_norm, BatchNorm, OutputAxis};
pub use conv2d::Conv2d;
pub use conv3d::Conv3d;
pub use deconv3d::Deconv3d;
pub use epilogue::Epilogue;
pub use error::NnError;
pub use shape::{Shape2d, Shape3d};

//! The SPIR-V of every kernel, compiled from `shaders/*.comp` by `build.rs`
//! (glslc, validated by spirv-val).

macro_rules! spirv {
    ($name:literal) => {
        include_bytes!(concat!(env!("OUT_DIR"), "/", $name, ".spv"))
    };
}

/// Lookup table of an OCam camera.
pub const LOOKUP_OCAM: &[u8] = spirv!("lookup_ocam");
/// Masked mean and standard deviation of an image.
pub const IMAGE_STATS: &[u8] = spirv!("image_stats");
/// Per-camera normalisation.
pub const NORMALIZE: &[u8] = spirv!("normalize");
/// One pass (rows, then columns) of the `[1, 2, 1]/4` blur of a normalised image.
pub const BLUR121: &[u8] = spirv!("blur121");
/// Bilinear taps of a normalised image, one vec4 per sample.
pub const PACK_TAPS: &[u8] = spirv!("pack_taps");
/// Warp of every camera and the pointwise pair cost, fused.
pub const WARP_COST: &[u8] = spirv!("warp_cost");
/// Horizontal (wrapping) sliding box mean of a ray-major volume or of
/// interleaved image planes.
pub const VBOX_X: &[u8] = spirv!("vbox_x");
/// Vertical sliding box mean of a ray-major volume or of interleaved image
/// planes (and the local normalisation from the planes' means).
pub const VBOX_Y: &[u8] = spirv!("vbox_y");
/// Per-ray confidence scaling of a ray-major cost volume.
pub const CONFIDENCE: &[u8] = spirv!("confidence");
/// Guide image of edge-aware SGM.
pub const EDGE_GUIDE: &[u8] = spirv!("edge_guide");
/// One SGM path.
pub const SGM_PATH: &[u8] = spirv!("sgm_path");
/// Soft-argmin regression.
pub const REGRESS: &[u8] = spirv!("regress");
/// Network layer: 2D convolution with bias and epilogue.
pub const NN_CONV2D: &[u8] = spirv!("nn_conv2d");
/// Network layer: 3D convolution with bias and epilogue.
pub const NN_CONV3D: &[u8] = spirv!("nn_conv3d");
/// Network layer: 3D transposed convolution with bias and epilogue.
pub const NN_DECONV3D: &[u8] = spirv!("nn_deconv3d");
/// Network layer: a camera's features sampled on one sweep sphere.
pub const NN_FEATURE_SWEEP: &[u8] = spirv!("nn_feature_sweep");
/// TSDF: the blocks each pixel's ray passes through, as flags over a box of blocks.
pub const TSDF_ALLOC: &[u8] = spirv!("tsdf_alloc");
/// TSDF: the per-voxel projective update of the frame's blocks.
pub const TSDF_UPDATE: &[u8] = spirv!("tsdf_update");

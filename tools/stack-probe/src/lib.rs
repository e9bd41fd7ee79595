//! Concrete instances of omnislam-core's entry points, for the static stack
//! bound of `scripts/stack-bound.py` (issue 23).
//!
//! The core's entry points are generic over capacities (`Integrator<S>`,
//! `Odometry<CAMS, T, M, K, O>::process::<L>`), so a build of the core alone
//! holds no code for them. Each function here instantiates one at the
//! capacities the host uses (`host_sim/src/vo/setup.rs`,
//! [`DEFAULT_BLOCK_SIDE`]) under an unmangled `stack_probe_*` name; the
//! script disassembles the `thumbv7em-none-eabihf` release build of this
//! crate and its dependencies and walks the call graph from these names.
//! Nothing calls them.
#![no_std]

use omnislam_core::math::Se3;
use omnislam_core::tsdf::{
    extract_mesh, BlockStore, DepthFrame, HybridIntegrator, IntegrationStats, Integrator,
    MergedIntegrator, MeshBuffers, MeshConfig, MeshCounts, ProjectiveIntegrator, RayTable,
    SimpleIntegrator, TsdfError, DEFAULT_BLOCK_SIDE,
};
use omnislam_core::vo::odometry::{CameraFrame, FrameReport, Odometry, OdometryScratch};
use omnislam_core::vo::RigDepth;

/// Cameras of the rig.
pub const CAMS: usize = 4;
/// Tracks of the odometry (as `host_sim::vo::setup::MAX_TRACKS`).
pub const MAX_TRACKS: usize = 4096;
/// Landmarks (as `host_sim::vo::setup::MAX_LANDMARKS`).
pub const MAX_LANDMARKS: usize = 16384;
/// Keyframes of the window (as `host_sim::vo::setup::WINDOW`).
pub const WINDOW: usize = 6;
/// Observations per keyframe (as `host_sim::vo::setup::MAX_KF_OBSERVATIONS`).
pub const MAX_KF_OBSERVATIONS: usize = 2400;
/// Pyramid levels of a camera frame (as `host_sim::vo::setup::LEVELS`).
pub const LEVELS: usize = 4;

/// The odometry at the host's capacities.
pub type RigOdometry = Odometry<CAMS, MAX_TRACKS, MAX_LANDMARKS, WINDOW, MAX_KF_OBSERVATIONS>;

/// The default block store.
pub type Store<'a> = BlockStore<'a, DEFAULT_BLOCK_SIDE>;

/// One frame set of odometry (`Odometry::process`).
#[no_mangle]
pub fn stack_probe_odometry_process(
    odometry: &mut RigOdometry,
    prev: &[Option<CameraFrame<'_, LEVELS>>; CAMS],
    cur: &[Option<CameraFrame<'_, LEVELS>>; CAMS],
    depth: Option<&dyn RigDepth>,
    scratch: &mut OdometryScratch<'_>,
) -> FrameReport<CAMS> {
    odometry.process(prev, cur, depth, scratch)
}

macro_rules! integrate_probe {
    ($name:ident, $ty:ty, $what:literal) => {
        #[doc = concat!("TSDF integration of one depth map by ", $what, ".")]
        #[no_mangle]
        pub fn $name(
            integrator: &mut $ty,
            store: &mut Store<'_>,
            frame: &DepthFrame<'_>,
            rays: &RayTable<'_>,
            T_world_rig: &Se3,
        ) -> Result<IntegrationStats, TsdfError> {
            Integrator::<DEFAULT_BLOCK_SIDE>::integrate(integrator, store, frame, rays, T_world_rig)
        }
    };
}

integrate_probe!(
    stack_probe_tsdf_simple,
    SimpleIntegrator,
    "`SimpleIntegrator`"
);
integrate_probe!(
    stack_probe_tsdf_merged,
    MergedIntegrator<'_>,
    "`MergedIntegrator`"
);
integrate_probe!(
    stack_probe_tsdf_hybrid,
    HybridIntegrator<'_>,
    "`HybridIntegrator`"
);
integrate_probe!(
    stack_probe_tsdf_projective,
    ProjectiveIntegrator<'_>,
    "`ProjectiveIntegrator` (the Vulkan integration's twin)"
);

/// Mesh extraction of the default block store.
#[no_mangle]
pub fn stack_probe_tsdf_extract_mesh(
    store: &Store<'_>,
    voxel_size: f32,
    cfg: &MeshConfig,
    buf: &mut MeshBuffers<'_>,
) -> Result<MeshCounts, TsdfError> {
    extract_mesh(store, voxel_size, cfg, buf)
}

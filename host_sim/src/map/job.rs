//! Fusion over a dataset: depth maps and poses of a dataset fused into a
//! TSDF volume, written as `OUT/mesh.ply` (binary, metres, world frame)
//! and `OUT/map.json` ([`MapReport`]). `omnislam map` is this job with its
//! options parsed.

use super::dataset::{load_mapping_input, DepthSource, PoseSource};
use super::{write_ply, Fusion, MapBackend, Strategy};
use crate::io::depth_output::first_non_index;
use crate::progress::Progress;
use anyhow::{bail, Context};
use omnislam_core::sweep::EquirectGrid;
use omnislam_core::tsdf::{DepthEncoding, IntegratorConfig, MeshConfig, Weighting};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What [`fuse_dataset`] fuses, and how.
#[derive(Clone, Debug, PartialEq)]
pub struct MapParams {
    /// Depth maps to fuse; default the dataset's ground truth.
    pub depth: DepthSource,
    /// Poses `T_world_rig` of the frames; default the dataset's ground truth.
    pub poses: PoseSource,
    /// Voxel edge length, metres; default 0.15.
    pub voxel: f32,
    /// Truncation distance δ, metres; default `None`: 3 voxels.
    pub trunc: Option<f32>,
    /// A voxel must be observed more than this many times to be meshed;
    /// default 3.
    pub min_obs: u16,
    /// Longest ray (metres); further points carve free space up to it.
    /// Default 30.
    pub max_range: f32,
    /// Shortest ray, metres; default 0.1.
    pub min_range: f32,
    /// Integration strategy; default [`Strategy::Hybrid`] (the fastest at
    /// the same accuracy).
    pub strategy: Strategy,
    /// Where the depth maps are integrated; default [`MapBackend::Cpu`]
    /// (with [`MapParams::strategy`]). On Vulkan the strategy is the
    /// projective one on the device (falling back to the CPU and
    /// [`MapParams::strategy`] with a warning when no Vulkan driver exists).
    pub backend: MapBackend,
    /// Per-ray weight ρ = 1/|P−O|² instead of 1; default off.
    pub inverse_square_weight: bool,
    /// Voxel carving (off: only the ±δ band is updated); default on.
    pub carving: bool,
    /// Hypotheses of predicted index maps whose folder has no
    /// `depth.json`; default 192.
    pub ndepth: usize,
    /// Skip rays whose confidence is below this (`[0, 1]`, predicted depth
    /// only); default `None`: every ray is fused.
    pub min_confidence: Option<f32>,
    /// Block capacity of the map (8³ voxels, 6 KiB each, allocated up
    /// front); default 100 000.
    pub max_blocks: usize,
}

impl Default for MapParams {
    fn default() -> Self {
        Self {
            depth: DepthSource::GroundTruth,
            poses: PoseSource::GroundTruth,
            voxel: 0.15,
            trunc: None,
            min_obs: 3,
            max_range: 30.0,
            min_range: 0.1,
            strategy: Strategy::Hybrid,
            backend: MapBackend::Cpu,
            inverse_square_weight: false,
            carving: true,
            ndepth: 192,
            min_confidence: None,
            max_blocks: 100_000,
        }
    }
}

/// What a fusion did: the contents of `OUT/map.json`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct MapReport {
    /// Frames fused.
    pub frames: usize,
    /// Voxel edge length, metres.
    pub voxel_size: f32,
    /// Truncation distance δ, metres.
    pub truncation: f32,
    /// Integration strategy (`projective` on Vulkan).
    pub strategy: Strategy,
    /// Where the maps were integrated: `cpu` or `vulkan (device name)`.
    pub backend: String,
    /// Blocks allocated.
    pub blocks: usize,
    /// Block capacity.
    pub block_capacity: usize,
    /// Voxels observed at least once.
    pub observed_voxels: usize,
    /// Mesh vertices.
    pub vertices: usize,
    /// Mesh triangles.
    pub triangles: usize,
    /// Integration wall-clock time per frame, milliseconds.
    pub integration_ms_per_frame: f64,
    /// Meshing wall-clock time, milliseconds.
    pub meshing_ms: f64,
    /// Rays cast.
    pub rays_cast: u64,
    /// Voxel updates.
    pub voxel_updates: u64,
    /// Voxel updates dropped because the block store was full.
    pub voxels_dropped: u64,
    /// The mesh written (`OUT/mesh.ply`).
    #[serde(skip)]
    pub mesh: PathBuf,
}

/// The integrator configuration `params` describe, checked.
pub fn integrator_config(params: &MapParams) -> anyhow::Result<IntegratorConfig> {
    if !(params.voxel > 0.0 && params.voxel.is_finite()) {
        bail!("--voxel must be a positive number of metres");
    }
    let mut cfg = IntegratorConfig::new(params.voxel);
    if let Some(t) = params.trunc {
        if !(t > 0.0 && t.is_finite()) {
            bail!("--trunc must be a positive number of metres");
        }
        cfg.truncation = t;
    }
    cfg.max_ray_length = params.max_range;
    cfg.min_ray_length = params.min_range;
    cfg.carve = params.carving;
    if let Some(c) = params.min_confidence {
        if !(0.0..=1.0).contains(&c) {
            bail!("--min-confidence must be in [0, 1], got {c}");
        }
        if params.depth != DepthSource::GroundTruth {
            cfg.min_confidence = c;
        }
    }
    if params.inverse_square_weight {
        cfg.weighting = Weighting::InverseSquare;
    }
    cfg.validate()
        .map_err(|e| anyhow::anyhow!("{e} (check --voxel/--trunc/--max-range/--min-range)"))?;
    if params.max_blocks == 0 {
        bail!("--max-blocks must be at least 1");
    }
    Ok(cfg)
}

/// The mesher's filters for `params`: voxels observed more than
/// [`MapParams::min_obs`] times, with any weight.
pub fn mesh_config(params: &MapParams) -> MeshConfig {
    MeshConfig {
        min_weight: 1e-4,
        observation_threshold: params.min_obs,
    }
}

/// Fuses the depth maps of the dataset `data` at their poses and writes
/// `out/mesh.ply` and `out/map.json` (`out` is created).
pub fn fuse_dataset(
    data: &Path,
    out: &Path,
    params: &MapParams,
    progress: &dyn Progress,
) -> anyhow::Result<MapReport> {
    let cfg = integrator_config(params)?;
    let input = load_mapping_input(data, &params.depth, &params.poses, params.ndepth)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let first = input.read_depth(0)?;
    let grid = EquirectGrid::new(first.width, first.height, std::f64::consts::FRAC_PI_4);
    let mut fusion = Fusion::new(
        grid,
        cfg,
        params.strategy,
        params.max_blocks,
        params.backend,
    )?;
    progress.message(&format!(
        "fusing {} frames of {}×{} at v = {} m, δ = {} m, {:?} on {}",
        input.frames.len(),
        grid.width,
        grid.height,
        cfg.voxel_size,
        cfg.truncation,
        fusion.strategy(),
        fusion.backend_name()
    ));
    progress.start(input.frames.len());
    let (mut rays, mut updates, mut dropped) = (0u64, 0u64, 0u64);
    let mut integrate_s = 0.0f64;
    for (i, f) in input.frames.iter().enumerate() {
        let depth = if i == 0 {
            first.clone()
        } else {
            input.read_depth(i)?
        };
        if depth.width != grid.width || depth.height != grid.height {
            bail!(
                "{}: {}×{} depth map, the first one is {}×{}",
                f.depth.display(),
                depth.width,
                depth.height,
                grid.width,
                grid.height
            );
        }
        if let DepthEncoding::InverseDepthIndex(h) = input.encoding {
            // A predicted map holds soft-argmin indices in [0, N−1]; anything
            // else is not a map of these hypotheses (the integrator would
            // skip or misplace such rays without a word).
            if let Some((ray, v)) = first_non_index(&depth.data, h.count) {
                bail!(
                    "{}: ray {ray} holds {v}, not an index of {} hypotheses (0 … {})",
                    f.depth.display(),
                    h.count,
                    h.count - 1
                );
            }
        }
        // Read only when rays are filtered by it (predicted depth).
        let confidence = if cfg.min_confidence > f32::NEG_INFINITY {
            Some(input.read_confidence(i, depth.width, depth.height)?)
        } else {
            None
        };
        let t0 = Instant::now();
        let (st, _) = fusion
            .integrate(
                &depth.data,
                input.encoding,
                confidence.as_deref(),
                &f.T_world_rig,
            )
            .with_context(|| format!("integrating {}", f.depth.display()))?;
        integrate_s += t0.elapsed().as_secs_f64();
        rays += st.rays_cast as u64;
        updates += st.voxel_updates;
        dropped += st.voxels_dropped;
        progress.advance(i + 1, &format!("{} blocks", fusion.map().block_count()));
    }
    progress.finish();
    let backend = fusion.backend_name();
    let strategy = fusion.strategy();
    let map = fusion.map();
    if dropped > 0 {
        progress.message(&format!(
            "warning: the block store filled up ({} blocks); {dropped} voxel updates were dropped (raise --max-blocks)",
            map.block_capacity()
        ));
    }
    let t0 = Instant::now();
    let mesh = map.mesh(&mesh_config(params))?;
    let meshing_ms = t0.elapsed().as_secs_f64() * 1e3;
    let path = out.join("mesh.ply");
    write_ply(&path, &mesh)?;
    if mesh.vertices.is_empty() {
        progress.message(&format!(
            "warning: the mesh is empty: no surface was observed {} times or more (--min-obs) with weight",
            params.min_obs
        ));
    }
    let report = MapReport {
        frames: input.frames.len(),
        voxel_size: cfg.voxel_size,
        truncation: cfg.truncation,
        strategy,
        backend,
        blocks: map.block_count(),
        block_capacity: map.block_capacity(),
        observed_voxels: map.observed_voxels(),
        vertices: mesh.vertices.len(),
        triangles: mesh.triangles.len(),
        integration_ms_per_frame: integrate_s * 1e3 / input.frames.len() as f64,
        meshing_ms,
        rays_cast: rays,
        voxel_updates: updates,
        voxels_dropped: dropped,
        mesh: path,
    };
    let json = serde_json::to_string_pretty(&report)?;
    std::fs::write(out.join("map.json"), &json)
        .with_context(|| format!("writing {}", out.join("map.json").display()))?;
    Ok(report)
}

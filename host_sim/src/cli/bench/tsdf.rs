//! `omnislam bench tsdf`: TSDF integration and meshing speed on one core.
//!
//! Renders ground-truth inverse depth (640×160, ±45°) of the street canyon
//! (`sim::scenes::analytic::street_canyon`: ranges ~2 m … ∞, open sky) along a 1 m-step
//! drive, then times each integration strategy at each voxel size with
//! carving, clearing and a 30 m maximum range (the setting), and the
//! mesh extraction after the last frame, full and incremental (the blocks
//! changed by the last frame only). Single-threaded by construction on the
//! CPU; `--backend vulkan` times the Vulkan integration instead (the
//! projective strategy on the device, its steps' times in `gpu_ms`; on
//! lavapipe the kernels run on lavapipe's own worker threads, one per core
//! unless `LP_NUM_THREADS` says otherwise).

use crate::map::{
    Fusion, IncrementalMesher, IncrementalStats, MapBackend, Strategy, VulkanFrameTimes,
};
use crate::sim::ground_truth::omnidepth;
use crate::sim::scenes::analytic::street_canyon;
use anyhow::bail;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use omnislam_core::math::{Se3, Vector3};
use omnislam_core::sweep::EquirectGrid;
use omnislam_core::tsdf::{DepthEncoding, IntegratorConfig, MeshConfig, FAST_STOP_AFTER};
use std::time::Instant;

/// Arguments of `omnislam bench tsdf`.
#[derive(Debug, Args)]
pub struct BenchTsdfArgs {
    /// Frames to integrate per configuration.
    #[arg(long, default_value_t = 10)]
    pub frames: usize,
    /// Comma-separated voxel sizes, metres.
    #[arg(long, value_delimiter = ',', default_value = "0.15,0.05")]
    pub voxels: Vec<f32>,
    /// Maximum ray length, metres.
    #[arg(long, default_value_t = 30.0)]
    pub max_range: f32,
    /// Strategies to time.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "hybrid,merged,simple"
    )]
    pub strategies: Vec<Strategy>,
    /// Implementation: `cpu` (the `--strategies`) or `vulkan` (the
    /// projective strategy on a Vulkan device; `--strategies` is ignored;
    /// falls back to the CPU with a warning when no Vulkan driver exists).
    #[arg(long, value_enum, default_value_t = MapBackend::Cpu)]
    pub backend: MapBackend,
    /// Fast carving: stop a ray after this many voxels in a row already
    /// updated in the frame (0: off for simple and merged, the default of
    /// `FAST_STOP_AFTER` for hybrid).
    #[arg(long, default_value_t = 0)]
    pub carving_stop_after: u16,
    /// Do not clear free space along rays beyond the maximum range (sky);
    /// carving up to each surface stays on.
    #[arg(long)]
    pub no_clearing: bool,
    /// Also write the frames (inverse depth, little-endian f32, and
    /// `frames.json` with the grid and each `T_world_rig`) to this folder,
    /// for `scripts/bench-open3d.py`.
    #[arg(long)]
    pub dump_frames: Option<std::path::PathBuf>,
}

/// One timed configuration.
#[derive(Debug, serde::Serialize)]
struct BenchRow {
    strategy: Strategy,
    /// `cpu` or `vulkan (device name)`.
    backend: String,
    voxel_size: f32,
    /// Fast carving's stop count in effect (0: off).
    carving_stop_after: u16,
    frames: usize,
    ms_per_frame: f64,
    ms_per_frame_max: f64,
    /// CPU time of this thread per frame (Linux `schedstat`), immune to
    /// other processes' load; `None` where unavailable.
    cpu_ms_per_frame: Option<f64>,
    /// Vulkan backend: milliseconds per frame of each step (means).
    gpu_ms: Option<GpuStepMs>,
    pixel_rays_per_s: f64,
    rays_cast_per_frame: f64,
    voxel_updates_per_frame: f64,
    /// Hybrid strategy: cubes of voxels carved whole / updated voxel by
    /// voxel, per frame (`IntegrationStats::cells_carved`, `cells_projected`).
    cells_carved_per_frame: f64,
    cells_projected_per_frame: f64,
    /// Whole blocks carved with one held update (lazy free space), per frame.
    blocks_carved_whole_per_frame: f64,
    /// Voxels visited by the rays' walks, per frame.
    ray_steps_per_frame: f64,
    blocks: usize,
    voxels_dropped: u64,
    /// Full mesh after the last frame (marching cubes over every block).
    meshing_ms: f64,
    vertices: usize,
    /// Incremental re-mesh after the last frame (the mesher updated after
    /// the frame before): its time, what it re-meshed, and whether its mesh
    /// equals the full one.
    incremental_meshing_ms: f64,
    incremental: IncrementalStats,
    incremental_equals_full: bool,
}

/// Mean milliseconds per frame of the Vulkan integration's steps
/// ([`VulkanFrameTimes`]).
#[derive(Debug, Default, serde::Serialize)]
struct GpuStepMs {
    /// The pixels' classification on the CPU and their upload.
    prepare: f64,
    /// The allocation kernel (flag grid over the frame's box of blocks).
    alloc: f64,
    /// The CPU pass over the flags: blocks found or allocated.
    index: f64,
    /// The per-voxel update kernel.
    update: f64,
    /// The read-back of the changed blocks into the host store.
    read_back: f64,
}

impl GpuStepMs {
    fn add(&mut self, t: &VulkanFrameTimes) {
        self.prepare += t.gpu.prepare * 1e3;
        self.alloc += t.gpu.alloc * 1e3;
        self.index += t.gpu.index * 1e3;
        self.update += t.gpu.update * 1e3;
        self.read_back += t.read_back * 1e3;
    }

    fn mean(self, n: f64) -> Self {
        Self {
            prepare: self.prepare / n,
            alloc: self.alloc / n,
            index: self.index / n,
            update: self.update / n,
            read_back: self.read_back / n,
        }
    }
}

/// Runs `omnislam bench tsdf`.
pub fn run(args: &BenchTsdfArgs) -> anyhow::Result<()> {
    if args.frames == 0 {
        bail!("--frames must be at least 1");
    }
    if args.voxels.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        bail!("--voxels must be positive metres");
    }
    let grid = EquirectGrid::default();
    let world = street_canyon(1);
    let poses: Vec<Se3> = (0..args.frames)
        .map(|i| {
            Se3::from_axis_angle_translation(
                &Vector3::new(0.0, 0.02 * i as f64, 0.0),
                &Vector3::new(0.3 * (i as f64 * 0.7).sin(), 0.0, i as f64 - 5.0),
            )
        })
        .collect();
    eprintln!(
        "rendering {} frames of {}×{} (street canyon)…",
        args.frames, grid.width, grid.height
    );
    let depths: Vec<Vec<f32>> = poses.iter().map(|p| omnidepth(&world, &grid, p)).collect();
    if let Some(dir) = &args.dump_frames {
        dump_frames(dir, &grid, &poses, &depths)?;
    }
    let strategies = match args.backend {
        MapBackend::Cpu => args.strategies.clone(),
        MapBackend::Vulkan => vec![Strategy::Projective],
    };
    let configs: Vec<(Strategy, f32)> = args
        .voxels
        .iter()
        .flat_map(|&v| strategies.iter().map(move |&s| (s, v)))
        .collect();
    let bar = ProgressBar::new((configs.len() * args.frames) as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} frames {elapsed_precise} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut rows = Vec::new();
    for (strategy, v) in configs {
        bar.set_message(format!("{strategy:?} v = {v} m"));
        let mut cfg = IntegratorConfig::new(v);
        cfg.max_ray_length = args.max_range;
        cfg.carving_stop_after = args.carving_stop_after;
        cfg.clear_beyond_max = !args.no_clearing;
        // Blocks for the free space and surfaces within 30 m of a 6 m drive
        // (~260 000 at 0.05 m, ~12 000 at 0.15 m for 6 frames; 6 KiB each,
        // allocated up front, at most 450 000 = 2.6 GiB); a full store
        // skips and counts (`voxels_dropped`).
        let max_blocks = (16_000.0 * (0.15 / v as f64).powi(3)).ceil() as usize;
        let mut fusion = Fusion::new(
            grid,
            cfg,
            strategy,
            max_blocks.clamp(1024, 450_000),
            args.backend,
        )?;
        let backend = fusion.backend_name();
        let mut gpu_ms: Option<GpuStepMs> = None;
        let mut dropped = 0u64;
        let (mut total, mut worst, mut pixels, mut cast, mut updates) =
            (0.0, 0.0f64, 0u64, 0u64, 0u64);
        let mut cpu_total = Some(0.0f64);
        let (mut carved, mut projected, mut whole, mut steps) = (0u64, 0u64, 0u64, 0u64);
        let mut mesher = IncrementalMesher::new(MeshConfig::default());
        for (i, (d, p)) in depths.iter().zip(&poses).enumerate() {
            if i + 1 == depths.len() {
                // The mesh before the last frame, untimed.
                mesher.update(fusion.map())?;
            }
            let c0 = thread_cpu_seconds();
            let t0 = Instant::now();
            let (st, gpu_times) = fusion.integrate(d, DepthEncoding::InverseDepth, None, p)?;
            let dt = t0.elapsed().as_secs_f64();
            if let Some(t) = gpu_times {
                gpu_ms.get_or_insert_with(GpuStepMs::default).add(&t);
            }
            cpu_total = match (cpu_total, c0, thread_cpu_seconds()) {
                (Some(acc), Some(a), Some(b)) => Some(acc + (b - a)),
                _ => None,
            };
            total += dt;
            worst = worst.max(dt);
            pixels += (st.surface_rays + st.clearing_rays) as u64;
            cast += st.rays_cast as u64;
            updates += st.voxel_updates;
            carved += st.cells_carved as u64;
            projected += st.cells_projected as u64;
            whole += st.blocks_carved_whole as u64;
            steps += st.ray_steps;
            dropped += st.voxels_dropped;
            bar.inc(1);
        }
        let t0 = Instant::now();
        let strategy = fusion.strategy();
        let map = fusion.map();
        let incremental_mesh = mesher.update(map)?;
        let incremental_meshing_ms = t0.elapsed().as_secs_f64() * 1e3;
        let t0 = Instant::now();
        let mesh = map.mesh(&MeshConfig::default())?;
        let meshing_ms = t0.elapsed().as_secs_f64() * 1e3;
        let n = args.frames as f64;
        rows.push(BenchRow {
            strategy,
            backend,
            voxel_size: v,
            carving_stop_after: match (strategy, args.carving_stop_after) {
                (Strategy::Hybrid, 0) => FAST_STOP_AFTER,
                (_, n) => n,
            },
            frames: args.frames,
            ms_per_frame: total * 1e3 / n,
            ms_per_frame_max: worst * 1e3,
            // The kernels of the Vulkan path run on other threads.
            cpu_ms_per_frame: cpu_total.filter(|_| gpu_ms.is_none()).map(|c| c * 1e3 / n),
            gpu_ms: gpu_ms.map(|g| g.mean(n)),
            pixel_rays_per_s: pixels as f64 / total,
            rays_cast_per_frame: cast as f64 / n,
            voxel_updates_per_frame: updates as f64 / n,
            cells_carved_per_frame: carved as f64 / n,
            cells_projected_per_frame: projected as f64 / n,
            blocks_carved_whole_per_frame: whole as f64 / n,
            ray_steps_per_frame: steps as f64 / n,
            blocks: map.block_count(),
            voxels_dropped: dropped,
            meshing_ms,
            vertices: mesh.vertices.len(),
            incremental_meshing_ms,
            incremental: mesher.stats(),
            incremental_equals_full: incremental_mesh == mesh,
        });
    }
    bar.finish_and_clear();
    let out = serde_json::json!({
        "grid": [grid.width, grid.height],
        "max_range_m": args.max_range,
        "carving": true,
        "clearing_beyond_max": !args.no_clearing,
        "carving_stop_after": args.carving_stop_after,
        // The integrating thread; on Vulkan lavapipe's own workers run the
        // kernels (`LP_NUM_THREADS`, default one per core).
        "threads": 1,
        "backend": args.backend,
        "results": rows,
    });
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}

/// Writes the frames for `scripts/bench-open3d.py`: `frame_NNN.f32` (the
/// inverse-depth map, 1/m, 0 where no surface, row-major little-endian
/// `f32`) and `frames.json` (grid size, `φmax` in radians, each frame's
/// file and `T_world_rig` as a row-major 4×4).
fn dump_frames(
    dir: &std::path::Path,
    grid: &EquirectGrid,
    poses: &[Se3],
    depths: &[Vec<f32>],
) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)?;
    let mut frames = Vec::new();
    for (i, (p, d)) in poses.iter().zip(depths).enumerate() {
        let file = format!("frame_{i:03}.f32");
        let bytes: Vec<u8> = d.iter().flat_map(|x| x.to_le_bytes()).collect();
        std::fs::write(dir.join(&file), bytes)?;
        let r = p.rotation.matrix();
        let t = p.translation;
        let m: Vec<f64> = (0..4)
            .flat_map(|i| {
                (0..4).map(move |j| match (i, j) {
                    (3, 3) => 1.0,
                    (3, _) => 0.0,
                    (_, 3) => [t.x, t.y, t.z][i],
                    _ => r[(i, j)],
                })
            })
            .collect();
        frames.push(serde_json::json!({ "file": file, "T_world_rig": m }));
    }
    let meta = serde_json::json!({
        "width": grid.width,
        "height": grid.height,
        "max_latitude": grid.max_latitude,
        "frames": frames,
    });
    std::fs::write(
        dir.join("frames.json"),
        serde_json::to_string_pretty(&meta)?,
    )?;
    Ok(())
}

/// CPU time consumed by the calling thread so far, seconds (the first field
/// of Linux's `/proc/thread-self/schedstat`, nanoseconds); `None` elsewhere.
fn thread_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: u64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns as f64 * 1e-9)
}

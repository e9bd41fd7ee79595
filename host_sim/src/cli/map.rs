//! `omnislam map`: TSDF fusion of 360° depth maps and poses into a mesh.
//!
//! Reads `--data DIR` (OmniMVS layout), fuses the ground-truth inverse depth
//! (`--depth gt`, `DIR/omnidepth_gt_640/NNNNN.tiff`, 1/m) or a folder of
//! `omnislam depth` outputs (inverse-depth index maps, decoded with the
//! hypotheses of the folder's `depth.json`, else with the config's
//! `omnimvs_sweep_min_depth` and `--ndepth`) at the poses of
//! `--poses gt` (`DIR/trajectory_gt.tum`) or a TUM file (rig→world), and
//! writes `OUT/mesh.ply` (binary, metres, world frame) and `OUT/map.json`:
//! the job [`crate::map::fuse_dataset`] with its options parsed. `--backend
//! vulkan` integrates on a Vulkan device ([`crate::map::VulkanTsdf`], the
//! projective strategy), `--backend cpu` (the default) with `--strategy`.

use super::progress::{Bar, FRAMES};
use crate::map::dataset::{DepthSource, PoseSource};
use crate::map::{fuse_dataset, MapBackend, MapParams, MapReport, Strategy};
use clap::Args;
use std::path::PathBuf;

/// Arguments of `omnislam map`.
#[derive(Debug, Args)]
pub struct MapArgs {
    /// Dataset folder (OmniMVS layout).
    #[arg(long)]
    pub data: PathBuf,
    /// `gt` (the dataset's inverse depth, 1/m) or a folder of inverse-depth
    /// index maps (`NNNNN.tiff`, as `omnislam depth` writes them).
    #[arg(long, default_value = "gt")]
    pub depth: String,
    /// `gt` (`DIR/trajectory_gt.tum`) or a TUM file of `T_world_rig` poses.
    #[arg(long, default_value = "gt")]
    pub poses: String,
    /// Output folder (created).
    #[arg(long)]
    pub out: PathBuf,
    /// Voxel edge length, metres.
    #[arg(long, default_value_t = 0.15)]
    pub voxel: f32,
    /// Truncation distance δ, metres (default 3 voxels).
    #[arg(long)]
    pub trunc: Option<f32>,
    /// A voxel must be observed more than this many times to be meshed.
    #[arg(long, default_value_t = 3)]
    pub min_obs: u16,
    /// Longest ray (metres); further points carve free space up to it.
    #[arg(long, default_value_t = 30.0)]
    pub max_range: f32,
    /// Shortest ray, metres.
    #[arg(long, default_value_t = 0.1)]
    pub min_range: f32,
    /// Integration strategy (hybrid is the fastest at the same accuracy; see
    /// `omnislam bench tsdf` and the urban GT test of `map::tests`).
    #[arg(long, value_enum, default_value_t = Strategy::Hybrid)]
    pub strategy: Strategy,
    /// Implementation: `cpu` (the `--strategy` integrator) or `vulkan` (the
    /// projective strategy on a Vulkan device, lavapipe without a GPU;
    /// falls back to `cpu` with a warning when no Vulkan driver exists).
    #[arg(long, value_enum, default_value_t = MapBackend::Cpu)]
    pub backend: MapBackend,
    /// Per-ray weight ρ = 1/|P−O|² instead of 1.
    #[arg(long)]
    pub inverse_square_weight: bool,
    /// Turn voxel carving off (only the ±δ band is updated).
    #[arg(long)]
    pub no_carving: bool,
    /// Number of inverse-depth hypotheses of predicted index maps when their
    /// folder has no `depth.json`.
    #[arg(long, default_value_t = 192)]
    pub ndepth: usize,
    /// Skip rays whose confidence is below this (`[0, 1]`, from the
    /// `NNNNN_conf.png` that `omnislam depth` writes beside each predicted
    /// map; ignored with `--depth gt`). It trades completeness for
    /// accuracy: on the demo's urban frames (against the map of the true
    /// depth, at 0.3 m) none 0.775 / 0.918, 0.7 0.761 / 0.924, 0.8 0.709 /
    /// 0.939, 0.85 0.599 / 0.952, so by default every ray is fused.
    #[arg(long)]
    pub min_confidence: Option<f32>,
    /// Block capacity of the map (8³ voxels, 6 KiB each, allocated up front:
    /// 100 000 blocks take 600 MiB).
    #[arg(long, default_value_t = 100_000)]
    pub max_blocks: usize,
}

impl MapArgs {
    /// The job's parameters these options describe.
    pub fn params(&self) -> MapParams {
        MapParams {
            depth: DepthSource::parse(&self.depth),
            poses: PoseSource::parse(&self.poses),
            voxel: self.voxel,
            trunc: self.trunc,
            min_obs: self.min_obs,
            max_range: self.max_range,
            min_range: self.min_range,
            strategy: self.strategy,
            backend: self.backend,
            inverse_square_weight: self.inverse_square_weight,
            carving: !self.no_carving,
            ndepth: self.ndepth,
            min_confidence: self.min_confidence,
            max_blocks: self.max_blocks,
        }
    }
}

/// Runs `omnislam map`.
pub fn run(args: &MapArgs) -> anyhow::Result<()> {
    let report = fuse_dataset(
        &args.data,
        &args.out,
        &args.params(),
        &Bar::new(FRAMES).cleared(),
    )?;
    print_report(&report);
    Ok(())
}

/// The one-line summary of a fusion on stdout.
pub fn print_report(report: &MapReport) {
    println!(
        "{} blocks ({} observed voxels), {} vertices, {} triangles; integration {:.1} ms/frame ({:?} on {}), meshing {:.1} ms; wrote {}",
        report.blocks,
        report.observed_voxels,
        report.vertices,
        report.triangles,
        report.integration_ms_per_frame,
        report.strategy,
        report.backend,
        report.meshing_ms,
        report.mesh.display()
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::{write_tiff_f32, write_tum, MapF32, TumPose};
    use crate::map::read_ply;
    use crate::sim::ground_truth::omnidepth;
    use crate::sim::scenes::analytic::shapes_world;
    use crate::sim::shape::Shape;
    use glam::Vec3;
    use omnislam_core::math::{Se3, Vector3};
    use omnislam_core::sweep::{EquirectGrid, InverseDepthHypotheses};
    use std::path::Path;

    fn args(data: PathBuf, out: PathBuf) -> MapArgs {
        MapArgs {
            data,
            depth: "gt".into(),
            poses: "gt".into(),
            out,
            voxel: 0.15,
            trunc: None,
            min_obs: 3,
            max_range: 10.0,
            min_range: 0.1,
            strategy: Strategy::Merged,
            backend: MapBackend::Cpu,
            inverse_square_weight: false,
            no_carving: false,
            ndepth: 192,
            max_blocks: 20_000,
            min_confidence: None,
        }
    }

    /// A fresh folder `root` with `root/data`: three ground-truth frames
    /// of a floor and a sphere, their poses and a `config.yaml` holding the
    /// sweep's minimum depth (0.5 m).
    fn gt_dataset(name: &str) -> (PathBuf, PathBuf) {
        let root =
            std::env::temp_dir().join(format!("omnislam-map-cli-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let data = root.join("data");
        std::fs::create_dir_all(data.join("omnidepth_gt_640")).unwrap();
        let world = shapes_world(
            &[
                Shape::rect(Vec3::new(-20.0, 1.6, -20.0), Vec3::new(20.0, 1.6, 20.0)),
                Shape::Sphere {
                    center: Vec3::new(0.0, 0.0, 3.0),
                    radius: 1.0,
                },
            ],
            4.0,
            1,
        );
        let grid = EquirectGrid::default();
        let mut poses = Vec::new();
        for i in 0..3 {
            let pose = Se3::from_axis_angle_translation(
                &Vector3::new(0.0, 0.1 * i as f64, 0.0),
                &Vector3::new(0.4 * i as f64, 0.0, 0.2 * i as f64),
            );
            let inv = MapF32 {
                width: grid.width,
                height: grid.height,
                data: omnidepth(&world, &grid, &pose),
            };
            let path = data.join(format!("omnidepth_gt_640/{:05}.tiff", i + 1));
            write_tiff_f32(&path, &inv).unwrap();
            poses.push(TumPose {
                t: i as f64 * 0.1,
                T_world_rig: pose,
            });
        }
        write_tum(&data.join("trajectory_gt.tum"), &poses).unwrap();
        std::fs::write(data.join("config.yaml"), "omnimvs_sweep_min_depth: 0.5\n").unwrap();
        (root, data)
    }

    /// The ground-truth frames of `data` as index maps of `hyps` in the new
    /// folder `root/pred` (what `omnislam depth` would write were it
    /// exact), which is returned.
    fn write_index_maps(root: &Path, data: &Path, hyps: &InverseDepthHypotheses) -> PathBuf {
        let pred = root.join("pred");
        std::fs::create_dir_all(&pred).unwrap();
        for i in 1..=3 {
            let gt = crate::io::read_tiff_f32(&data.join(format!("omnidepth_gt_640/{i:05}.tiff")))
                .unwrap();
            let index = MapF32 {
                data: gt
                    .data
                    .iter()
                    .map(|&v| hyps.index(v as f64) as f32)
                    .collect(),
                ..gt
            };
            write_tiff_f32(&pred.join(format!("{i:05}.tiff")), &index).unwrap();
        }
        pred
    }

    #[test]
    fn map_then_eval_on_a_small_gt_dataset_and_bad_input() {
        let (root, data) = gt_dataset("gt");
        let out = root.join("out");
        run(&args(data.clone(), out.clone())).unwrap();
        let mesh = read_ply(&out.join("mesh.ply")).unwrap();
        assert!(mesh.vertices.len() > 1000);
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("map.json")).unwrap()).unwrap();
        assert_eq!(report["frames"], 3);
        assert_eq!(report["vertices"], mesh.vertices.len());
        // Bad input: clear errors, no panics.
        let mut bad = args(data.clone(), root.join("bad"));
        bad.voxel = -1.0;
        assert!(run(&bad).is_err());
        let missing = args(root.join("nowhere"), root.join("bad"));
        let e = run(&missing).unwrap_err();
        assert!(format!("{e:#}").contains("nowhere"), "{e:#}");
        let mut pred = args(data.clone(), root.join("bad"));
        pred.depth = root.join("no_depth_dir").display().to_string();
        assert!(run(&pred).is_err());
        let _ = std::fs::remove_dir_all(&root);
    }

    /// `--backend vulkan` writes the mesh of its CPU twin (`--backend cpu
    /// --strategy projective`), vertex for vertex, and `map.json` says
    /// which backend and strategy ran (skipped loudly without a Vulkan
    /// driver, a failure under `CI=true`).
    #[test]
    fn map_on_vulkan_writes_the_mesh_of_its_cpu_twin() {
        let (root, data) = gt_dataset("vulkan");
        let mut twin = args(data.clone(), root.join("twin"));
        twin.strategy = Strategy::Projective;
        run(&twin).unwrap();
        let mut vk = args(data.clone(), root.join("vk"));
        vk.backend = MapBackend::Vulkan;
        run(&vk).unwrap();
        let report: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(root.join("vk").join("map.json")).unwrap(),
        )
        .unwrap();
        let backend = report["backend"].as_str().unwrap().to_owned();
        if !backend.starts_with("vulkan") {
            crate::samples::skip("no Vulkan device for `omnislam map --backend vulkan`");
            let _ = std::fs::remove_dir_all(&root);
            return;
        }
        assert_eq!(report["strategy"], "Projective");
        let mesh = |n: &str| read_ply(&root.join(n).join("mesh.ply")).unwrap().vertices;
        let (a, b) = (mesh("twin"), mesh("vk"));
        assert!(a.len() > 1000, "{} vertices", a.len());
        assert!(a == b, "twin {} vertices, vulkan {}", a.len(), b.len());
        let _ = std::fs::remove_dir_all(&root);
    }

    /// Predicted index maps of 96 hypotheses from 0.8 m, described by the
    /// `depth.json` beside them, fuse to the map of the true depth although
    /// `--ndepth` says 192 and the config 0.5 m; without the description
    /// they would be decoded with those and land elsewhere.
    #[test]
    fn predicted_maps_decode_with_the_hypotheses_of_their_depth_json() {
        let (root, data) = gt_dataset("meta");
        let geometry = omnislam_core::sweep::SweepGeometry::new(640, 160, 96, 0.8);
        let hyps = geometry.hypotheses;
        let pred = write_index_maps(&root, &data, &hyps);
        let mut meta = crate::io::depth_output::DepthMeta::new(
            &geometry,
            &omnislam_core::sweep::SweepParams::default(),
            "test".into(),
            &data,
        );
        meta.frames = vec![1, 2, 3];
        meta.write(&pred).unwrap();
        // A map the description does not list (an aborted run's) is not fused.
        std::fs::copy(pred.join("00001.tiff"), pred.join("00009.tiff")).unwrap();
        run(&args(data.clone(), root.join("truth"))).unwrap();
        let mut from_pred = args(data.clone(), root.join("pred_map"));
        from_pred.depth = pred.display().to_string();
        run(&from_pred).unwrap();
        let score = |name: &str| {
            let mesh = |n: &str| read_ply(&root.join(n).join("mesh.ply")).unwrap().vertices;
            let e = crate::map::evaluate_map(&mesh(name), &mesh("truth"), &[0.1]);
            (e.scores[0].completeness, e.scores[0].accuracy)
        };
        let (c, a) = score("pred_map");
        assert!(c > 0.95 && a > 0.95, "with depth.json: {c} / {a}");
        std::fs::remove_file(pred.join("depth.json")).unwrap();
        std::fs::remove_file(pred.join("00009.tiff")).unwrap();
        from_pred.out = root.join("undescribed");
        run(&from_pred).unwrap();
        let (c, a) = score("undescribed");
        assert!(c < 0.5 && a < 0.5, "without depth.json: {c} / {a}");
        let _ = std::fs::remove_dir_all(&root);
    }

    /// Predicted index maps with confidence maps beside them: a sure
    /// frame fuses as without the filter, an unsure one not at all, and a
    /// missing map or a threshold outside `[0, 1]` is a clear error.
    #[test]
    fn min_confidence_reads_the_confidence_maps_beside_predicted_depth() {
        let (root, data) = gt_dataset("conf");
        let hyps = InverseDepthHypotheses::from_min_depth(192, 0.5);
        let grid = EquirectGrid::default();
        let pred = write_index_maps(&root, &data, &hyps);
        let conf = |i: usize, value: u8| {
            image::save_buffer(
                pred.join(format!("{i:05}_conf.png")),
                &vec![value; grid.width * grid.height],
                grid.width as u32,
                grid.height as u32,
                image::ExtendedColorType::L8,
            )
            .unwrap()
        };
        let with = |name: &str, min_confidence: Option<f32>| {
            let mut a = args(data.clone(), root.join(name));
            a.depth = pred.display().to_string();
            a.min_confidence = min_confidence;
            a
        };
        let vertices = |name: &str| {
            read_ply(&root.join(name).join("mesh.ply"))
                .unwrap()
                .vertices
        };
        // No confidence map yet: without the filter fine, with it an error.
        run(&with("plain", None)).unwrap();
        let e = run(&with("missing", Some(0.5))).unwrap_err();
        assert!(format!("{e:#}").contains("confidence"), "{e:#}");
        for i in 1..=3 {
            conf(i, 255);
        }
        run(&with("sure", Some(0.5))).unwrap();
        assert!(!vertices("plain").is_empty());
        assert_eq!(vertices("sure"), vertices("plain"));
        for i in 1..=3 {
            conf(i, 100);
        }
        run(&with("unsure", Some(0.5))).unwrap();
        assert!(vertices("unsure").is_empty());
        assert!(run(&with("bad", Some(1.5))).is_err());
        image::save_buffer(
            pred.join("00002_conf.png"),
            &[255u8; 100],
            10,
            10,
            image::ExtendedColorType::L8,
        )
        .unwrap();
        let e = run(&with("small", Some(0.5))).unwrap_err();
        assert!(format!("{e:#}").contains("10×10 confidence map"), "{e:#}");
        // Values that are no index of the hypotheses: a clear error.
        for bad in [f32::NAN, -5.0, 1e30] {
            write_tiff_f32(
                &pred.join("00003.tiff"),
                &MapF32::filled(grid.width, grid.height, bad),
            )
            .unwrap();
            let e = run(&with("bad_index", None)).unwrap_err();
            assert!(format!("{e:#}").contains("not an index of 192"), "{e:#}");
        }
        let _ = std::fs::remove_dir_all(&root);
    }
}

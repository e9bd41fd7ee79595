//! The pipeline end to end through its library calls: a simulated
//! sequence (`sim::simulate`), its depth (`depth::run_dataset`), maps fused
//! from the estimated and from the true depth (`map::fuse_dataset`), and
//! both measured (`depth::dataset_eval::evaluate_dataset`,
//! `map::evaluate_mesh_files`), on two frame sets of the urban scene seen
//! by the built-in rig at a quarter of its size (200×192 images), with a
//! 48-hypothesis sweep on the CPU.

use omnislam_sim::calib::{default_rig, omnimvs::write_config};
use omnislam_sim::depth::dataset_eval::{evaluate_dataset, DepthEvalParams};
use omnislam_sim::depth::{run_dataset, Backend, DepthParams, SweepSettings};
use omnislam_sim::map::dataset::DepthSource;
use omnislam_sim::map::{evaluate_mesh_files, fuse_dataset, MapParams};
use omnislam_sim::progress::Progress;
use omnislam_sim::sim::rigs::scaled;
use omnislam_sim::sim::{simulate, SceneKind, SimParams};
use omnislam_tests::scratch_dir;
use std::sync::atomic::{AtomicUsize, Ordering};

/// A [`Progress`] that remembers the total announced and the last count
/// reported.
#[derive(Default)]
struct Count {
    total: AtomicUsize,
    done: AtomicUsize,
    finished: AtomicUsize,
}

impl Progress for Count {
    fn start(&self, total: usize) {
        self.total.store(total, Ordering::Relaxed);
    }
    fn advance(&self, done: usize, _note: &str) {
        self.done.fetch_max(done, Ordering::Relaxed);
    }
    fn finish(&self) {
        self.finished.fetch_add(1, Ordering::Relaxed);
    }
}

impl Count {
    /// `(total, last done, finishes)`.
    fn seen(&self) -> (usize, usize, usize) {
        (
            self.total.load(Ordering::Relaxed),
            self.done.load(Ordering::Relaxed),
            self.finished.load(Ordering::Relaxed),
        )
    }
}

#[test]
fn sim_depth_map_eval_on_a_quarter_size_urban_sequence() {
    let root = scratch_dir("pipeline");
    let rig_file = root.join("rig.yaml");
    write_config(&scaled(&default_rig(), 0.25).unwrap(), &rig_file).unwrap();
    let data = root.join("data");

    let progress = Count::default();
    let sim = SimParams {
        rig_file: Some(rig_file),
        ..SimParams::new(SceneKind::Urban, 2)
    };
    let report = simulate(&sim, &data, &progress).unwrap();
    assert_eq!(report.frames, 2);
    assert_eq!(progress.seen(), (2, 2, 1));
    assert!(data.join("trajectory_gt.tum").is_file());

    let progress = Count::default();
    let depth = root.join("depth");
    let params = DepthParams {
        backend: Backend::Cpu,
        sweep: SweepSettings {
            ndepth: 48,
            ..SweepSettings::default()
        },
        ..DepthParams::default()
    };
    let report = run_dataset(&data, &depth, &params, &progress).unwrap();
    assert_eq!(report.frames, vec![1, 2]);
    assert_eq!(report.backend, "cpu");
    assert_eq!(progress.seen(), (2, 2, 1));

    let evaluation = evaluate_dataset(&data, &depth, &DepthEvalParams::default()).unwrap();
    assert_eq!(evaluation.ndepth, 48, "decoded with its depth.json");
    assert_eq!(evaluation.metrics.frames, 2);
    // E is in percent of the index range: a sweep that found the scene's
    // structure is off by a few hypotheses on average, not by a tenth of
    // the range.
    let mean_e = evaluation.metrics.mean_e;
    eprintln!("depth: mean E {mean_e:.3} %");
    assert!(mean_e > 0.0 && mean_e < 3.0, "mean E {mean_e} %");

    let map = |source: DepthSource, name: &str| {
        let progress = Count::default();
        let params = MapParams {
            depth: source,
            ..MapParams::default()
        };
        let report = fuse_dataset(&data, &root.join(name), &params, &progress).unwrap();
        assert_eq!(progress.seen(), (2, 2, 1));
        assert_eq!(report.frames, 2);
        assert!(
            report.vertices > 1000,
            "{name}: {} vertices",
            report.vertices
        );
        report.mesh
    };
    let estimated = map(DepthSource::Predicted(depth), "map");
    let truth = map(DepthSource::GroundTruth, "map_gt");

    // The map of the true depth lies on the simulator's surface sample
    // (every 4th ground-truth ray: 20 m away its points are 0.8 m apart,
    // so the share within 0.3 m stays below 1; wrong poses or frames would
    // scatter the map and bring it near 0).
    let on_surface = evaluate_mesh_files(&truth, &data.join("scene_gt.ply"), &[0.3]).unwrap();
    let accuracy = on_surface.scores[0].accuracy;
    eprintln!("true-depth map on the surface sample at 0.3 m: accuracy {accuracy:.3}");
    assert!(
        accuracy > 0.75,
        "true-depth map on the surface: accuracy {accuracy}"
    );
    // The estimated map covers most of the true-depth map, within 0.3 m.
    let against_truth = evaluate_mesh_files(&estimated, &truth, &[0.3]).unwrap();
    let (c, a) = (
        against_truth.scores[0].completeness,
        against_truth.scores[0].accuracy,
    );
    eprintln!(
        "estimated map against the true-depth map at 0.3 m: completeness {c:.3}, accuracy {a:.3}"
    );
    assert!(
        c > 0.5 && a > 0.5,
        "estimated map: completeness {c}, accuracy {a}"
    );
    let _ = std::fs::remove_dir_all(&root);
}

//! The simulator's "must hold" properties (issue 3): exact ground truth,
//! photo-consistency at the true depth, determinism, and output that the
//! same readers load as the real samples.
//!
//! Images are rendered with the built-in rig scaled down (`sim::rigs::scaled`)
//! where the property does not depend on the image size, so the whole file
//! runs in a few seconds.
//!
//! **Anti-aliasing tolerance** (exactness test): a rendered pixel is the mean
//! of its 2×2 sub-samples, so it may differ from the texture at one point of
//! its footprint by the texture's spread over the footprint. The test samples
//! the shaded world on a 5×5 grid over the pixel's footprint (offsets −½ … ½
//! pixel, which include the renderer's ±¼ sub-samples) and accepts
//! `|rendered − direct| ≤ (max − min of the 25 samples) + 1 level`
//! (8-bit levels; 1 level covers the rounding).

use glam::Vec3;
use nalgebra::{Vector2, Vector3};
use omnislam_core::camera::{CameraModel, Rig};
use omnislam_core::math::Se3;
use omnislam_core::sweep::EquirectGrid;
use omnislam_sim::calib::{self, RigConfig};
use omnislam_sim::dataset::{Dataset, GT_DEPTH_DIR};
use omnislam_sim::sim::ground_truth::omnidepth;
use omnislam_sim::sim::rays::RigRays;
use omnislam_sim::sim::render::{pose_f32, render_rig, RenderOptions};
use omnislam_sim::sim::rigs::scaled;
use omnislam_sim::sim::rng::SplitMix64;
use omnislam_sim::sim::scenes::{build, Scene, SceneKind, SceneParams};
use omnislam_sim::sim::sequence::{generate, sequence_poses, SequenceSpec};
use omnislam_sim::sim::shape::Ray;
use omnislam_sim::sim::World;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The built-in rig at `factor` of its size.
fn small_rig(factor: f64) -> RigConfig {
    scaled(&calib::default_rig(), factor).expect("the built-in rig scales")
}

/// A scene, its rig, one rig pose and the ideal (no camera effects) images.
struct RenderedPose {
    scene: Scene,
    rig: Rig<4>,
    rays: RigRays,
    pose: Se3,
    images: Vec<Vec<u8>>,
}

fn frame(kind: SceneKind, seed: u64, sigma: f64, factor: f64) -> RenderedPose {
    let scene = build(&SceneParams::new(kind, seed));
    let rig = small_rig(factor).rig().expect("four cameras");
    let rays = RigRays::new(&rig, 2);
    let pose = scene.route.pose_at(sigma, false);
    let images = render_rig(&scene.world, &rays, &pose, &RenderOptions::default(), 1);
    RenderedPose {
        scene,
        rig,
        rays,
        pose,
        images,
    }
}

fn to_arr(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// Sphere tracing on the exact distances of every object, independent of
/// the ray-casting code: the distance to the first surface along the unit
/// ray, `None` if nothing lies within `tmax` (or it did not converge).
fn sphere_trace(world: &World, o: [f64; 3], d: [f64; 3], tmax: f64) -> Option<f64> {
    let mut t = 0.0;
    for _ in 0..20_000 {
        let p = [o[0] + d[0] * t, o[1] + d[1] * t, o[2] + d[2] * t];
        let dist = world.surface_distance(p);
        if dist < 1e-8 * t.max(1.0) {
            return Some(t);
        }
        t += dist;
        if t > tmax {
            return None;
        }
    }
    None
}

/// Random ground-truth rays `(x, y)` of the default grid.
fn random_rays(seed: u64, n: usize, grid: &EquirectGrid) -> Vec<(usize, usize)> {
    let mut rng = SplitMix64::new(seed);
    (0..n)
        .map(|_| {
            (
                rng.below(grid.width as u64) as usize,
                rng.below(grid.height as u64) as usize,
            )
        })
        .collect()
}

/// The world point of GT ray `(x, y)` with inverse depth `inv` (1/m).
fn gt_point(f: &RenderedPose, grid: &EquirectGrid, x: usize, y: usize, inv: f64) -> Vector3<f64> {
    f.pose
        .transform_point(&(grid.ray(x as f64, y as f64) / inv))
}

/// Camera `k`'s centre in the world (f64).
fn cam_centre(f: &RenderedPose, k: usize) -> Vector3<f64> {
    f.pose
        .transform_point(&f.rig.T_rig_cam(k).expect("camera").translation)
}

/// Whether camera `k` sees the world point `p` unoccluded.
fn visible(f: &RenderedPose, k: usize, p: &Vector3<f64>) -> bool {
    let o = cam_centre(f, k);
    let v = p - o;
    let dist = v.norm();
    let d = v / dist;
    let ray = Ray::new(
        Vec3::new(o.x as f32, o.y as f32, o.z as f32),
        Vec3::new(d.x as f32, d.y as f32, d.z as f32),
    );
    match f.scene.world.cast(&ray, f32::INFINITY) {
        Some(h) => (f64::from(h.t) - dist).abs() <= 1e-3 * dist,
        None => false,
    }
}

/// The sub-pixel position of world point `p` in camera `k`, inside the image.
fn project(f: &RenderedPose, k: usize, p: &Vector3<f64>) -> Option<Vector2<f64>> {
    let px = f.rig.project(k, &f.pose.inverse().transform_point(p))?;
    let cam = &f.rays.cameras[k];
    (px.x >= 0.0
        && px.y >= 0.0
        && px.x <= (cam.width - 1) as f64
        && px.y <= (cam.height - 1) as f64)
        .then_some(px)
}

/// The shaded world (`[0, 1]`) seen through the sub-pixel `(u, v)` of
/// camera `k`, the way the renderer casts one sub-sample.
fn shade_through(f: &RenderedPose, k: usize, u: f64, v: f64) -> Option<f32> {
    let cam = f.rig.camera(k)?;
    let d = cam.unproject(&Vector2::new(u, v))?;
    let d = f.rig.T_rig_cam(k)?.transform_vector(&d);
    let (r, t) = pose_f32(&f.pose);
    let origin = r * f.rays.cameras[k].origin + t;
    let dir = r * Vec3::new(d.x as f32, d.y as f32, d.z as f32);
    Some(f.scene.world.radiance(&Ray::new(origin, dir)))
}

/// `|direct − traced|` (8-bit levels) between the direct texture lookup
/// at the world point `p` and the shaded ray through its exact projection in
/// camera `k` (shifted by `shift` columns), the renderer's per-sub-sample
/// path: ~0 when projection, unprojection, casting and texturing agree.
fn point_check(f: &RenderedPose, k: usize, p: &Vector3<f64>, shift: f64) -> Option<f32> {
    let px = project(f, k, p)?;
    let traced = shade_through(f, k, px.x + shift, px.y)?;
    Some((traced - direct_lookup(f, k, p)?).abs() * 255.0)
}

/// The direct texture lookup (`[0, 1]`) at the surface point `p` seen
/// from camera `k`: the nearest surface by exact distance, no ray casting.
fn direct_lookup(f: &RenderedPose, k: usize, p: &Vector3<f64>) -> Option<f32> {
    let world = &f.scene.world;
    let (object, face, _) = world.surface_at(to_arr(p))?;
    let pf = Vec3::new(p.x as f32, p.y as f32, p.z as f32);
    let o = cam_centre(f, k);
    let view = (pf - Vec3::new(o.x as f32, o.y as f32, o.z as f32)).normalize();
    Some(world.shade_point(pf, object, face, view))
}

/// Outcome of the pixel check of one (point, camera) pair.
struct PixelCheck {
    /// `|rendered − direct|`, 8-bit levels.
    diff: f32,
    /// The anti-aliasing tolerance, 8-bit levels.
    tol: f32,
}

/// Compares camera `k`'s rendered pixel nearest to the projection of `p`
/// (shifted by `shift` columns) with the direct texture lookup at `p`.
fn pixel_check(f: &RenderedPose, k: usize, p: &Vector3<f64>, shift: f64) -> Option<PixelCheck> {
    let px = project(f, k, p)?;
    let (c, r) = ((px.x + shift).round(), px.y.round());
    let cam = &f.rays.cameras[k];
    if c < 1.0 || r < 1.0 || c > (cam.width - 2) as f64 || r > (cam.height - 2) as f64 {
        return None;
    }
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for j in 0..5 {
        for i in 0..5 {
            let s = shade_through(
                f,
                k,
                c + (i as f64 - 2.0) * 0.25,
                r + (j as f64 - 2.0) * 0.25,
            )?;
            lo = lo.min(s);
            hi = hi.max(s);
        }
    }
    let direct = direct_lookup(f, k, p)? * 255.0;
    let rendered = f32::from(f.images[k][r as usize * cam.width + c as usize]);
    Some(PixelCheck {
        diff: (rendered - direct).abs(),
        tol: (hi - lo) * 255.0 + 1.0,
    })
}

/// Tolerance of the exact-projection check (8-bit levels): f32 ray casting.
const POINT_TOL: f32 = 0.5;

fn median(v: &mut [f32]) -> f32 {
    v.sort_by(f32::total_cmp);
    v[v.len() / 2]
}

#[test]
fn ground_truth_is_exact_and_matches_the_rendered_pixels() {
    let grid = EquirectGrid::default();
    let mut report = Vec::new();
    let mut pooled = Vec::new();
    for (kind, sigma) in [
        (SceneKind::Urban, 17.0),
        (SceneKind::Indoor, 3.0),
        (SceneKind::Things, 0.7),
    ] {
        let f = frame(kind, 5, sigma, 0.5);
        let inv = omnidepth(&f.scene.world, &grid, &f.pose);
        let c = to_arr(&f.pose.translation);
        let (mut surface, mut sky, mut checks, mut shifted) = (0, 0, Vec::new(), Vec::new());
        let (mut points, mut points_shifted) = (Vec::new(), Vec::new());
        for (x, y) in random_rays(11, 150, &grid) {
            let v = f64::from(inv[y * grid.width + x]);
            let dir = f.pose.transform_vector(&grid.ray(x as f64, y as f64));
            let traced = sphere_trace(&f.scene.world, c, to_arr(&dir), 3000.0);
            if v == 0.0 {
                // Sky: nothing within 3 km.
                assert!(
                    traced.is_none(),
                    "{kind}: GT sky at ({x}, {y}) but a surface at {traced:?} m"
                );
                sky += 1;
                continue;
            }
            let rho = 1.0 / v;
            let p = gt_point(&f, &grid, x, y, v);
            // The point lies on a surface ...
            let d = f.scene.world.surface_distance(to_arr(&p));
            assert!(
                d <= 1e-4 * rho,
                "{kind}: ({x}, {y}) at {rho} m is {d} m off the surface"
            );
            // ... and it is the first surface along the ray.
            let t = traced
                .unwrap_or_else(|| panic!("{kind}: sphere tracing found no surface at ({x}, {y})"));
            assert!(
                (t - rho).abs() <= 1e-4 * rho,
                "{kind}: ({x}, {y}): GT {rho} m, first surface {t} m"
            );
            surface += 1;
            for k in 0..4 {
                if !visible(&f, k, &p) {
                    continue;
                }
                if let Some(pc) = pixel_check(&f, k, &p, 0.0) {
                    checks.push(pc);
                }
                if let Some(pc) = pixel_check(&f, k, &p, 4.0) {
                    shifted.push(pc);
                }
                if let (Some(a), Some(b)) =
                    (point_check(&f, k, &p, 0.0), point_check(&f, k, &p, 3.0))
                {
                    points.push(a);
                    points_shifted.push(b);
                }
            }
        }
        let pass = |v: &[PixelCheck]| {
            v.iter().filter(|c| c.diff <= c.tol).count() as f64 / v.len().max(1) as f64
        };
        let mut tols: Vec<f32> = checks.iter().map(|c| c.tol).collect();
        let med_tol = median(&mut tols);
        let (ok, ok_shifted) = (pass(&checks), pass(&shifted));
        let exact = |v: &[f32]| {
            v.iter().filter(|d| **d <= POINT_TOL).count() as f64 / v.len().max(1) as f64
        };
        let (pt, pt_shifted) = (exact(&points), exact(&points_shifted));
        report.push(format!(
            "{kind}: {surface} surface + {sky} sky rays; exact projection: {} checks, {:.1} % within {POINT_TOL} level (3 px off: {:.1} %); rendered pixels: {} checks, {:.1} % within the AA tolerance (median {med_tol:.1} levels; 4 px off: {:.1} %)",
            points.len(),
            pt * 100.0,
            pt_shifted * 100.0,
            checks.len(),
            ok * 100.0,
            ok_shifted * 100.0
        ));
        let all = report.join("\n");
        assert!(surface >= 50, "{all}");
        assert!(checks.len() >= 60 && points.len() >= 60, "{all}");
        // Texture discontinuities (window frames, joints) may fall between
        // the f32 and f64 positions of a point: allow 3 % there.
        assert!(pt >= 0.97 && ok >= 0.97, "{all}");
        assert!(med_tol <= 30.0, "{all}");
        pooled.push((pt, pt_shifted, ok, ok_shifted));
    }
    // The checks are not vacuous: over the scenes (indoor is weakly textured
    // by design) they fail for pixels a few columns off.
    let n = pooled.len() as f64;
    let mean = |f: fn(&(f64, f64, f64, f64)) -> f64| pooled.iter().map(f).sum::<f64>() / n;
    let all = report.join("\n");
    assert!(mean(|p| p.0 - p.1) >= 0.3, "{all}");
    assert!(mean(|p| p.2 - p.3) >= 0.15, "{all}");
    println!("{}", report.join("\n"));
}

#[test]
fn true_depth_is_far_more_photo_consistent_than_a_wrong_one() {
    let grid = EquirectGrid::default();
    let bilinear = |f: &RenderedPose, k: usize, px: &Vector2<f64>| -> Option<f32> {
        let cam = &f.rays.cameras[k];
        let (x0, y0) = (px.x.floor() as usize, px.y.floor() as usize);
        if x0 + 1 >= cam.width || y0 + 1 >= cam.height {
            return None;
        }
        let (tx, ty) = ((px.x - x0 as f64) as f32, (px.y - y0 as f64) as f32);
        let at = |x: usize, y: usize| {
            (cam.valid[y * cam.width + x] != 0).then(|| f32::from(f.images[k][y * cam.width + x]))
        };
        let (a, b, c, d) = (
            at(x0, y0)?,
            at(x0 + 1, y0)?,
            at(x0, y0 + 1)?,
            at(x0 + 1, y0 + 1)?,
        );
        Some((a * (1.0 - tx) + b * tx) * (1.0 - ty) + (c * (1.0 - tx) + d * tx) * ty)
    };
    let mut lines = Vec::new();
    for (kind, sigma) in [(SceneKind::Things, 0.3), (SceneKind::Urban, 40.0)] {
        let f = frame(kind, 9, sigma, 0.5);
        let inv = omnidepth(&f.scene.world, &grid, &f.pose);
        let (mut gt, mut wrong) = (Vec::new(), Vec::new());
        for (x, y) in random_rays(23, 1500, &grid) {
            let v = f64::from(inv[y * grid.width + x]);
            if !(v > 1.0 / 25.0) {
                continue; // far or sky: depth barely moves the projections
            }
            let p = gt_point(&f, &grid, x, y, v);
            for i in 0..4 {
                let j = (i + 1) % 4; // neighbouring cameras overlap
                if !(visible(&f, i, &p) && visible(&f, j, &p)) {
                    continue;
                }
                let pair = |q: &Vector3<f64>| -> Option<f32> {
                    let a = bilinear(&f, i, &project(&f, i, q)?)?;
                    let b = bilinear(&f, j, &project(&f, j, q)?)?;
                    Some((a - b).abs())
                };
                let Some(d_gt) = pair(&p) else { continue };
                for factor in [0.6, 1.6] {
                    if let Some(d) = pair(&gt_point(&f, &grid, x, y, v * factor)) {
                        gt.push(d_gt);
                        wrong.push(d);
                    }
                }
            }
        }
        let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len().max(1) as f32;
        let (m_gt, m_wrong) = (mean(&gt), mean(&wrong));
        lines.push(format!(
            "{kind}: {} pairs, mean |I_i − I_j| at GT depth {m_gt:.2}, at 0.6×/1.6× inverse depth {m_wrong:.2} levels",
            gt.len()
        ));
        assert!(gt.len() >= 100, "{}", lines.join("\n"));
        assert!(m_gt <= 6.0, "{}", lines.join("\n"));
        assert!(m_wrong >= 3.0 * m_gt, "{}", lines.join("\n"));
    }
    println!("{}", lines.join("\n"));
}

/// A small sequence (quarter-size rig, 2 frames, camera effects on).
fn spec(seed: u64) -> SequenceSpec {
    let mut s = SequenceSpec::new(SceneParams::new(SceneKind::Urban, seed), 2);
    s.step = Some(2.0);
    s
}

/// An emptied scratch folder `name` under cargo's `target/tmp` (so runs leave
/// nothing behind in the system temp folder).
fn temp_dir(name: &str) -> PathBuf {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("omnislam-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// The sequence of seed 3, generated once for the tests that read it.
fn generated() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = temp_dir("sim-a");
        generate(&spec(3), &small_rig(0.25), &dir, &|_| {}).expect("generate");
        dir
    })
}

/// Every file under `dir`, relative, sorted.
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_owned()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("read_dir") {
            let p = e.expect("entry").path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).expect("prefix").to_owned());
            }
        }
    }
    out.sort();
    out
}

#[test]
fn same_seed_gives_byte_identical_files() {
    let a = generated();
    let b = temp_dir("sim-b");
    generate(&spec(3), &small_rig(0.25), &b, &|_| {}).expect("generate");
    let (fa, fb) = (files(a), files(&b));
    assert_eq!(fa, fb);
    assert!(fa.len() >= 4 * 2 + 4 + 2 + 3, "{fa:?}");
    for f in &fa {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(
            x == y,
            "{} differs between two runs of the same seed",
            f.display()
        );
    }
    // Another seed changes the frames.
    let c = temp_dir("sim-c");
    let mut other = spec(4);
    other.frames = 1;
    generate(&other, &small_rig(0.25), &c, &|_| {}).expect("generate");
    let img = Path::new("cam1/00001.png");
    assert_ne!(
        std::fs::read(a.join(img)).unwrap(),
        std::fs::read(c.join(img)).unwrap()
    );
    let _ = std::fs::remove_dir_all(&b);
    let _ = std::fs::remove_dir_all(&c);
}

#[test]
fn output_loads_through_the_readers_of_the_real_samples() {
    let dir = generated();
    let rig = small_rig(0.25);
    let ds = Dataset::open(dir).expect("open");
    assert_eq!(ds.frames, vec![1, 2]);
    // The config reads back as the rig used, through the generic reader too.
    let text = std::fs::read_to_string(dir.join("config.yaml")).unwrap();
    assert!(text.contains("omnimvs_sweep_min_depth"));
    let back = calib::read_rig_file(&dir.join("config.yaml")).expect("read_rig_file");
    for (a, b) in back.cameras.iter().zip(&rig.cameras) {
        assert_eq!(a.model, b.model);
        assert!((a.T_rig_cam.translation - b.T_rig_cam.translation).norm() < 1e-12);
    }
    assert_eq!(back.min_depth, rig.min_depth);
    assert!(Path::new(&dir.join("cam4/00002.png")).is_file());
    for i in 0..ds.len() {
        let set = ds.load_frame_set(i).expect("frames");
        assert_eq!(set.len(), 4);
        for (k, img) in set.iter().enumerate() {
            assert_eq!((img.width, img.height), (200, 192));
            let mask = ds.load_mask(k).expect("mask").expect("a mask per camera");
            let (mut inside, mut lit) = (0, 0);
            for (m, v) in mask.data.iter().zip(&img.data) {
                if *m != 0 {
                    assert_eq!(*v, 0, "masked pixels are black");
                } else {
                    inside += 1;
                    lit += usize::from(*v > 0);
                }
            }
            assert!(
                inside > 20_000 && lit * 100 >= inside * 99,
                "{inside} {lit}"
            );
        }
        let gt = ds
            .load_gt_inverse_depth(i)
            .expect("gt")
            .expect("gt present");
        assert_eq!((gt.width, gt.height), (640, 160));
        assert!(gt.data.iter().all(|v| v.is_finite() && *v >= 0.0));
        assert!(gt.data.iter().filter(|v| **v > 0.0).count() > 640 * 80);
    }
    assert!(dir.join(GT_DEPTH_DIR).join("00002.tiff").is_file());
    let traj = ds.load_gt_trajectory().expect("tum").expect("present");
    let scene = build(&spec(3).scene);
    let poses = sequence_poses(&scene, &spec(3));
    assert_eq!(traj.len(), 2);
    for (a, (t, b)) in traj.iter().zip(&poses) {
        assert!((a.t - t).abs() < 1e-9);
        assert!((a.T_world_rig.translation - b.translation).norm() < 1e-6);
        let r = a.T_world_rig.rotation.inverse() * b.rotation;
        assert!(r.log().norm() < 1e-6);
    }
    let json = ds.scene_json().expect("json").expect("present");
    assert_eq!(json["seed"], 3);
    assert_eq!(json["scene"], "urban");
    let ply = std::fs::read(dir.join("scene_gt.ply")).unwrap();
    assert!(ply.starts_with(b"ply\nformat binary_little_endian 1.0\n"));
    // The real samples open through the same calls.
    for name in ["sunny_single", "itbt_sample"] {
        let Some(real) = omnislam_sim::samples::sample(name) else {
            continue;
        };
        let rds = Dataset::open(&real).expect("real sample opens");
        let set = rds.load_frame_set(0).expect("real frames");
        assert_eq!(set.len(), 4);
        let size = rds.config.cameras[0].model.image_size();
        assert_eq!(
            (set[0].width, set[0].height),
            (size.width as usize, size.height as usize)
        );
    }
}

#[test]
fn the_cli_checks_its_arguments_and_writes_a_sequence() {
    let exe = env!("CARGO_BIN_EXE_omnislam");
    let dir = temp_dir("sim-cli");
    std::fs::create_dir_all(&dir).unwrap();
    let rig = dir.join("small.yaml");
    calib::omnimvs::write_config(&small_rig(0.125), &rig).unwrap();
    let out = dir.join("out");
    let run = |args: &[&str]| {
        let o = std::process::Command::new(exe)
            .arg("sim")
            .args(args)
            .output()
            .expect("run omnislam");
        (
            o.status.success(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let o = out.to_str().unwrap();
    let r = rig.to_str().unwrap();
    for (args, expect) in [
        (
            vec!["--scene", "moon", "--frames", "1", "--out", o],
            "unknown scene",
        ),
        (
            vec!["--scene", "urban", "--frames", "0", "--out", o],
            "--frames must be",
        ),
        (
            vec!["--scene", "urban", "--frames", "1", "--out", o, "--step=-1"],
            "--step must",
        ),
        (
            vec![
                "--scene",
                "urban",
                "--frames",
                "1",
                "--out",
                o,
                "--supersample",
                "0",
            ],
            "--supersample",
        ),
        (
            vec![
                "--scene",
                "urban",
                "--frames",
                "1",
                "--out",
                o,
                "--config",
                "/nonexistent/rig.yaml",
            ],
            "/nonexistent/rig.yaml",
        ),
        (
            vec![
                "--scene",
                "urban",
                "--frames",
                "1",
                "--out",
                rig.to_str().unwrap(),
            ],
            "not a folder",
        ),
        (
            vec![
                "--scene",
                "urban",
                "--frames",
                "1",
                "--out",
                dir.to_str().unwrap(),
            ],
            "not empty",
        ),
    ] {
        let (ok, err) = run(&args);
        assert!(!ok && err.contains(expect), "{args:?}: {err}");
    }
    let (ok, err) = run(&[
        "--scene", "things", "--frames", "1", "--out", o, "--config", r, "--no-ply", "--seed", "2",
    ]);
    assert!(ok, "{err}");
    let ds = Dataset::open(&out).expect("open");
    assert_eq!(ds.len(), 1);
    assert_eq!(ds.load_image(0, 0).unwrap().width, 100);
    assert!(!out.join("scene_gt.ply").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

//! Times every GPU sweep stage at the full default size (640×160×192 from
//! four 800×768 OCam cameras of the built-in rig's lens), without the rest
//! of the application: a quick loop for kernel work. Not a substitute for
//! `omnislam bench depth` (which renders real images and checks accuracy).
//!
//! `cargo run --release -p omnislam-vulkan --example sweep_stages -- [repeat]
//! [--save FILE | --compare FILE]`: the lookup tables are computed on the GPU
//! once and cached in `$TMPDIR/omnislam-sweep-stages-luts/`; the images are
//! deterministic pseudo-random textures; `--save` writes the index map,
//! `--compare` prints the mean and max |Δ| against a saved one. Set
//! `OMNISLAM_VK_PROFILE=1` for per-kernel times.

use omnislam_core::camera::{builtin_T_rig_cam, builtin_lens, Camera, Rig};
use omnislam_core::sweep::{SweepGeometry, SweepParams};
use omnislam_vulkan::{Context, GpuSweep};
use std::path::PathBuf;
use std::time::Instant;

/// The built-in rig (`omnislam_core::camera::builtin_lens` and
/// `builtin_T_rig_cam`, as `omnislam_sim::calib::default_rig`).
fn rig() -> Rig<4> {
    let lens = builtin_lens().expect("lens");
    Rig::from_cameras(
        builtin_T_rig_cam()
            .into_iter()
            .map(|pose| (Camera::Ocam(lens.clone()), pose)),
    )
    .expect("rig")
}

/// A smooth-plus-noise texture, deterministic per camera.
fn image(k: usize, w: usize, h: usize) -> Vec<u8> {
    let mut s = 0x9e37_79b9_u32.wrapping_mul(k as u32 + 1);
    (0..w * h)
        .map(|i| {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            let (x, y) = ((i % w) as f32, (i / w) as f32);
            let v = 128.0 + 60.0 * (x * 0.05).sin() * (y * 0.037).cos() + (s % 40) as f32;
            v.clamp(0.0, 255.0) as u8
        })
        .collect()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let repeat: usize = args
        .first()
        .and_then(|a| a.parse().ok())
        .unwrap_or(2)
        .max(1);
    let opt = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .map(PathBuf::from)
    };
    let rig = rig();
    let geometry = SweepGeometry::full(1.0);
    let dims = geometry.dims();
    let sizes = [(800, 768); 4];
    let ctx = Context::new(None).expect("Vulkan");
    let mut gpu = GpuSweep::new(&ctx, dims, &sizes, SweepParams::default()).expect("sweep");
    let dir = std::env::temp_dir().join("omnislam-sweep-stages-luts");
    let t0 = Instant::now();
    let cached: Option<Vec<Vec<f32>>> = (0..4)
        .map(|k| {
            let b = std::fs::read(dir.join(format!("{k}.bin"))).ok()?;
            (b.len() == 8 * dims.len()).then(|| {
                b.chunks_exact(4)
                    .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                    .collect()
            })
        })
        .collect();
    match cached {
        Some(luts) => {
            let refs: Vec<&[f32]> = luts.iter().map(Vec::as_slice).collect();
            gpu.upload_luts(&refs).expect("upload");
        }
        None => {
            gpu.compute_luts(&rig, &geometry.grid, &geometry.hypotheses)
                .expect("luts");
            std::fs::create_dir_all(&dir).expect("cache dir");
            for k in 0..4 {
                let l = gpu.read_lut(k).expect("read lut");
                let b: Vec<u8> = l.iter().flat_map(|v| v.to_le_bytes()).collect();
                std::fs::write(dir.join(format!("{k}.bin")), b).expect("cache");
            }
        }
    }
    eprintln!("lookup tables: {:.1} s", t0.elapsed().as_secs_f64());
    let masks: Vec<Vec<u8>> = (0..4).map(|_| vec![255u8; 800 * 768]).collect();
    let mrefs: Vec<&[u8]> = masks.iter().map(Vec::as_slice).collect();
    gpu.upload_masks(&mrefs).expect("masks");
    let imgs: Vec<Vec<u8>> = (0..4).map(|k| image(k, 800, 768)).collect();
    let irefs: Vec<&[u8]> = imgs.iter().map(Vec::as_slice).collect();
    let only = opt("--only").map(|p| p.display().to_string());
    let on = |s: &str| only.as_deref().is_none_or(|o| o.split(',').any(|x| x == s));
    let mut last = Vec::new();
    println!("frame  normalise  warp+cost  filter  sgm+regress   total");
    for i in 0..=repeat {
        let t0 = Instant::now();
        let mut t = [0f64; 4];
        let mut lap = |k: usize, t0: &mut Instant| {
            t[k] = t0.elapsed().as_secs_f64();
            *t0 = Instant::now();
        };
        let mut tl = Instant::now();
        if on("norm") || on("warp") {
            gpu.normalize(&irefs).expect("normalise");
        }
        lap(0, &mut tl);
        if on("warp") {
            gpu.pointwise_cost().expect("warp");
        }
        lap(1, &mut tl);
        if on("filter") {
            gpu.filter_cost().expect("filter");
        }
        lap(2, &mut tl);
        if on("sgm") {
            last = gpu.aggregate_and_regress().expect("sgm").0;
        }
        lap(3, &mut tl);
        println!(
            "{}{:>4}  {:>9.3}  {:>9.3}  {:>6.3}  {:>11.3}  {:>6.3}",
            if i == 0 { "w" } else { " " },
            i,
            t[0],
            t[1],
            t[2],
            t[3],
            t0.elapsed().as_secs_f64()
        );
    }
    if let Some(p) = opt("--save") {
        let b: Vec<u8> = last.iter().flat_map(|v| v.to_le_bytes()).collect();
        std::fs::write(p, b).expect("save");
    }
    if let Some(p) = opt("--compare") {
        let b = std::fs::read(p).expect("compare file");
        let want: Vec<f32> = b
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        assert_eq!(want.len(), last.len());
        let (mut sum, mut max) = (0f64, 0f32);
        for (a, b) in last.iter().zip(&want) {
            let d = (a - b).abs();
            sum += f64::from(d);
            max = max.max(d);
        }
        println!(
            "index vs saved: mean |Δ| {:.5}, max {:.4}",
            sum / last.len() as f64,
            max
        );
    }
}

//! GPU–CPU parity of every sweep stage on lavapipe (or whatever Vulkan
//! device `OMNISLAM_VULKAN_DEVICE` selects): each Vulkan kernel against its
//! `core::sweep` twin on the same input.
//!
//! Without a Vulkan driver the tests say loudly that they were skipped
//! (`samples::skip`, counted by `scripts/test.sh`); under `CI=true` a
//! missing driver is a failure.
//!
//! Sizes are reduced (the kernels' arithmetic does not depend on the size):
//! a 96×24×24 sweep of a small 220° Kannala–Brandt rig for the stages, the
//! built-in 800×768 OCam rig for the GPU lookup kernel.

use omnislam_core::sweep::{CostParams, SweepGeometry, SweepParams};
use omnislam_sim::calib::default_rig;
use omnislam_sim::dataset::GreyImage;
use omnislam_sim::depth::cpu::{self, CpuSweep};
use omnislam_sim::depth::gpu::VulkanSweep;
use omnislam_sim::depth::synthetic::{test_rig, SyntheticWorld};
use omnislam_sim::depth::{frame_of, DepthError};
use omnislam_sim::samples::skip;
use omnislam_tests::vulkan;
use omnislam_vulkan::{GpuSweep, VkError};

fn gpu_sweep(rig_images: &[GreyImage], geometry: SweepGeometry) -> Option<VulkanSweep> {
    vulkan()?;
    let rig = test_rig(rig_images[0].width as u32, rig_images[0].height as u32, 0.6);
    match VulkanSweep::new(&rig, geometry, SweepParams::default(), None) {
        Ok(v) => Some(v),
        Err(DepthError::Vulkan(VkError::NoVulkan(m))) => {
            skip(&m);
            None
        }
        Err(e) => panic!("VulkanSweep::new: {e}"),
    }
}

fn render(w: u32, h: u32) -> Vec<GreyImage> {
    let rig = test_rig(w, h, 0.6);
    let world = SyntheticWorld::demo(3);
    world.render_images(&rig)
}

fn max_abs(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            if x.is_nan() || y.is_nan() {
                assert!(x.is_nan() && y.is_nan(), "NaN pattern differs: {x} vs {y}");
                0.0
            } else {
                (x - y).abs()
            }
        })
        .fold(0.0, f32::max)
}

#[test]
fn lookup_kernel_matches_cpu_tables_on_the_ocam_rig() {
    let Some(ctx) = vulkan() else { return };
    let config = default_rig();
    let rig = config.rig().unwrap();
    let geometry = SweepGeometry::new(128, 24, 12, config.min_depth);
    let dims = geometry.dims();
    let sizes: Vec<(usize, usize)> = rig
        .cameras()
        .iter()
        .map(|c| {
            use omnislam_core::camera::CameraModel;
            let s = c.image_size();
            (s.width as usize, s.height as usize)
        })
        .collect();
    let mut gpu = GpuSweep::new(&ctx, dims, &sizes, SweepParams::default()).unwrap();
    gpu.compute_luts(&rig, &geometry.grid, &geometry.hypotheses)
        .unwrap();
    let cpu_luts = omnislam_sim::depth::tables::lookup_tables(&rig, &geometry).unwrap();
    for (k, want) in cpu_luts.iter().enumerate() {
        let got = gpu.read_lut(k).unwrap();
        assert_eq!(got.len(), want.len());
        let (mut worst, mut both, mut differ) = (0f32, 0usize, 0usize);
        for (g, w) in got.chunks(2).zip(want.chunks(2)) {
            match (g[0].is_nan(), w[0].is_nan()) {
                (false, false) => {
                    both += 1;
                    worst = worst.max((g[0] - w[0]).abs().max((g[1] - w[1]).abs()));
                }
                (true, true) => {}
                _ => differ += 1,
            }
        }
        assert!(both > dims.len() / 4, "camera {k} sees {both} entries");
        assert!(worst <= 1e-3, "camera {k}: lookup differs by {worst} px");
        // Validity may differ only for entries on the edge of the field of
        // view or the image (float vs double rounding).
        assert!(
            differ * 10_000 <= both,
            "camera {k}: {differ} entries valid on one side only"
        );
        eprintln!("camera {k}: {both} entries, max |Δ| {worst:.2e} px, {differ} edge cases");
    }
}

/// Runs every stage of `gpu` and `cpu` on `images` and checks them against
/// each other; the GPU gets the CPU's lookup tables for the stage checks,
/// then computes its own (OCam) for the whole-frame check.
fn check_stages(
    rig: &omnislam_core::camera::Rig<4>,
    images: &[GreyImage],
    geometry: SweepGeometry,
    gpu: &mut VulkanSweep,
    params: SweepParams,
) {
    let dims = geometry.dims();
    gpu.set_params(params).unwrap();
    let cpu = CpuSweep::new(rig, geometry, params).unwrap();
    let frame = frame_of(images).unwrap();
    let g = gpu.gpu();
    let luts: Vec<&[f32]> = cpu.luts().iter().map(Vec::as_slice).collect();
    g.upload_luts(&luts).unwrap();

    // Normalisation.
    let norm = cpu::normalize_frame(cpu.masks(), &frame, &params.normalize).unwrap();
    let packed: Vec<&[u8]> = images.iter().map(|i| i.data.as_slice()).collect();
    g.normalize(&packed).unwrap();
    for (k, want) in norm.iter().enumerate() {
        let got = g.read_normalized(k).unwrap();
        let d = max_abs(&got, want);
        assert!(d <= 1e-3, "normalise camera {k}: {d}");
    }

    // Warp and pointwise cost: one fused kernel on the GPU, against the CPU
    // composition warp → pointwise cost (a window filter of radius 0).
    let warped = cpu.warp_all(&norm).unwrap();
    let raw = cpu::cost_volume(
        &warped,
        &dims,
        &CostParams {
            radius: 0,
            ..params.cost
        },
    )
    .unwrap();
    g.pointwise_cost().unwrap();
    let d = max_abs(&g.read_cost().unwrap(), &raw);
    assert!(d <= 1e-3, "warp + pointwise cost: {d}");
    let seen = raw
        .iter()
        .filter(|&&c| c != params.cost.invalid_cost)
        .count();
    assert!(
        seen > dims.len() / 4,
        "only {seen} entries seen by two cameras"
    );
    drop(raw);

    // Window filter.
    let cost = cpu::cost_volume(&warped, &dims, &params.cost).unwrap();
    g.filter_cost().unwrap();
    let d = max_abs(&g.read_cost().unwrap(), &cost);
    assert!(d <= 1e-3, "cost: {d}");

    // Confidence scaling, on the same (CPU) filtered cost: the same f32
    // operations in the same order, so equal to rounding.
    let mut scaled = cost.clone();
    cpu::scale_confidence(&mut scaled, &dims, &params.confidence).unwrap();
    g.upload_cost(&cost).unwrap();
    g.scale_confidence().unwrap();
    let got = g.read_cost().unwrap();
    let d = max_abs(&got, &scaled);
    eprintln!("confidence scaling: max |Δ| {d:e}");
    assert!(d <= 1e-6, "confidence scaling: {d}");
    let changed = scaled.iter().zip(&cost).filter(|(a, b)| a != b).count();
    if params.confidence.enabled {
        assert!(
            changed * 10 > cost.len(),
            "only {changed} of {} costs scaled",
            cost.len()
        );
    } else {
        assert_eq!(changed, 0, "scaling disabled, yet costs changed");
    }
    drop(got);
    let cost = scaled;

    // Edge-aware SGM's guide image (GPU from its own tables and taps, CPU
    // from its warped volumes), on the same cost; SGM then runs on the
    // CPU's guide. Arg-min near-ties of the two costs (within the cost's
    // 1e-3 tolerance) may pick another hypothesis at a few rays.
    let guide = if params.sgm.edge_alpha > 0.0 {
        g.upload_cost(&cost).unwrap();
        g.compute_guide().unwrap();
        let got = g.read_guide().unwrap();
        let want = cpu::edge_guide(&cost, &warped, &dims).unwrap();
        let close = got
            .iter()
            .zip(&want)
            .filter(|(a, b)| (*a - *b).abs() <= 1e-3)
            .count();
        assert!(
            close * 100 >= 99 * want.len(),
            "guide: only {close} of {} rays agree",
            want.len()
        );
        g.upload_guide(&want).unwrap();
        Some(want)
    } else {
        None
    };
    drop(warped);

    // SGM on the same cost.
    g.upload_cost(&cost).unwrap();
    g.aggregate().unwrap();
    let agg = cpu::aggregate_guided(&cost, guide.as_deref(), &dims, &params.sgm).unwrap();
    drop(cost);
    let got = g.read_aggregated().unwrap();
    let scale = agg.iter().fold(0f32, |m, v| m.max(v.abs()));
    let d = max_abs(&got, &agg);
    assert!(d <= 1e-5 * scale.max(1.0), "sgm: {d} (scale {scale})");
    drop(got);

    // Regression on the same aggregated cost.
    g.upload_aggregated(&agg).unwrap();
    let (index, conf) = g.regress().unwrap();
    let map = cpu::regress(&agg, &dims, &params.regression).unwrap();
    drop(agg);
    let d = max_abs(&index, &map.index);
    assert!(d <= 1e-3, "regression index: {d}");
    let d = max_abs(&conf, &map.confidence);
    assert!(d <= 1e-3, "regression confidence: {d}");

    // SGM with the regression fused into its last path (what a frame runs),
    // on the same cost (still in the GPU's cost buffer).
    let (findex, fconf) = g.aggregate_and_regress().unwrap();
    let d = max_abs(&findex, &map.index);
    assert!(d <= 1e-3, "fused SGM + regression index: {d}");
    let d = max_abs(&fconf, &map.confidence);
    assert!(d <= 1e-3, "fused SGM + regression confidence: {d}");

    // The whole frame, with the GPU's own tables where it has a kernel.
    if rig
        .cameras()
        .iter()
        .all(|c| matches!(c, omnislam_core::camera::Camera::Ocam(_)))
    {
        gpu.gpu()
            .compute_luts(rig, &geometry.grid, &geometry.hypotheses)
            .unwrap();
    }
    let (gmap, _) = gpu.estimate(&frame).unwrap();
    let (cmap, _) = cpu.estimate(&frame).unwrap();
    let mean: f64 = gmap
        .index
        .iter()
        .zip(&cmap.index)
        .map(|(a, b)| f64::from((a - b).abs()))
        .sum::<f64>()
        / cmap.index.len() as f64;
    eprintln!("final index maps: mean |Δ| {mean:.4}");
    assert!(mean <= 0.05, "final index maps differ by {mean} on average");
}

#[test]
fn every_stage_matches_its_cpu_twin() {
    let images = render(192, 180);
    let geometry = SweepGeometry::new(96, 24, 24, 0.5);
    let Some(mut gpu) = gpu_sweep(&images, geometry) else {
        return;
    };
    assert_eq!(gpu.gpu().lut_chunks(), 1, "one lookup chunk here");
    check_stages(
        &test_rig(192, 180, 0.6),
        &images,
        geometry,
        &mut gpu,
        SweepParams::default(),
    );
}

/// A hypothesis count that is not a multiple of 4: the GPU pads each ray's
/// hypotheses (+inf cost) and every stage must still match.
#[test]
fn every_stage_matches_with_padded_hypotheses() {
    let images = render(192, 180);
    let geometry = SweepGeometry::new(96, 24, 10, 0.5);
    let Some(mut gpu) = gpu_sweep(&images, geometry) else {
        return;
    };
    check_stages(
        &test_rig(192, 180, 0.6),
        &images,
        geometry,
        &mut gpu,
        SweepParams::default(),
    );
}

/// The non-default algorithm options ported from the CPU reference: the
/// `[1, 2, 1]` prefilter of the normalised images (an odd number of passes;
/// the default is 2), edge-aware SGM and the windowed soft-argmin; then the
/// same without the confidence scaling, and with it but without its boost.
#[test]
fn every_stage_matches_with_prefilter_edge_sgm_and_regression_window() {
    let images = render(192, 180);
    let geometry = SweepGeometry::new(96, 24, 24, 0.5);
    let Some(mut gpu) = gpu_sweep(&images, geometry) else {
        return;
    };
    let mut params = SweepParams::default();
    // Odd: the GPU's blur passes end in its temporary and copy back.
    params.normalize.prefilter = 3;
    params.regression.window = 3;
    params.sgm.edge_alpha = 1.5;
    // As is, then with the confidence scaling switched off, or without its boost.
    let confidences = [
        params.confidence,
        params.confidence.disabled(),
        omnislam_core::sweep::ConfidenceParams {
            peak_boost: 0.0,
            ..Default::default()
        },
    ];
    let rig = test_rig(192, 180, 0.6);
    for confidence in confidences {
        params.confidence = confidence;
        check_stages(&rig, &images, geometry, &mut gpu, params);
    }
}

/// The same at the full default size on the built-in OCam rig (several
/// lookup-table chunks on lavapipe). Minutes on 2 cores: run with `--ignored`.
#[test]
#[ignore]
fn every_stage_matches_at_full_size() {
    let Some(_) = vulkan() else { return };
    let config = default_rig();
    let rig = config.rig().unwrap();
    let world = SyntheticWorld::demo(3);
    let images: Vec<GreyImage> = world.render_images(&rig);
    let geometry = SweepGeometry::full(config.min_depth);
    let mut gpu = VulkanSweep::new(&rig, geometry, SweepParams::default(), None).unwrap();
    check_stages(&rig, &images, geometry, &mut gpu, SweepParams::default());
}

/// SGM alone on long horizontal lines (640 columns + warm-up, 192
/// hypotheses: more loop iterations per line than lavapipe runs in one
/// invocation, so the kernel must split lines over dispatches), path by path.
#[test]
fn sgm_on_long_lines_matches_cpu_path_by_path() {
    let Some(ctx) = vulkan() else { return };
    let dims = omnislam_core::sweep::VolumeDims::new(640, 4, 192);
    let params = SweepParams::default();
    let mut g = GpuSweep::new(&ctx, dims, &[(8, 8); 4], params).unwrap();
    let cost: Vec<f32> = (0..dims.len())
        .map(|i| (i.wrapping_mul(2_654_435_761) % 1000) as f32 / 1000.0)
        .collect();
    g.upload_cost(&cost).unwrap();
    for path in omnislam_core::sweep::SGM_PATHS {
        g.aggregate_paths(&[path]).unwrap();
        let got = g.read_aggregated().unwrap();
        let mut want = vec![0f32; dims.len()];
        let mut scratch = vec![0f32; dims.count * omnislam_core::sweep::sgm::SGM_LINE_BATCH];
        omnislam_core::sweep::sgm::aggregate_path(
            &cost,
            &dims,
            &params.sgm,
            path,
            0..path.lines(&dims),
            &mut scratch,
            &mut want,
        )
        .unwrap();
        let d = max_abs(&got, &want);
        assert!(d <= 1e-4, "{path:?}: {d}");
    }
}

#[test]
fn gpu_rejects_bad_input() {
    let images = render(64, 60);
    let geometry = SweepGeometry::new(32, 8, 8, 0.5);
    let Some(mut gpu) = gpu_sweep(&images, geometry) else {
        return;
    };
    // Wrong size.
    let small = GreyImage {
        width: 60,
        height: 60,
        data: vec![0; 3600],
    };
    let mut bad = images.clone();
    bad[2] = small;
    let err = gpu.estimate(&frame_of(&bad).unwrap()).unwrap_err();
    assert!(err.to_string().contains("camera 2"), "{err}");
    // Wrong count at the GPU API.
    let three: Vec<&[u8]> = images[..3].iter().map(|i| i.data.as_slice()).collect();
    assert!(gpu.gpu().normalize(&three).is_err());
    // NaN in the aggregated cost.
    let dims = geometry.dims();
    let mut agg = vec![1f32; dims.len()];
    agg[5] = f32::NAN;
    gpu.gpu().upload_aggregated(&agg).unwrap();
    assert!(gpu.gpu().regress().is_err());
    assert!(gpu.gpu().upload_cost(&agg[1..]).is_err());
    // An option without a kernel is refused, not computed differently.
    let mut census = SweepParams::default();
    census.cost.census_radius = 1;
    let err = gpu.gpu().set_params(census).unwrap_err();
    assert!(err.to_string().contains("census"), "{err}");
}

/// With invalid masks (a third of each camera's image, as a rig body
/// would be), both backends use the same masked tables and masks: their
/// index maps agree as without masks, and the masks change the maps.
#[test]
fn invalid_masks_give_the_same_maps_on_both_backends() {
    let images = render(192, 180);
    let geometry = SweepGeometry::new(96, 24, 24, 0.5);
    let Some(_) = vulkan() else { return };
    let rig = test_rig(192, 180, 0.6);
    let invalid: Vec<Option<GreyImage>> = images
        .iter()
        .map(|img| {
            Some(GreyImage {
                width: img.width,
                height: img.height,
                data: (0..img.width * img.height)
                    .map(|i| u8::from(i % img.width < img.width / 3) * 255)
                    .collect(),
            })
        })
        .collect();
    let params = SweepParams::default();
    let mut gpu = match VulkanSweep::with_invalid_masks(&rig, geometry, params, None, &invalid) {
        Ok(v) => v,
        Err(DepthError::Vulkan(VkError::NoVulkan(m))) => {
            skip(&m);
            return;
        }
        Err(e) => panic!("VulkanSweep::with_invalid_masks: {e}"),
    };
    let cpu = CpuSweep::with_invalid_masks(&rig, geometry, params, &invalid).unwrap();
    let plain = CpuSweep::new(&rig, geometry, params).unwrap();
    let frame = frame_of(&images).unwrap();
    let (gmap, _) = gpu.estimate(&frame).unwrap();
    let (cmap, _) = cpu.estimate(&frame).unwrap();
    let (pmap, _) = plain.estimate(&frame).unwrap();
    let mean = |a: &[f32], b: &[f32]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| f64::from((x - y).abs()))
            .sum::<f64>()
            / a.len() as f64
    };
    let parity = mean(&gmap.index, &cmap.index);
    let effect = mean(&cmap.index, &pmap.index);
    eprintln!("masked: GPU–CPU mean |Δ| {parity:.4}, masked vs unmasked {effect:.3}");
    assert!(parity <= 0.05, "masked maps differ by {parity} on average");
    assert!(effect > 0.05, "the masks changed nothing ({effect})");
    // The masked pixels left the normalisation masks too.
    for (k, (w, _, m)) in cpu.masks().iter().enumerate() {
        assert!(
            m.iter().enumerate().all(|(i, &v)| i % w >= w / 3 || v == 0),
            "camera {k}"
        );
    }
}

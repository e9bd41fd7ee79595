//! The depth networks' forward pass on the CPU: the `core::nn` layers
//! composed in the order of [`omnislam_core::nn::architecture`], each
//! layer's output channels spread over the threads with rayon.
//!
//! Stages (timed): unary features of the four images, the feature sweep
//! with the transfer conv (sphere by sphere, so the `CH × N/2 × H × W`
//! volume before the transfer is never held whole), the cost computation's
//! encoder, its decoder, and the classical regression of the cost.

use super::net_weights::{FoldedLayer, NetWeights, WeightsError};
use super::CAMERAS;
use omnislam_core::nn::architecture::{check_grid, REGRESSION};
use omnislam_core::nn::feature_sweep::sweep_sphere;
use omnislam_core::nn::{Conv2d, Conv3d, Deconv3d, Epilogue, LayerKind, NnError, Shape2d, Shape3d};
use omnislam_core::sweep::regression::{regress_rows, REGRESSION_SCRATCH_PER_COLUMN};
use omnislam_core::sweep::{SweepError, VolumeDims};
use rayon::prelude::*;
use std::time::Instant;

/// Why the network could not run.
#[derive(Debug, thiserror::Error)]
pub enum NetError {
    /// A layer refused its input.
    #[error("network layer: {0}")]
    Layer(#[from] NnError),
    /// The regression refused the cost.
    #[error("regression: {0}")]
    Sweep(#[from] SweepError),
    /// The weights lack a layer or do not fit it.
    #[error(transparent)]
    Weights(#[from] WeightsError),
    /// Inputs of the wrong sizes.
    #[error("network input: {0}")]
    Input(String),
    /// The buffers of the forward pass exceed the memory available.
    #[error(
        "the network needs about {needed_mib} MiB ({largest}); {available_mib} MiB are available"
    )]
    Memory {
        /// MiB needed at the peak.
        needed_mib: u64,
        /// MiB available.
        available_mib: u64,
        /// The largest buffers, named.
        largest: String,
    },
}

/// The inputs of one forward pass.
#[derive(Clone, Copy, Debug)]
pub struct NetInput<'a> {
    /// Per camera: the grey image as `grey / 255`, `image_height × image_width` row-major.
    pub images: [&'a [f32]; CAMERAS],
    /// Image columns (even).
    pub image_width: usize,
    /// Image rows (even).
    pub image_height: usize,
    /// Per camera: the sweep lookup table of the `N/2` network spheres,
    /// `N/2 × H × W × 2` image pixels (`core::sweep::lookup`).
    pub tables: [&'a [f32]; CAMERAS],
    /// The output: grid `W × H` and `N` hypotheses (multiples of 32).
    pub output: VolumeDims,
}

/// Wall-clock seconds of each stage of one forward pass.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct NetStageTimes {
    /// Unary features of the four images.
    pub features: f64,
    /// Feature sweep and transfer conv, all cameras and spheres.
    pub sweep: f64,
    /// Fusion, level 1 and the encoder with its branches.
    pub encoder: f64,
    /// The four deconvs with their skips and the last deconv.
    pub decoder: f64,
    /// Softmax regression of the index and confidence.
    pub regression: f64,
}

impl NetStageTimes {
    /// Sum of all stages, seconds.
    pub fn total(&self) -> f64 {
        self.features + self.sweep + self.encoder + self.decoder + self.regression
    }
}

/// The result of one forward pass.
#[derive(Clone, Debug)]
pub struct NetOutput {
    /// Fractional inverse-depth index (0…N−1), `H × W`.
    pub index: Vec<f32>,
    /// Confidence `1 − H(p)/ln N`, `H × W`.
    pub confidence: Vec<f32>,
    /// Stage times.
    pub times: NetStageTimes,
}

/// The largest buffers of a forward pass (name, bytes), largest first, and
/// the peak bytes held at once (the lookup tables included).
pub fn memory_plan(
    ch: usize,
    input_w: usize,
    input_h: usize,
    out: VolumeDims,
) -> (Vec<(String, u64)>, u64) {
    let f = 4u64;
    let v = (out.count / 2 * (out.height / 2) * (out.width / 2)) as u64;
    let ch = ch as u64;
    let features = CAMERAS as u64 * ch * (input_w / 2 * (input_h / 2)) as u64 * f;
    let threads = rayon::current_num_threads() as u64;
    let sphere = ch * (out.width * out.height) as u64 * f;
    let mut list = vec![
        (
            "concatenated feature volume 4CH × N/2 × H/2 × W/2".to_owned(),
            4 * ch * v * f,
        ),
        (
            "one camera's transferred spheres CH × N/2 × H/2 × W/2".to_owned(),
            ch * v * f,
        ),
        (
            "each 2CH level-1 volume (fusion, level 1, skip 1, branch)".to_owned(),
            2 * ch * v * f,
        ),
        ("cost volume N × H × W".to_owned(), 8 * v * f),
        ("unary features 4 × CH × Hi/2 × Wi/2".to_owned(), features),
        (
            format!("sphere scratch CH × H × W, one per thread ({threads})"),
            sphere * threads,
        ),
    ];
    list.sort_by_key(|b| std::cmp::Reverse(b.1));
    let tables = CAMERAS as u64 * (out.count / 2 * out.width * out.height * 2) as u64 * f;
    let sweep = features + ch * v * f + 4 * ch * v * f + sphere * threads;
    let level1 = 6 * ch * v * f;
    let decoder = 4 * ch * v * f + 8 * v * f;
    (list, tables + sweep.max(level1).max(decoder))
}

/// `MemAvailable` of `/proc/meminfo` in bytes, if readable.
pub fn available_memory() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = s.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// `Err(Memory)` when the forward pass's peak exceeds `available` bytes.
pub fn check_memory(ch: usize, input: &NetInput<'_>, available: u64) -> Result<(), NetError> {
    let (list, peak) = memory_plan(ch, input.image_width, input.image_height, input.output);
    if peak > available {
        let mib = |b: u64| b.div_ceil(1 << 20);
        let largest = list
            .iter()
            .take(3)
            .map(|(n, b)| format!("{n}: {} MiB", mib(*b)))
            .collect::<Vec<_>>()
            .join(", ");
        return Err(NetError::Memory {
            needed_mib: mib(peak),
            available_mib: mib(available),
            largest,
        });
    }
    Ok(())
}

fn conv2d<'a>(l: &'a FoldedLayer, ch: usize) -> Result<Conv2d<'a>, NetError> {
    let LayerKind::Conv2d {
        kernel,
        stride,
        dilation,
    } = l.spec.kind
    else {
        return Err(NetError::Input(format!(
            "`{}` is not a 2D conv",
            l.spec.name
        )));
    };
    Ok(Conv2d {
        weight: &l.weight,
        bias: &l.bias,
        in_channels: l.spec.input.of(ch),
        out_channels: l.spec.output.of(ch),
        kernel,
        stride,
        padding: l.spec.padding(),
        dilation,
    })
}

/// Runs a 2D conv layer over all output channels in parallel.
fn run2d(
    l: &FoldedLayer,
    ch: usize,
    input: &[f32],
    shape: Shape2d,
    epi: Epilogue<'_>,
) -> Result<(Vec<f32>, Shape2d), NetError> {
    let c = conv2d(l, ch)?;
    let os = c.output_shape(shape)?;
    let mut out = vec![0f32; os.len()];
    out.par_chunks_mut(os.plane())
        .enumerate()
        .try_for_each(|(o, chunk)| c.run(input, shape, epi, o, chunk).map(|_| ()))?;
    Ok((out, os))
}

/// Runs a 3D conv or deconv layer over all output channels in parallel.
fn run3d(
    w: &NetWeights,
    name: &str,
    input: &[f32],
    shape: Shape3d,
    epi: Epilogue<'_>,
) -> Result<(Vec<f32>, Shape3d), NetError> {
    let l = w.layer(name)?;
    let ch = w.channels;
    let (i, o) = (l.spec.input.of(ch), l.spec.output.of(ch));
    match l.spec.kind {
        LayerKind::Conv3d { stride } => {
            let c = Conv3d {
                weight: &l.weight,
                bias: &l.bias,
                in_channels: i,
                out_channels: o,
                kernel: 3,
                stride,
                padding: 1,
            };
            let os = c.output_shape(shape)?;
            let mut out = vec![0f32; os.len()];
            out.par_chunks_mut(os.channel_len())
                .enumerate()
                .try_for_each(|(k, chunk)| c.run(input, shape, epi, k, chunk).map(|_| ()))?;
            Ok((out, os))
        }
        LayerKind::Deconv3d => {
            let c = Deconv3d {
                weight: &l.weight,
                bias: &l.bias,
                in_channels: i,
                out_channels: o,
                kernel: 3,
                stride: 2,
                padding: 1,
                output_padding: 1,
            };
            let os = c.output_shape(shape)?;
            let mut out = vec![0f32; os.len()];
            out.par_chunks_mut(os.channel_len())
                .enumerate()
                .try_for_each(|(k, chunk)| c.run(input, shape, epi, k, chunk).map(|_| ()))?;
            Ok((out, os))
        }
        LayerKind::Conv2d { .. } => Err(NetError::Input(format!("`{name}` is a 2D conv"))),
    }
}

/// The unary features of one image (`1 × Hi × Wi`): `CH × Hi/2 × Wi/2`.
fn features(
    w: &NetWeights,
    image: &[f32],
    shape: Shape2d,
) -> Result<(Vec<f32>, Shape2d), NetError> {
    let ch = w.channels;
    let (mut x, mut s) = run2d(w.layer("feature.conv1")?, ch, image, shape, Epilogue::Relu)?;
    let blocks = (0..5)
        .map(|b| format!("feature.res.{b}"))
        .chain((0..3).map(|b| format!("feature.dilated.{b}")));
    for b in blocks {
        let (a, sa) = run2d(w.layer(&format!("{b}.conv_a"))?, ch, &x, s, Epilogue::Relu)?;
        let (y, sy) = run2d(
            w.layer(&format!("{b}.conv_b"))?,
            ch,
            &a,
            sa,
            Epilogue::AddRelu(&x),
        )?;
        (x, s) = (y, sy);
    }
    run2d(w.layer("feature.last")?, ch, &x, s, Epilogue::Identity)
}

/// Runs the network on `input`; `observe` receives each stage's output by
/// the PyTorch reference's stage name, in its layout (`features`, `volume`,
/// `fusion`, `level1`…`level5`, `skip1`…`skip5`, `up4`…`up1`, `cost`,
/// `index`, `confidence`).
pub fn forward(
    w: &NetWeights,
    input: &NetInput<'_>,
    mut observe: impl FnMut(&str, &[f32]),
) -> Result<NetOutput, NetError> {
    let ch = w.channels;
    let out = input.output;
    check_grid(out.width, out.height, out.count)?;
    let (iw, ih) = (input.image_width, input.image_height);
    if iw < 2 || ih < 2 || iw % 2 != 0 || ih % 2 != 0 {
        return Err(NetError::Input(format!(
            "image {iw}x{ih}: sizes must be even"
        )));
    }
    let spheres = out.count / 2;
    let table_len = spheres * out.width * out.height * 2;
    for k in 0..CAMERAS {
        if input.images[k].len() != iw * ih {
            return Err(NetError::Input(format!(
                "camera {k}: image holds {} pixels, {iw}x{ih} expected",
                input.images[k].len()
            )));
        }
        if input.tables[k].len() != table_len {
            return Err(NetError::Input(format!(
                "camera {k}: lookup table holds {} floats, {table_len} expected (N/2 = {spheres} spheres)",
                input.tables[k].len()
            )));
        }
    }
    let mut times = NetStageTimes::default();

    // Unary features.
    let t = Instant::now();
    let mut feats = Vec::with_capacity(CAMERAS);
    for image in input.images {
        feats.push(features(w, image, Shape2d::new(1, ih, iw))?);
    }
    let fshape = feats[0].1;
    times.features = t.elapsed().as_secs_f64();
    let all: Vec<f32> = feats.iter().flat_map(|(f, _)| f.iter().copied()).collect();
    observe("features", &all);
    drop(all);

    // Sweep and transfer, camera by camera, spheres in parallel.
    let t = Instant::now();
    let transfer = conv2d(w.layer("transfer")?, ch)?;
    let sphere_shape = Shape2d::new(ch, out.height, out.width);
    let moved = transfer.output_shape(sphere_shape)?;
    let vshape = Shape3d::new(4 * ch, spheres, moved.height, moved.width);
    let plane = moved.plane();
    let mut volume = vec![0f32; vshape.len()];
    let rays = out.width * out.height;
    for (k, (f, _)) in feats.iter().enumerate() {
        let mut tmp = vec![0f32; spheres * moved.len()];
        tmp.par_chunks_mut(moved.len())
            .enumerate()
            .try_for_each_init(
                || vec![0f32; sphere_shape.len()],
                |scratch, (n, chunk)| -> Result<(), NnError> {
                    let table = &input.tables[k][n * 2 * rays..(n + 1) * 2 * rays];
                    sweep_sphere(f, fshape, table, scratch)?;
                    transfer.run(scratch, sphere_shape, Epilogue::Identity, 0, chunk)?;
                    Ok(())
                },
            )?;
        // Sphere-major `N/2 × CH × h × w` → the volume's `CH × N/2 × h × w`
        // block of camera k.
        volume[k * ch * spheres * plane..(k + 1) * ch * spheres * plane]
            .par_chunks_mut(plane)
            .enumerate()
            .for_each(|(i, dst)| {
                let (c, n) = (i / spheres, i % spheres);
                dst.copy_from_slice(&tmp[(n * ch + c) * plane..(n * ch + c + 1) * plane]);
            });
    }
    drop(feats);
    times.sweep = t.elapsed().as_secs_f64();
    observe("volume", &volume);

    // Encoder.
    let t = Instant::now();
    let (x, s) = run3d(w, "cost.fusion", &volume, vshape, Epilogue::Relu)?;
    drop(volume);
    observe("fusion", &x);
    let (mut level, mut s) = run3d(w, "cost.conv1", &x, s, Epilogue::Relu)?;
    drop(x);
    observe("level1", &level);
    let mut skips: Vec<(Vec<f32>, Shape3d)> = Vec::with_capacity(5);
    for i in 0..5 {
        if i > 0 {
            let (next, ns) = run3d(
                w,
                &format!("cost.down.{}", i - 1),
                &level,
                s,
                Epilogue::Relu,
            )?;
            (level, s) = (next, ns);
            observe(&format!("level{}", i + 1), &level);
        }
        let (a, sa) = run3d(
            w,
            &format!("cost.branch.{i}.conv_a"),
            &level,
            s,
            Epilogue::Relu,
        )?;
        let skip = run3d(
            w,
            &format!("cost.branch.{i}.conv_b"),
            &a,
            sa,
            Epilogue::Relu,
        )?;
        observe(&format!("skip{}", i + 1), &skip.0);
        skips.push(skip);
    }
    drop(level);
    times.encoder = t.elapsed().as_secs_f64();

    // Decoder.
    let t = Instant::now();
    let (mut y, mut sy) = skips
        .pop()
        .ok_or_else(|| NetError::Input("no skips".into()))?;
    for j in 0..4 {
        let lvl = 4 - j;
        let (skip, _) = skips
            .pop()
            .ok_or_else(|| NetError::Input("no skips".into()))?;
        let (next, ns) = run3d(w, &format!("cost.up.{j}"), &y, sy, Epilogue::AddRelu(&skip))?;
        (y, sy) = (next, ns);
        observe(&format!("up{lvl}"), &y);
    }
    let (cost, cs) = run3d(w, "cost.last", &y, sy, Epilogue::Identity)?;
    drop(y);
    times.decoder = t.elapsed().as_secs_f64();
    observe("cost", &cost);
    if (cs.depth, cs.height, cs.width) != (out.count, out.height, out.width) {
        return Err(NetError::Input(format!(
            "cost volume is {cs:?}, {out:?} expected"
        )));
    }

    // Regression (the classical stage), rows over the threads.
    let t = Instant::now();
    let dims = VolumeDims::new(out.width, out.height, out.count);
    let mut index = vec![0f32; dims.slice_len()];
    let mut confidence = vec![0f32; dims.slice_len()];
    let rows_per = out.height.div_ceil(rayon::current_num_threads() * 4).max(1);
    index
        .par_chunks_mut(rows_per * out.width)
        .zip(confidence.par_chunks_mut(rows_per * out.width))
        .enumerate()
        .try_for_each(|(i, (ix, cf))| {
            let mut scratch = vec![0f32; REGRESSION_SCRATCH_PER_COLUMN * out.width];
            regress_rows(
                &cost,
                &dims,
                &REGRESSION,
                i * rows_per,
                &mut scratch,
                ix,
                cf,
            )
        })?;
    times.regression = t.elapsed().as_secs_f64();
    observe("index", &index);
    observe("confidence", &confidence);
    Ok(NetOutput {
        index,
        confidence,
        times,
    })
}

//! The depth networks' forward pass on Vulkan: the `omnislam_vulkan::nn`
//! layer kernels (twins of `core::nn`) in the order of
//! [`super::net_cpu::forward`], every tensor in device buffers, the
//! transfer conv writing each sphere straight into the concatenated
//! volume. Volumes are [`GpuTensor`]s: a volume beyond the device's buffer
//! range (Tiny+'s concatenated volume at 640 × 160 × 192 is 150 MiB,
//! lavapipe's range 128 MiB) is held and processed in slices. The cost
//! volume is read back and regressed on the host by the classical stage
//! (`core::sweep::regression`).

use super::net_cpu::{NetError, NetInput, NetOutput, NetStageTimes};
use super::net_weights::NetWeights;
use super::CAMERAS;
use omnislam_core::nn::architecture::{check_grid, REGRESSION};
use omnislam_core::nn::{LayerKind, Shape2d, Shape3d, LAYERS};
use omnislam_core::sweep::regression::{regress_rows, REGRESSION_SCRATCH_PER_COLUMN};
use omnislam_core::sweep::VolumeDims;
use omnislam_vulkan::buffer::Buffer;
use omnislam_vulkan::commands::Commands;
use omnislam_vulkan::nn::{GpuEpilogue, GpuLayer, GpuTensor, NnKernels, SlicedEpilogue};
use omnislam_vulkan::{Context, VkError};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

impl From<VkError> for NetError {
    fn from(e: VkError) -> Self {
        NetError::Input(format!("vulkan: {e}"))
    }
}

/// What receives a stage's output: its reference name and its entries.
pub type StageObserver<'a> = dyn FnMut(&str, &[f32]) + 'a;

/// A network's weights on a Vulkan device with its kernels.
pub struct GpuNet {
    ctx: Context,
    kernels: NnKernels,
    layers: BTreeMap<&'static str, GpuLayer>,
    ch: usize,
    /// The most slices a volume of the last forward pass had.
    most_slices: AtomicUsize,
}

impl GpuNet {
    /// Uploads `weights` to the device `device` selects (see
    /// `omnislam_vulkan::Context::new`).
    pub fn new(weights: &NetWeights, device: Option<&str>) -> Result<Self, VkError> {
        let ctx = Context::new(device)?;
        let kernels = NnKernels::new(&ctx)?;
        let ch = weights.channels;
        let mut layers = BTreeMap::new();
        for spec in &LAYERS {
            let l = weights
                .layer(spec.name)
                .map_err(|e| VkError::BadInput(e.to_string()))?;
            let (kernel, stride, dilation, output_padding) = match spec.kind {
                LayerKind::Conv2d {
                    kernel,
                    stride,
                    dilation,
                } => (kernel, stride, dilation, 0),
                LayerKind::Conv3d { stride } => (3, stride, 1, 0),
                LayerKind::Deconv3d => (3, 2, 1, 1),
            };
            let g = GpuLayer::upload(
                ctx.device(),
                &l.weight,
                &l.bias,
                spec.input.of(ch),
                spec.output.of(ch),
                spec.taps(),
                kernel,
                stride,
                spec.padding(),
                dilation,
                output_padding,
            )?;
            layers.insert(spec.name, g);
        }
        Ok(Self {
            ctx,
            kernels,
            layers,
            ch,
            most_slices: AtomicUsize::new(0),
        })
    }

    /// Slices volumes above `words` words even where the device would take
    /// them whole (see [`NnKernels::set_slice_words`]): tests run the
    /// sliced path on the small fixture with it.
    pub fn set_slice_words(&mut self, words: usize) {
        self.kernels.set_slice_words(words);
    }

    /// The most slices (buffers) a volume of the last forward pass was held
    /// in: 1 when every volume fitted one buffer.
    pub fn most_slices(&self) -> usize {
        self.most_slices.load(Ordering::Relaxed)
    }

    fn tensor(&self, channels: usize, plane: usize) -> Result<GpuTensor, NetError> {
        let t = self.kernels.tensor(channels, plane)?;
        self.most_slices
            .fetch_max(t.slice_count(), Ordering::Relaxed);
        Ok(t)
    }

    /// The device's name.
    pub fn device_name(&self) -> &str {
        self.ctx.name()
    }

    /// Bytes of the device's largest memory heap (the forward pass's
    /// buffers must fit it; lavapipe's is the host's memory).
    pub fn memory_bytes(&self) -> u64 {
        let p = self.ctx.device().memory_properties();
        p.memory_heaps[..p.memory_heap_count as usize]
            .iter()
            .map(|h| h.size)
            .max()
            .unwrap_or(0)
    }

    fn layer(&self, name: &str) -> Result<&GpuLayer, NetError> {
        self.layers
            .get(name)
            .ok_or_else(|| NetError::Input(format!("no layer `{name}`")))
    }

    fn buffer(&self, len: usize) -> Result<Buffer, NetError> {
        Ok(Buffer::new(self.ctx.device(), len)?)
    }

    /// Runs the network on `input`; when `observe` is given it receives
    /// each stage's output by the reference's stage name (as
    /// [`super::net_cpu::forward`]), which costs a submission and a read
    /// per stage.
    pub fn forward(
        &self,
        input: &NetInput<'_>,
        mut observe: Option<&mut StageObserver<'_>>,
    ) -> Result<NetOutput, NetError> {
        let ch = self.ch;
        let out = input.output;
        check_grid(out.width, out.height, out.count)?;
        let (iw, ih) = (input.image_width, input.image_height);
        let spheres = out.count / 2;
        let rays = out.width * out.height;
        for k in 0..CAMERAS {
            if input.images[k].len() != iw * ih || input.tables[k].len() != spheres * rays * 2 {
                return Err(NetError::Input(format!(
                    "camera {k}: image or table of the wrong size"
                )));
            }
        }
        let k = &self.kernels;
        self.most_slices.store(0, Ordering::Relaxed);
        let mut cmds = Commands::new(self.ctx.device())?;
        let mut times = NetStageTimes::default();

        // Features, camera by camera.
        let t = Instant::now();
        let mut feats = Vec::with_capacity(CAMERAS);
        let mut fshape = Shape2d::new(1, ih, iw);
        // Buffers of recorded dispatches live until the submission.
        let mut keep = Vec::new();
        for image in input.images {
            let mut img = self.buffer(iw * ih)?;
            img.write_f32(0, image)?;
            let s0 = Shape2d::new(1, ih, iw);
            let l = self.layer("feature.conv1")?;
            let mut s = conv2d_shape(l, s0)?;
            let mut x = self.buffer(s.len())?;
            k.conv2d(&mut cmds, l, &img, s0, GpuEpilogue::Relu, &x)?;
            let blocks = (0..5)
                .map(|b| format!("feature.res.{b}"))
                .chain((0..3).map(|b| format!("feature.dilated.{b}")));
            for b in blocks {
                let a = self.buffer(s.len())?;
                k.conv2d(
                    &mut cmds,
                    self.layer(&format!("{b}.conv_a"))?,
                    &x,
                    s,
                    GpuEpilogue::Relu,
                    &a,
                )?;
                let y = self.buffer(s.len())?;
                k.conv2d(
                    &mut cmds,
                    self.layer(&format!("{b}.conv_b"))?,
                    &a,
                    s,
                    GpuEpilogue::AddRelu(&x),
                    &y,
                )?;
                keep.push(a);
                keep.push(std::mem::replace(&mut x, y));
            }
            let f = self.buffer(s.len())?;
            s = k.conv2d(
                &mut cmds,
                self.layer("feature.last")?,
                &x,
                s,
                GpuEpilogue::Identity,
                &f,
            )?;
            fshape = s;
            feats.push(f);
            keep.push(x);
            keep.push(img);
        }
        cmds.submit()?;
        drop(keep);
        times.features = t.elapsed().as_secs_f64();
        if let Some(f) = observe.as_mut() {
            let mut all = Vec::with_capacity(CAMERAS * fshape.len());
            for b in &feats {
                all.extend(b.read_f32(0, fshape.len())?);
            }
            f("features", &all);
        }

        // Sweep and transfer into the concatenated volume.
        let t = Instant::now();
        let transfer = self.layer("transfer")?;
        let sphere = Shape2d::new(ch, out.height, out.width);
        let moved = conv2d_shape(transfer, sphere)?;
        let plane = moved.plane();
        let vshape = Shape3d::new(4 * ch, spheres, moved.height, moved.width);
        let volume = self.tensor(vshape.channels, spheres * plane)?;
        let scratch = self.buffer(sphere.len())?;
        for (cam, f) in feats.iter().enumerate() {
            let mut table = self.buffer(spheres * rays * 2)?;
            table.write_f32(0, input.tables[cam])?;
            for n in 0..spheres {
                k.sweep_sphere(&mut cmds, f, fshape, &table, n * rays * 2, rays, &scratch)?;
                k.conv2d_into(
                    &mut cmds,
                    transfer,
                    &scratch,
                    sphere,
                    &volume,
                    cam * ch,
                    n * plane,
                )?;
            }
            // The table buffer must outlive its dispatches.
            cmds.submit()?;
        }
        drop(feats);
        times.sweep = t.elapsed().as_secs_f64();
        seen(&mut observe, &mut cmds, "volume", &volume)?;

        // Encoder.
        let t = Instant::now();
        let run3 = |cmds: &mut Commands,
                    name: &str,
                    x: &GpuTensor,
                    s: Shape3d,
                    epi: SlicedEpilogue<'_>|
         -> Result<(GpuTensor, Shape3d), NetError> {
            let l = self.layer(name)?;
            let os = volume_shape(l, s)?;
            let y = self.tensor(os.channels, os.depth * os.height * os.width)?;
            let os = if l.output_padding > 0 {
                k.deconv3d_sliced(cmds, l, x, s, epi, &y)?
            } else {
                k.conv3d_sliced(cmds, l, x, s, epi, &y)?
            };
            Ok((y, os))
        };
        let (x, s) = run3(
            &mut cmds,
            "cost.fusion",
            &volume,
            vshape,
            SlicedEpilogue::Relu,
        )?;
        // Submitted before the largest buffers go (their dispatches done).
        cmds.submit()?;
        drop(volume);
        seen(&mut observe, &mut cmds, "fusion", &x)?;
        let (mut level, mut s) = run3(&mut cmds, "cost.conv1", &x, s, SlicedEpilogue::Relu)?;
        seen(&mut observe, &mut cmds, "level1", &level)?;
        let mut skips: Vec<(GpuTensor, Shape3d)> = Vec::with_capacity(5);
        cmds.submit()?;
        drop(x);
        let mut keep = Vec::new();
        for i in 0..5 {
            if i > 0 {
                let (next, ns) = run3(
                    &mut cmds,
                    &format!("cost.down.{}", i - 1),
                    &level,
                    s,
                    SlicedEpilogue::Relu,
                )?;
                keep.push(std::mem::replace(&mut level, next));
                s = ns;
                seen(&mut observe, &mut cmds, &format!("level{}", i + 1), &level)?;
            }
            let (a, sa) = run3(
                &mut cmds,
                &format!("cost.branch.{i}.conv_a"),
                &level,
                s,
                SlicedEpilogue::Relu,
            )?;
            let (skip, ss) = run3(
                &mut cmds,
                &format!("cost.branch.{i}.conv_b"),
                &a,
                sa,
                SlicedEpilogue::Relu,
            )?;
            keep.push(a);
            seen(&mut observe, &mut cmds, &format!("skip{}", i + 1), &skip)?;
            skips.push((skip, ss));
        }
        cmds.submit()?;
        drop(keep);
        drop(level);
        times.encoder = t.elapsed().as_secs_f64();

        // Decoder.
        let t = Instant::now();
        let (mut y, mut sy) = skips
            .pop()
            .ok_or_else(|| NetError::Input("no skips".into()))?;
        let mut keep = Vec::new();
        for j in 0..4 {
            let lvl = 4 - j;
            let (skip, _) = skips
                .pop()
                .ok_or_else(|| NetError::Input("no skips".into()))?;
            let (next, ns) = run3(
                &mut cmds,
                &format!("cost.up.{j}"),
                &y,
                sy,
                SlicedEpilogue::AddRelu(&skip),
            )?;
            keep.push(std::mem::replace(&mut y, next));
            keep.push(skip);
            sy = ns;
            seen(&mut observe, &mut cmds, &format!("up{lvl}"), &y)?;
        }
        let (cost_buf, _) = run3(&mut cmds, "cost.last", &y, sy, SlicedEpilogue::Identity)?;
        cmds.submit()?;
        let cost = cost_buf.read_f32()?;
        drop(keep);
        times.decoder = t.elapsed().as_secs_f64();
        if let Some(f) = observe.as_mut() {
            f("cost", &cost);
        }

        // Regression on the host (the classical stage).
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
        if let Some(f) = observe.as_mut() {
            f("index", &index);
            f("confidence", &confidence);
        }
        Ok(NetOutput {
            index,
            confidence,
            times,
        })
    }
}

/// With an observer: submits the recorded work and hands it `t` as stage
/// `name`.
fn seen(
    observe: &mut Option<&mut StageObserver<'_>>,
    cmds: &mut Commands,
    name: &str,
    t: &GpuTensor,
) -> Result<(), NetError> {
    if let Some(f) = observe.as_mut() {
        cmds.submit()?;
        f(name, &t.read_f32()?);
    }
    Ok(())
}

fn conv2d_shape(l: &GpuLayer, s: Shape2d) -> Result<Shape2d, NetError> {
    use omnislam_core::nn::shape::conv_output_size;
    let size = |n| conv_output_size(n, l.kernel, l.stride, l.padding, l.dilation);
    Ok(Shape2d::new(
        l.out_channels,
        size(s.height)?,
        size(s.width)?,
    ))
}

fn volume_shape(l: &GpuLayer, s: Shape3d) -> Result<Shape3d, NetError> {
    use omnislam_core::nn::shape::{conv_output_size, deconv_output_size};
    let size = |n| {
        if l.output_padding > 0 {
            deconv_output_size(n, l.kernel, l.stride, l.padding, l.output_padding)
        } else {
            conv_output_size(n, l.kernel, l.stride, l.padding, 1)
        }
    };
    Ok(Shape3d::new(
        l.out_channels,
        size(s.depth)?,
        size(s.height)?,
        size(s.width)?,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::depth::net_cpu::forward;
    use crate::depth::net_fixture::{fixture_path, relative_error, NetFixture};

    #[test]
    fn sliced_volumes_give_the_unsliced_pass_and_match_the_cpu() {
        if !fixture_path().is_file() {
            crate::samples::skip(
                "network fixture training/fixtures/nn_fixture.safetensors missing",
            );
            return;
        }
        let fx = NetFixture::read().unwrap();
        let mut gpu = match GpuNet::new(&fx.weights, None) {
            Ok(g) => g,
            Err(e) => {
                crate::samples::skip(&format!("no Vulkan device ({e})"));
                return;
            }
        };
        let whole = gpu.forward(&fx.input(), None).unwrap();
        assert_eq!(gpu.most_slices(), 1, "the fixture's volumes fit one buffer");
        // The fixture's concatenated volume is 8 channels of 32 768
        // entries, its level-1 volumes 4 such channels, its cost volume
        // one channel of 262 144: slices of 65 536 words hold two
        // channels of the first (4 slices, read slice by slice), two of
        // the second, and a quarter of the last (written flat).
        gpu.set_slice_words(1 << 16);
        let sliced = gpu.forward(&fx.input(), None).unwrap();
        assert_eq!(gpu.most_slices(), 4);
        // The sums run in the same order, carried through the output
        // between dispatches: the same floats.
        assert!(
            sliced.index == whole.index,
            "index differs from the unsliced pass"
        );
        assert!(
            sliced.confidence == whole.confidence,
            "confidence differs from the unsliced pass"
        );
        let cpu = forward(&fx.weights, &fx.input(), |_, _| {}).unwrap();
        let e = relative_error(&sliced.index, &cpu.index, 1);
        assert!(e <= 1e-3, "index, sliced vulkan vs cpu: {e}");
        let e = relative_error(&sliced.confidence, &cpu.confidence, 1);
        assert!(e <= 1e-3, "confidence, sliced vulkan vs cpu: {e}");
        // Slices smaller than one channel of the volumes a layer reads are
        // refused, not misread.
        gpu.set_slice_words(1 << 12);
        let err = gpu.forward(&fx.input(), None).unwrap_err();
        assert!(err.to_string().contains("split across buffers"), "{err}");
    }
}

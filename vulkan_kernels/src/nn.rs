//! The depth networks' layers on the GPU: 2D conv, 3D conv, 3D deconv (each
//! with bias and an epilogue: identity, ReLU, residual + ReLU) and the
//! feature sweep of one sphere, each a kernel with its CPU twin in
//! `omnislam_core::nn` and the same buffer layouts (channel-major
//! `C × H × W` maps, `C × D × H × W` volumes, PyTorch's weight layouts;
//! `omnislam_core::nn::shape`).
//!
//! One invocation per output entry, summing its inputs in the CPU twin's
//! order. Tensors stay in device buffers between layers; the caller records
//! layers into one [`Commands`] and submits once.
//!
//! A volume larger than one buffer may be (the device's
//! `maxStorageBufferRange`, 128 MiB on lavapipe) is a [`GpuTensor`] of
//! slices: whole channels per slice where a channel fits, flat ranges of
//! entries otherwise. The 3D layers read their input slice by slice (each
//! a run of whole channels, the sum carried in the output between
//! dispatches in the same order, so the result is the unsliced one) and
//! write their output slice by slice.

use crate::buffer::Buffer;
use crate::commands::Commands;
use crate::context::{Context, Device};
use crate::error::VkError;
use crate::kernel::Kernel;
use crate::shaders;
use omnislam_core::nn::shape::{conv_output_size, deconv_output_size};
use omnislam_core::nn::{Shape2d, Shape3d};
use std::sync::Arc;

/// What a layer kernel does after the sum and bias.
#[derive(Clone, Copy)]
pub enum GpuEpilogue<'a> {
    /// Nothing.
    Identity,
    /// `max(0, ·)`.
    Relu,
    /// `max(0, · + r)`, `r` a buffer of the layer's whole output shape.
    AddRelu(&'a Buffer),
}

/// What a sliced 3D layer does after the sum and bias.
#[derive(Clone, Copy)]
pub enum SlicedEpilogue<'a> {
    /// Nothing.
    Identity,
    /// `max(0, ·)`.
    Relu,
    /// `max(0, · + r)`, `r` a tensor of the layer's output shape, sliced
    /// like the output.
    AddRelu(&'a GpuTensor),
}

/// A device tensor of `channels` channels of `plane` entries each
/// (channel-major, the CPU's layout), held in slices of at most a given
/// number of words so that each fits a buffer's range: runs of whole
/// channels where one channel fits (a layer can read those), flat runs of
/// entries otherwise (a layer can only write those, e.g. the cost volume's
/// one channel).
pub struct GpuTensor {
    channels: usize,
    plane: usize,
    /// Channels per slice, when slices hold whole channels.
    group: Option<usize>,
    buffers: Vec<Buffer>,
    /// Each slice's first entry and length.
    spans: Vec<(usize, usize)>,
}

impl GpuTensor {
    /// A tensor of `channels × plane` entries in slices of at most
    /// `slice_words` words.
    pub fn new(
        device: &Arc<Device>,
        channels: usize,
        plane: usize,
        slice_words: usize,
    ) -> Result<Self, VkError> {
        let len = channels
            .checked_mul(plane)
            .ok_or_else(|| VkError::BadInput("tensor size overflows".into()))?;
        if len == 0 {
            return Err(VkError::BadInput("empty tensor".into()));
        }
        let slice_words = slice_words.max(1);
        let (group, step) = if plane <= slice_words {
            let g = (slice_words / plane).min(channels);
            (Some(g), g * plane)
        } else {
            (None, slice_words)
        };
        let mut buffers = Vec::new();
        let mut spans = Vec::new();
        let mut start = 0;
        while start < len {
            let n = step.min(len - start);
            buffers.push(Buffer::new(device, n)?);
            spans.push((start, n));
            start += n;
        }
        Ok(Self {
            channels,
            plane,
            group,
            buffers,
            spans,
        })
    }

    /// Channels.
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Entries per channel.
    pub fn plane(&self) -> usize {
        self.plane
    }

    /// Entries.
    pub fn len(&self) -> usize {
        self.channels * self.plane
    }

    /// `false`: a tensor has at least one entry.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Number of slices (buffers).
    pub fn slice_count(&self) -> usize {
        self.buffers.len()
    }

    /// Channels per slice, when the slices hold whole channels.
    pub fn channels_per_slice(&self) -> Option<usize> {
        self.group
    }

    /// Every entry, in order (waits for nothing: submit first).
    pub fn read_f32(&self) -> Result<Vec<f32>, VkError> {
        let mut v = Vec::with_capacity(self.len());
        for (b, &(_, n)) in self.buffers.iter().zip(&self.spans) {
            v.extend(b.read_f32(0, n)?);
        }
        Ok(v)
    }

    /// Writes every entry (`data.len()` must be the tensor's).
    pub fn write_f32(&mut self, data: &[f32]) -> Result<(), VkError> {
        if data.len() != self.len() {
            return Err(VkError::BadInput(format!(
                "{} entries for a tensor of {}",
                data.len(),
                self.len()
            )));
        }
        for (b, &(start, n)) in self.buffers.iter_mut().zip(&self.spans) {
            b.write_f32(0, &data[start..start + n])?;
        }
        Ok(())
    }

    fn slices(&self) -> Slices<'_> {
        Slices {
            parts: self
                .buffers
                .iter()
                .zip(&self.spans)
                .map(|(b, &(s, n))| (b, s, n))
                .collect(),
            group: self.group,
            channels: self.channels,
            plane: self.plane,
        }
    }
}

/// A tensor as the layer dispatches see it: buffers with the first entry
/// and length each holds.
struct Slices<'a> {
    parts: Vec<(&'a Buffer, usize, usize)>,
    group: Option<usize>,
    channels: usize,
    plane: usize,
}

impl<'a> Slices<'a> {
    /// One buffer holding `len` entries of `channels` channels (0: not
    /// known, for outputs).
    fn whole(b: &'a Buffer, len: usize, channels: usize) -> Self {
        Self {
            parts: vec![(b, 0, len)],
            group: Some(channels.max(1)),
            channels,
            plane: len.checked_div(channels).unwrap_or(0),
        }
    }

    fn truncated(mut self, len: usize) -> Self {
        self.parts[0].2 = len;
        self
    }

    /// Checks a layer input of `channels × plane`; returns the channels per slice.
    fn check_input(&self, what: &str, channels: usize, plane: usize) -> Result<usize, VkError> {
        let group = self.group.ok_or_else(|| {
            VkError::BadInput(format!("{what}: a channel is split across buffers"))
        })?;
        if self.channels != channels || self.plane != plane {
            return Err(VkError::BadInput(format!(
                "{what}: {} × {} entries, {channels} × {plane} needed",
                self.channels, self.plane
            )));
        }
        Ok(group)
    }

    /// Checks a layer output (or residual) of `len` entries.
    fn check_output(&self, what: &str, len: usize) -> Result<(), VkError> {
        let covered: usize = self.parts.iter().map(|p| p.2).sum();
        if covered != len {
            return Err(VkError::BadInput(format!(
                "{what}: {covered} entries, {len} needed"
            )));
        }
        Ok(())
    }
}

/// A layer's (BN-folded) weights in device buffers and its hyperparameters.
pub struct GpuLayer {
    /// Weights in PyTorch's layout (conv `out × in × k…`, deconv `in × out × k…`).
    pub weight: Buffer,
    /// Bias, one per output channel.
    pub bias: Buffer,
    /// Input channels.
    pub in_channels: usize,
    /// Output channels.
    pub out_channels: usize,
    /// Kernel size.
    pub kernel: usize,
    /// Stride.
    pub stride: usize,
    /// Zero padding (conv) or cropping (deconv) per side.
    pub padding: usize,
    /// Dilation (2D conv; 1 otherwise).
    pub dilation: usize,
    /// Output padding (deconv; 0 otherwise).
    pub output_padding: usize,
}

impl GpuLayer {
    /// Uploads `weight` and `bias` (lengths checked against the channels
    /// and `taps` = kernel entries per channel pair).
    #[allow(clippy::too_many_arguments)]
    pub fn upload(
        device: &Arc<Device>,
        weight: &[f32],
        bias: &[f32],
        in_channels: usize,
        out_channels: usize,
        taps: usize,
        kernel: usize,
        stride: usize,
        padding: usize,
        dilation: usize,
        output_padding: usize,
    ) -> Result<Self, VkError> {
        if weight.len() != in_channels * out_channels * taps || bias.len() != out_channels {
            return Err(VkError::BadInput(format!(
                "layer weights: {} / {} entries for {in_channels} → {out_channels} channels, {taps} taps",
                weight.len(),
                bias.len()
            )));
        }
        let mut w = Buffer::new(device, weight.len())?;
        w.write_f32(0, weight)?;
        let mut b = Buffer::new(device, bias.len())?;
        b.write_f32(0, bias)?;
        Ok(Self {
            weight: w,
            bias: b,
            in_channels,
            out_channels,
            kernel,
            stride,
            padding,
            dilation,
            output_padding,
        })
    }
}

/// The layer kernels of the networks.
pub struct NnKernels {
    conv2d: Kernel,
    conv3d: Kernel,
    deconv3d: Kernel,
    sweep: Kernel,
    /// Bound as the residual of layers without one.
    dummy: Buffer,
    /// The largest slice of a [`GpuTensor`], words.
    slice_words: usize,
    device: Arc<Device>,
}

fn check_words(what: &str, b: &Buffer, len: usize) -> Result<(), VkError> {
    if b.words() < len {
        return Err(VkError::BadInput(format!(
            "{what}: buffer of {} words, {len} needed",
            b.words()
        )));
    }
    Ok(())
}

fn epilogue<'a>(
    dummy: &'a Buffer,
    e: GpuEpilogue<'a>,
    len: usize,
) -> Result<(&'a Buffer, u32), VkError> {
    Ok(match e {
        GpuEpilogue::Identity => (dummy, 0),
        GpuEpilogue::Relu => (dummy, 1),
        GpuEpilogue::AddRelu(r) => {
            check_words("residual", r, len)?;
            (r, 2)
        }
    })
}

fn shape_err(e: omnislam_core::nn::NnError) -> VkError {
    VkError::BadInput(e.to_string())
}

impl NnKernels {
    /// Builds the kernels on `ctx`'s device.
    pub fn new(ctx: &Context) -> Result<Self, VkError> {
        let d = ctx.device();
        Ok(Self {
            conv2d: Kernel::new(d, "nn_conv2d", shaders::NN_CONV2D, 5, 14, 64)?,
            conv3d: Kernel::new(d, "nn_conv3d", shaders::NN_CONV3D, 5, 16, 64)?,
            deconv3d: Kernel::new(d, "nn_deconv3d", shaders::NN_DECONV3D, 5, 16, 64)?,
            sweep: Kernel::new(d, "nn_feature_sweep", shaders::NN_FEATURE_SWEEP, 3, 5, 64)?,
            dummy: Buffer::new(d, 1)?,
            slice_words: (d.limits().max_storage_buffer_range / 4) as usize,
            device: Arc::clone(d),
        })
    }

    /// Records a 2D conv of `input` (`shape`) into `out`; returns the
    /// output shape.
    pub fn conv2d(
        &self,
        cmds: &mut Commands,
        l: &GpuLayer,
        input: &Buffer,
        shape: Shape2d,
        epi: GpuEpilogue<'_>,
        out: &Buffer,
    ) -> Result<Shape2d, VkError> {
        self.conv2d_strided(cmds, l, input, shape, epi, out, 0, None)
    }

    /// [`Self::conv2d`] writing output channel `o`'s plane at float
    /// `offset + o·channel_stride` of `out` (`None`: planes back to back).
    #[allow(clippy::too_many_arguments)]
    pub fn conv2d_strided(
        &self,
        cmds: &mut Commands,
        l: &GpuLayer,
        input: &Buffer,
        shape: Shape2d,
        epi: GpuEpilogue<'_>,
        out: &Buffer,
        offset: usize,
        channel_stride: Option<usize>,
    ) -> Result<Shape2d, VkError> {
        if shape.channels != l.in_channels {
            return Err(VkError::BadInput("conv2d input channels".into()));
        }
        let size =
            |n| conv_output_size(n, l.kernel, l.stride, l.padding, l.dilation).map_err(shape_err);
        let os = Shape2d::new(l.out_channels, size(shape.height)?, size(shape.width)?);
        check_words("conv2d input", input, shape.len())?;
        let cstride = channel_stride.unwrap_or(os.plane());
        if cstride < os.plane() {
            return Err(VkError::BadInput(
                "conv2d channel stride below the plane".into(),
            ));
        }
        check_words(
            "conv2d output",
            out,
            offset + (os.channels - 1) * cstride + os.plane(),
        )?;
        let (r, mode) = epilogue(&self.dummy, epi, os.len())?;
        let push = [
            shape.channels,
            shape.height,
            shape.width,
            os.channels,
            os.height,
            os.width,
            l.kernel,
            l.stride,
            l.padding,
            l.dilation,
        ]
        .map(|v| v as u32);
        let push: Vec<u32> = push
            .into_iter()
            .chain([mode, offset as u32, cstride as u32, 0])
            .collect();
        cmds.dispatch(
            &self.conv2d,
            &[input, &l.weight, &l.bias, r, out],
            &push,
            os.len() as u64,
        )?;
        Ok(os)
    }

    /// The largest slice of a [`GpuTensor`] these kernels make, words: the
    /// device's `maxStorageBufferRange` / 4 unless set lower.
    pub fn slice_words(&self) -> usize {
        self.slice_words
    }

    /// Makes [`Self::tensor`] slice tensors above `words` words (at least
    /// one) even where the device would take them whole. Tests exercise
    /// the sliced path on small tensors with it.
    pub fn set_slice_words(&mut self, words: usize) {
        let range = (self.device.limits().max_storage_buffer_range / 4) as usize;
        self.slice_words = words.clamp(1, range.max(1));
    }

    /// A device tensor of `channels` channels of `plane` entries each,
    /// sliced to [`Self::slice_words`].
    pub fn tensor(&self, channels: usize, plane: usize) -> Result<GpuTensor, VkError> {
        GpuTensor::new(&self.device, channels, plane, self.slice_words)
    }

    /// Records 3D convs (`deconv = false`) or transposed convs of `input`
    /// (`shape`) into `out`, one per pair of output slice and input slice;
    /// returns the output shape.
    #[allow(clippy::too_many_arguments)]
    fn volume(
        &self,
        cmds: &mut Commands,
        l: &GpuLayer,
        input: &Slices<'_>,
        shape: Shape3d,
        residual: Option<&Slices<'_>>,
        relu: bool,
        out: &Slices<'_>,
        deconv: bool,
    ) -> Result<Shape3d, VkError> {
        if shape.channels != l.in_channels {
            return Err(VkError::BadInput("3D layer input channels".into()));
        }
        let size = |n| {
            if deconv {
                deconv_output_size(n, l.kernel, l.stride, l.padding, l.output_padding)
            } else {
                conv_output_size(n, l.kernel, l.stride, l.padding, 1)
            }
            .map_err(shape_err)
        };
        let os = Shape3d::new(
            l.out_channels,
            size(shape.depth)?,
            size(shape.height)?,
            size(shape.width)?,
        );
        let plane = shape.depth * shape.height * shape.width;
        let group = input.check_input("3D layer input", shape.channels, plane)?;
        out.check_output("3D layer output", os.len())?;
        if let Some(r) = residual {
            r.check_output("residual", os.len())?;
            if r.parts
                .iter()
                .map(|p| (p.1, p.2))
                .ne(out.parts.iter().map(|p| (p.1, p.2)))
            {
                return Err(VkError::BadInput(
                    "residual sliced unlike the output".into(),
                ));
            }
        }
        let epi = match (residual, relu) {
            (Some(_), _) => 2,
            (None, true) => 1,
            (None, false) => 0,
        };
        let k = if deconv { &self.deconv3d } else { &self.conv3d };
        let last = input.parts.len() - 1;
        for (j, &(y, p0, count)) in out.parts.iter().enumerate() {
            let r = residual.map_or(&self.dummy, |r| r.parts[j].0);
            for (i, &(x, _, _)) in input.parts.iter().enumerate() {
                let c0 = i * group;
                let cin = group.min(shape.channels - c0);
                let mode = if i == last { epi } else { 0 } | if i > 0 { 4 } else { 0 };
                let push = [
                    cin,
                    shape.depth,
                    shape.height,
                    shape.width,
                    os.channels,
                    os.depth,
                    os.height,
                    os.width,
                    l.kernel,
                    l.stride,
                    l.padding,
                    mode,
                    c0,
                    shape.channels,
                    p0,
                    count,
                ]
                .map(|v| v as u32);
                cmds.dispatch(k, &[x, &l.weight, &l.bias, r, y], &push, count as u64)?;
            }
        }
        Ok(os)
    }

    /// Records a 3D conv of `input` (`shape`) into `out`; returns the output shape.
    pub fn conv3d(
        &self,
        cmds: &mut Commands,
        l: &GpuLayer,
        input: &Buffer,
        shape: Shape3d,
        epi: GpuEpilogue<'_>,
        out: &Buffer,
    ) -> Result<Shape3d, VkError> {
        self.whole(cmds, l, input, shape, epi, out, false)
    }

    /// Records a 3D transposed conv of `input` (`shape`) into `out`;
    /// returns the output shape.
    pub fn deconv3d(
        &self,
        cmds: &mut Commands,
        l: &GpuLayer,
        input: &Buffer,
        shape: Shape3d,
        epi: GpuEpilogue<'_>,
        out: &Buffer,
    ) -> Result<Shape3d, VkError> {
        self.whole(cmds, l, input, shape, epi, out, true)
    }

    /// A 3D layer over unsliced buffers.
    #[allow(clippy::too_many_arguments)]
    fn whole(
        &self,
        cmds: &mut Commands,
        l: &GpuLayer,
        input: &Buffer,
        shape: Shape3d,
        epi: GpuEpilogue<'_>,
        out: &Buffer,
        deconv: bool,
    ) -> Result<Shape3d, VkError> {
        check_words("3D layer input", input, shape.len())?;
        let x = Slices::whole(input, shape.len(), shape.channels);
        // The output's length is known once the shape is; check it there.
        let os_len = out.words();
        let y = Slices::whole(out, os_len, 0);
        let (residual, relu) = match epi {
            GpuEpilogue::Identity => (None, false),
            GpuEpilogue::Relu => (None, true),
            GpuEpilogue::AddRelu(r) => (Some(Slices::whole(r, r.words(), 0)), true),
        };
        let os = {
            let size = |n| {
                if deconv {
                    deconv_output_size(n, l.kernel, l.stride, l.padding, l.output_padding)
                } else {
                    conv_output_size(n, l.kernel, l.stride, l.padding, 1)
                }
                .map_err(shape_err)
            };
            Shape3d::new(
                l.out_channels,
                size(shape.depth)?,
                size(shape.height)?,
                size(shape.width)?,
            )
        };
        check_words("3D layer output", out, os.len())?;
        let y = y.truncated(os.len());
        let residual = match residual {
            Some(r) => {
                check_words("residual", r.parts[0].0, os.len())?;
                Some(r.truncated(os.len()))
            }
            None => None,
        };
        self.volume(cmds, l, &x, shape, residual.as_ref(), relu, &y, deconv)
    }

    /// Records a 3D conv of the sliced `input` (`shape`) into the sliced
    /// `out` (`epi`'s residual sliced like `out`); returns the output shape.
    pub fn conv3d_sliced(
        &self,
        cmds: &mut Commands,
        l: &GpuLayer,
        input: &GpuTensor,
        shape: Shape3d,
        epi: SlicedEpilogue<'_>,
        out: &GpuTensor,
    ) -> Result<Shape3d, VkError> {
        self.sliced(cmds, l, input, shape, epi, out, false)
    }

    /// Records a 3D transposed conv of the sliced `input` (`shape`) into
    /// the sliced `out`; returns the output shape.
    pub fn deconv3d_sliced(
        &self,
        cmds: &mut Commands,
        l: &GpuLayer,
        input: &GpuTensor,
        shape: Shape3d,
        epi: SlicedEpilogue<'_>,
        out: &GpuTensor,
    ) -> Result<Shape3d, VkError> {
        self.sliced(cmds, l, input, shape, epi, out, true)
    }

    #[allow(clippy::too_many_arguments)]
    fn sliced(
        &self,
        cmds: &mut Commands,
        l: &GpuLayer,
        input: &GpuTensor,
        shape: Shape3d,
        epi: SlicedEpilogue<'_>,
        out: &GpuTensor,
        deconv: bool,
    ) -> Result<Shape3d, VkError> {
        let (residual, relu) = match epi {
            SlicedEpilogue::Identity => (None, false),
            SlicedEpilogue::Relu => (None, true),
            SlicedEpilogue::AddRelu(r) => (Some(r.slices()), true),
        };
        self.volume(
            cmds,
            l,
            &input.slices(),
            shape,
            residual.as_ref(),
            relu,
            &out.slices(),
            deconv,
        )
    }

    /// Records the 2D conv of `input` (`shape`, one sphere) into depth
    /// plane `plane_offset / (H·W)` of `volume`'s channels `first ..
    /// first + out_channels` (identity epilogue: the sweep's transfer conv
    /// writing one camera's sphere into the concatenated volume).
    #[allow(clippy::too_many_arguments)]
    pub fn conv2d_into(
        &self,
        cmds: &mut Commands,
        l: &GpuLayer,
        input: &Buffer,
        shape: Shape2d,
        volume: &GpuTensor,
        first: usize,
        plane_offset: usize,
    ) -> Result<Shape2d, VkError> {
        if shape.channels != l.in_channels {
            return Err(VkError::BadInput("conv2d input channels".into()));
        }
        let size =
            |n| conv_output_size(n, l.kernel, l.stride, l.padding, l.dilation).map_err(shape_err);
        let os = Shape2d::new(l.out_channels, size(shape.height)?, size(shape.width)?);
        check_words("conv2d input", input, shape.len())?;
        let group = volume.group.ok_or_else(|| {
            VkError::BadInput("a volume whose channels are split across buffers".into())
        })?;
        if first + os.channels > volume.channels || plane_offset + os.plane() > volume.plane {
            return Err(VkError::BadInput("conv2d output beyond the volume".into()));
        }
        let mut o = 0;
        while o < os.channels {
            let c = first + o;
            let (slice, local) = (c / group, c % group);
            let n = (group - local).min(os.channels - o);
            let push = [
                shape.channels,
                shape.height,
                shape.width,
                n,
                os.height,
                os.width,
                l.kernel,
                l.stride,
                l.padding,
                l.dilation,
                0,
                local * volume.plane + plane_offset,
                volume.plane,
                o,
            ]
            .map(|v| v as u32);
            cmds.dispatch(
                &self.conv2d,
                &[
                    input,
                    &l.weight,
                    &l.bias,
                    &self.dummy,
                    &volume.buffers[slice],
                ],
                &push,
                (n * os.plane()) as u64,
            )?;
            o += n;
        }
        Ok(os)
    }

    /// Records the feature sweep of one sphere: `features` (`fshape`)
    /// sampled at the `rays` entries of `table` from float `table_offset`
    /// into `out` (`C × rays`).
    #[allow(clippy::too_many_arguments)]
    pub fn sweep_sphere(
        &self,
        cmds: &mut Commands,
        features: &Buffer,
        fshape: Shape2d,
        table: &Buffer,
        table_offset: usize,
        rays: usize,
        out: &Buffer,
    ) -> Result<(), VkError> {
        check_words("features", features, fshape.len())?;
        check_words("sphere table", table, table_offset + 2 * rays)?;
        check_words("swept sphere", out, fshape.channels * rays)?;
        let push = [
            fshape.channels,
            fshape.height,
            fshape.width,
            rays,
            table_offset,
        ]
        .map(|v| v as u32);
        cmds.dispatch(
            &self.sweep,
            &[features, table, out],
            &push,
            (fshape.channels * rays) as u64,
        )
    }
}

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
            conv2d: Kernel::new(d, "nn_conv2d", shaders::NN_CONV2D, 5, 13, 64)?,
            conv3d: Kernel::new(d, "nn_conv3d", shaders::NN_CONV3D, 5, 12, 64)?,
            deconv3d: Kernel::new(d, "nn_deconv3d", shaders::NN_DECONV3D, 5, 12, 64)?,
            sweep: Kernel::new(d, "nn_feature_sweep", shaders::NN_FEATURE_SWEEP, 3, 5, 64)?,
            dummy: Buffer::new(d, 1)?,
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
            .chain([mode, offset as u32, cstride as u32])
            .collect();
        cmds.dispatch(
            &self.conv2d,
            &[input, &l.weight, &l.bias, r, out],
            &push,
            os.len() as u64,
        )?;
        Ok(os)
    }

    /// Records a 3D conv (`deconv = false`) or transposed conv of `input`
    /// (`shape`) into `out`; returns the output shape.
    #[allow(clippy::too_many_arguments)]
    fn volume(
        &self,
        cmds: &mut Commands,
        l: &GpuLayer,
        input: &Buffer,
        shape: Shape3d,
        epi: GpuEpilogue<'_>,
        out: &Buffer,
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
        check_words("3D layer input", input, shape.len())?;
        check_words("3D layer output", out, os.len())?;
        let (r, mode) = epilogue(&self.dummy, epi, os.len())?;
        let push = [
            shape.channels,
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
        ]
        .map(|v| v as u32);
        let push: Vec<u32> = push.into_iter().chain([mode]).collect();
        let k = if deconv { &self.deconv3d } else { &self.conv3d };
        cmds.dispatch(
            k,
            &[input, &l.weight, &l.bias, r, out],
            &push,
            os.len() as u64,
        )?;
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
        self.volume(cmds, l, input, shape, epi, out, false)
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
        self.volume(cmds, l, input, shape, epi, out, true)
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

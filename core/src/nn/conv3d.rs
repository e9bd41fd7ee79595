//! 3D convolution of a `C × D × H × W` volume (the cost computation's
//! fusion, encoder and branch convs), with bias and an [`Epilogue`].
//!
//! PyTorch's `Conv3d` with zero padding, dilation 1: weights
//! `out × in × k × k × k`, `y[o, z, i, j] = b[o] + Σ w[o, c, t, u, v] ·
//! x[c, z·s − p + t, i·s − p + u, j·s − p + v]`. Each output row is
//! accumulated in place over every input channel and tap.

use super::conv2d::axpy_strided;
use super::epilogue::Epilogue;
use super::error::{check_len, NnError};
use super::shape::{conv_output_size, valid_range, Shape3d};

/// A 3D convolution layer over borrowed (BN-folded) weights.
#[derive(Clone, Copy, Debug)]
pub struct Conv3d<'a> {
    /// Weights `out × in × k × k × k`, row-major.
    pub weight: &'a [f32],
    /// Bias, one per output channel.
    pub bias: &'a [f32],
    /// Input channels.
    pub in_channels: usize,
    /// Output channels.
    pub out_channels: usize,
    /// Kernel size `k` (cube).
    pub kernel: usize,
    /// Stride `s` (1, or 2 at the encoder's level starts).
    pub stride: usize,
    /// Zero padding `p` on every side.
    pub padding: usize,
}

impl Conv3d<'_> {
    /// The output shape for an input of shape `input`; `Err` when the
    /// channels or weight lengths do not fit or the output would be empty.
    pub fn output_shape(&self, input: Shape3d) -> Result<Shape3d, NnError> {
        input.check()?;
        if input.channels != self.in_channels || self.out_channels == 0 {
            return Err(NnError::BadShape {
                what: "conv3d channels",
            });
        }
        let taps = self.kernel * self.kernel * self.kernel;
        check_len(
            "conv3d weight",
            self.weight.len(),
            self.out_channels * self.in_channels * taps,
        )?;
        check_len("conv3d bias", self.bias.len(), self.out_channels)?;
        let size = |n| conv_output_size(n, self.kernel, self.stride, self.padding, 1);
        Ok(Shape3d::new(
            self.out_channels,
            size(input.depth)?,
            size(input.height)?,
            size(input.width)?,
        ))
    }

    /// Computes the output channels `first .. first + out.len()/(D·H·W)`
    /// into `out` (whole output channels), then applies `epilogue` (whose
    /// residual, if any, is the whole output). Returns the whole output's
    /// shape.
    pub fn run(
        &self,
        input: &[f32],
        shape: Shape3d,
        epilogue: Epilogue<'_>,
        first: usize,
        out: &mut [f32],
    ) -> Result<Shape3d, NnError> {
        let os = self.output_shape(shape)?;
        check_len("conv3d input", input.len(), shape.len())?;
        epilogue.check(os.len())?;
        let chan = os.channel_len();
        let count = out.len() / chan;
        check_len("conv3d output", out.len(), count * chan)?;
        if first.checked_add(count).is_none_or(|end| end > os.channels) {
            return Err(NnError::BadShape {
                what: "conv3d output channels",
            });
        }
        let (k, s, p) = (self.kernel, self.stride, self.padding as isize);
        let (id, ih, iw) = (shape.depth, shape.height, shape.width);
        let taps = k * k * k;
        let in_chan = shape.channel_len();
        let in_plane = ih * iw;
        for (i, ochan) in out.chunks_exact_mut(chan).enumerate() {
            let o = first + i;
            let wo = &self.weight[o * self.in_channels * taps..(o + 1) * self.in_channels * taps];
            for (r, orow) in ochan.chunks_exact_mut(os.width).enumerate() {
                let (oz, oy) = (r / os.height, r % os.height);
                orow.iter_mut().for_each(|v| *v = self.bias[o]);
                for c in 0..self.in_channels {
                    let xin = &input[c * in_chan..(c + 1) * in_chan];
                    let wc = &wo[c * taps..(c + 1) * taps];
                    for t in 0..k {
                        let iz = (oz * s + t) as isize - p;
                        if iz < 0 || iz >= id as isize {
                            continue;
                        }
                        let xz = &xin[iz as usize * in_plane..(iz as usize + 1) * in_plane];
                        for u in 0..k {
                            let iy = (oy * s + u) as isize - p;
                            if iy < 0 || iy >= ih as isize {
                                continue;
                            }
                            let irow = &xz[iy as usize * iw..(iy as usize + 1) * iw];
                            for v in 0..k {
                                let wv = wc[(t * k + u) * k + v];
                                let off = v as isize - p;
                                let (lo, hi) = valid_range(iw, os.width, s, off);
                                axpy_strided(&mut orow[lo..hi], wv, irow, lo, s, off);
                            }
                        }
                    }
                }
            }
            epilogue.apply(ochan, o * chan);
        }
        Ok(os)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(n: usize, seed: usize) -> [f32; 1024] {
        core::array::from_fn(|i| {
            if i < n {
                (((i + seed) * 7919) % 23) as f32 / 11.0 - 1.0
            } else {
                0.0
            }
        })
    }

    #[test]
    fn matches_the_definition_at_strides_one_and_two() {
        let s = Shape3d::new(2, 4, 5, 6);
        let x = values(s.len(), 1);
        let w = values(3 * 2 * 27, 4);
        let b = [0.25, -0.5, 1.0];
        for stride in [1, 2] {
            let c = Conv3d {
                weight: &w[..3 * 2 * 27],
                bias: &b,
                in_channels: 2,
                out_channels: 3,
                kernel: 3,
                stride,
                padding: 1,
            };
            let os = c.output_shape(s).unwrap();
            let mut got = [0f32; 512];
            c.run(&x[..s.len()], s, Epilogue::Relu, 0, &mut got[..os.len()])
                .unwrap();
            let get = |c: usize, z: isize, y: isize, xx: isize| {
                if z < 0 || y < 0 || xx < 0 || z >= 4 || y >= 5 || xx >= 6 {
                    0.0
                } else {
                    x[((c * 4 + z as usize) * 5 + y as usize) * 6 + xx as usize]
                }
            };
            for o in 0..3 {
                for z in 0..os.depth {
                    for y in 0..os.height {
                        for xx in 0..os.width {
                            let mut acc = b[o];
                            for ci in 0..2 {
                                for t in 0..3 {
                                    for u in 0..3 {
                                        for v in 0..3 {
                                            let wv = w[(((o * 2 + ci) * 3 + t) * 3 + u) * 3 + v];
                                            acc += wv
                                                * get(
                                                    ci,
                                                    (z * stride + t) as isize - 1,
                                                    (y * stride + u) as isize - 1,
                                                    (xx * stride + v) as isize - 1,
                                                );
                                        }
                                    }
                                }
                            }
                            let e = ((o * os.depth + z) * os.height + y) * os.width + xx;
                            assert!(
                                (got[e] - acc.max(0.0)).abs() < 1e-5,
                                "stride {stride} at {e}"
                            );
                        }
                    }
                }
            }
        }
    }
}

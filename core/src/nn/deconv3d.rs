//! 3D transposed convolution (the decoder's deconvs: kernel 3, stride 2,
//! padding 1, output padding 1, doubling every axis), with bias and an
//! [`Epilogue`] (the level's skip added before the ReLU).
//!
//! PyTorch's `ConvTranspose3d`: weights `in × out × k × k × k`, every input
//! entry `x[c, z, i, j]` adds `w[c, o, t, u, v] · x` to output entry
//! `(z·s − p + t, i·s − p + u, j·s − p + v)` where that lies in the output.
//! Computed as a gather per output row, so that output channels are
//! independent (a caller may compute disjoint channel ranges in parallel).

use super::epilogue::Epilogue;
use super::error::{check_len, NnError};
use super::shape::{deconv_output_size, Shape3d};

/// A 3D transposed-convolution layer over borrowed (BN-folded) weights.
#[derive(Clone, Copy, Debug)]
pub struct Deconv3d<'a> {
    /// Weights `in × out × k × k × k`, row-major (PyTorch's layout).
    pub weight: &'a [f32],
    /// Bias, one per output channel.
    pub bias: &'a [f32],
    /// Input channels.
    pub in_channels: usize,
    /// Output channels.
    pub out_channels: usize,
    /// Kernel size `k` (cube).
    pub kernel: usize,
    /// Stride `s`.
    pub stride: usize,
    /// Padding `p` (cropped from the full output on every side).
    pub padding: usize,
    /// Extra output entries at the high end of every axis.
    pub output_padding: usize,
}

impl Deconv3d<'_> {
    /// The output shape for an input of shape `input`; `Err` when the
    /// channels or weight lengths do not fit.
    pub fn output_shape(&self, input: Shape3d) -> Result<Shape3d, NnError> {
        input.check()?;
        if input.channels != self.in_channels || self.out_channels == 0 {
            return Err(NnError::BadShape {
                what: "deconv3d channels",
            });
        }
        if self.output_padding >= self.stride {
            return Err(NnError::BadShape {
                what: "deconv3d output padding must be below the stride",
            });
        }
        let taps = self.kernel * self.kernel * self.kernel;
        check_len(
            "deconv3d weight",
            self.weight.len(),
            self.out_channels * self.in_channels * taps,
        )?;
        check_len("deconv3d bias", self.bias.len(), self.out_channels)?;
        let size = |n| {
            deconv_output_size(
                n,
                self.kernel,
                self.stride,
                self.padding,
                self.output_padding,
            )
        };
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
        check_len("deconv3d input", input.len(), shape.len())?;
        epilogue.check(os.len())?;
        let chan = os.channel_len();
        let count = out.len() / chan;
        check_len("deconv3d output", out.len(), count * chan)?;
        if first.checked_add(count).is_none_or(|end| end > os.channels) {
            return Err(NnError::BadShape {
                what: "deconv3d output channels",
            });
        }
        let (k, s, p) = (self.kernel, self.stride, self.padding);
        let (id, ih, iw) = (shape.depth, shape.height, shape.width);
        let taps = k * k * k;
        let in_chan = shape.channel_len();
        let in_plane = ih * iw;
        // The input index `i` feeding output `o` through tap `t`:
        // `o = i·s − p + t`, so `i = (o + p − t)/s` when that divides.
        let source = |o: usize, t: usize, n: usize| -> Option<usize> {
            let a = (o + p).checked_sub(t)?;
            (a % s == 0 && a / s < n).then_some(a / s)
        };
        for (i, ochan) in out.chunks_exact_mut(chan).enumerate() {
            let o = first + i;
            for (r, orow) in ochan.chunks_exact_mut(os.width).enumerate() {
                let (oz, oy) = (r / os.height, r % os.height);
                orow.iter_mut().for_each(|v| *v = self.bias[o]);
                for c in 0..self.in_channels {
                    let xin = &input[c * in_chan..(c + 1) * in_chan];
                    let wco = &self.weight[(c * self.out_channels + o) * taps..][..taps];
                    for t in 0..k {
                        let Some(iz) = source(oz, t, id) else {
                            continue;
                        };
                        for u in 0..k {
                            let Some(iy) = source(oy, u, ih) else {
                                continue;
                            };
                            let irow = &xin[iz * in_plane + iy * iw..][..iw];
                            for v in 0..k {
                                let wv = wco[(t * k + u) * k + v];
                                // Outputs x = ix·s − p + v for ix in 0..iw.
                                let mut ix0 = 0usize;
                                while ix0 * s + v < p {
                                    ix0 += 1;
                                }
                                for (ix, &xv) in irow.iter().enumerate().skip(ix0) {
                                    let x = ix * s + v - p;
                                    if x >= os.width {
                                        break;
                                    }
                                    orow[x] += wv * xv;
                                }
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

    /// Against the scatter definition.
    #[test]
    fn matches_the_scatter_definition() {
        let s = Shape3d::new(2, 2, 3, 4);
        let x = values(s.len(), 2);
        let w = values(2 * 3 * 27, 6);
        let b = [0.5, -1.0, 0.25];
        let d = Deconv3d {
            weight: &w[..2 * 3 * 27],
            bias: &b,
            in_channels: 2,
            out_channels: 3,
            kernel: 3,
            stride: 2,
            padding: 1,
            output_padding: 1,
        };
        let os = d.output_shape(s).unwrap();
        assert_eq!(os, Shape3d::new(3, 4, 6, 8));
        let mut want = [0f32; 3 * 4 * 6 * 8];
        for o in 0..3 {
            for e in 0..os.channel_len() {
                want[o * os.channel_len() + e] = b[o];
            }
        }
        for c in 0..2 {
            for z in 0..2 {
                for y in 0..3 {
                    for xx in 0..4 {
                        let xv = x[((c * 2 + z) * 3 + y) * 4 + xx];
                        for o in 0..3 {
                            for t in 0..3 {
                                for u in 0..3 {
                                    for v in 0..3 {
                                        let (oz, oy, ox) = (
                                            (z * 2 + t) as isize - 1,
                                            (y * 2 + u) as isize - 1,
                                            (xx * 2 + v) as isize - 1,
                                        );
                                        if oz < 0
                                            || oy < 0
                                            || ox < 0
                                            || oz >= 4
                                            || oy >= 6
                                            || ox >= 8
                                        {
                                            continue;
                                        }
                                        let wv = w[(((c * 3 + o) * 3 + t) * 3 + u) * 3 + v];
                                        want[((o * 4 + oz as usize) * 6 + oy as usize) * 8
                                            + ox as usize] += wv * xv;
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        let skip = values(os.len(), 11);
        let mut got = [0f32; 3 * 4 * 6 * 8];
        d.run(
            &x[..s.len()],
            s,
            Epilogue::AddRelu(&skip[..os.len()]),
            0,
            &mut got,
        )
        .unwrap();
        for e in 0..os.len() {
            assert!((got[e] - (want[e] + skip[e]).max(0.0)).abs() < 1e-5, "{e}");
        }
    }
}

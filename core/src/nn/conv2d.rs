//! 2D convolution of a `C × H × W` map (the unary features and the sweep's
//! transfer conv), with bias and an [`Epilogue`].
//!
//! PyTorch's `Conv2d` with zero padding: weights `out × in × k × k`,
//! `y[o, i, j] = b[o] + Σ_{c, u, v} w[o, c, u, v] · x[c, i·s − p + u·d,
//! j·s − p + v·d]` (entries outside the map are 0). Each output row is
//! accumulated in place over every input channel and tap (a contiguous
//! multiply-add over the row at stride 1), so the row stays in cache.

use super::epilogue::Epilogue;
use super::error::{check_len, NnError};
use super::shape::{conv_output_size, valid_range, Shape2d};

/// A 2D convolution layer over borrowed (BN-folded) weights.
#[derive(Clone, Copy, Debug)]
pub struct Conv2d<'a> {
    /// Weights `out × in × k × k`, row-major.
    pub weight: &'a [f32],
    /// Bias, one per output channel.
    pub bias: &'a [f32],
    /// Input channels.
    pub in_channels: usize,
    /// Output channels.
    pub out_channels: usize,
    /// Kernel size `k` (square).
    pub kernel: usize,
    /// Stride `s`.
    pub stride: usize,
    /// Zero padding `p` on every side.
    pub padding: usize,
    /// Dilation `d`.
    pub dilation: usize,
}

impl Conv2d<'_> {
    /// The output shape for an input of shape `input`; `Err` when the
    /// channels or weight lengths do not fit or the output would be empty.
    pub fn output_shape(&self, input: Shape2d) -> Result<Shape2d, NnError> {
        input.check()?;
        if input.channels != self.in_channels || self.out_channels == 0 {
            return Err(NnError::BadShape {
                what: "conv2d channels",
            });
        }
        let taps = self.kernel * self.kernel;
        check_len(
            "conv2d weight",
            self.weight.len(),
            self.out_channels * self.in_channels * taps,
        )?;
        check_len("conv2d bias", self.bias.len(), self.out_channels)?;
        let h = conv_output_size(
            input.height,
            self.kernel,
            self.stride,
            self.padding,
            self.dilation,
        )?;
        let w = conv_output_size(
            input.width,
            self.kernel,
            self.stride,
            self.padding,
            self.dilation,
        )?;
        Ok(Shape2d::new(self.out_channels, h, w))
    }

    /// Computes the output channels `first .. first + out.len()/plane` into
    /// `out` (whole output planes), then applies `epilogue` (whose residual,
    /// if any, is the whole output). Returns the whole output's shape.
    pub fn run(
        &self,
        input: &[f32],
        shape: Shape2d,
        epilogue: Epilogue<'_>,
        first: usize,
        out: &mut [f32],
    ) -> Result<Shape2d, NnError> {
        let os = self.output_shape(shape)?;
        check_len("conv2d input", input.len(), shape.len())?;
        epilogue.check(os.len())?;
        let plane = os.plane();
        let count = out.len() / plane;
        check_len("conv2d output", out.len(), count * plane)?;
        if first.checked_add(count).is_none_or(|end| end > os.channels) {
            return Err(NnError::BadShape {
                what: "conv2d output channels",
            });
        }
        let (k, s, p, d) = (self.kernel, self.stride, self.padding, self.dilation);
        let (ih, iw) = (shape.height, shape.width);
        let taps = k * k;
        let in_plane = shape.plane();
        for (i, oplane) in out.chunks_exact_mut(plane).enumerate() {
            let o = first + i;
            let wo = &self.weight[o * self.in_channels * taps..(o + 1) * self.in_channels * taps];
            for (oy, orow) in oplane.chunks_exact_mut(os.width).enumerate() {
                orow.iter_mut().for_each(|v| *v = self.bias[o]);
                for c in 0..self.in_channels {
                    let xin = &input[c * in_plane..(c + 1) * in_plane];
                    let wc = &wo[c * taps..(c + 1) * taps];
                    for u in 0..k {
                        let iy = (oy * s + u * d) as isize - p as isize;
                        if iy < 0 || iy >= ih as isize {
                            continue;
                        }
                        let irow = &xin[iy as usize * iw..(iy as usize + 1) * iw];
                        for v in 0..k {
                            let wv = wc[u * k + v];
                            let off = (v * d) as isize - p as isize;
                            let (lo, hi) = valid_range(iw, os.width, s, off);
                            axpy_strided(&mut orow[lo..hi], wv, irow, lo, s, off);
                        }
                    }
                }
            }
            epilogue.apply(oplane, o * plane);
        }
        Ok(os)
    }
}

/// `out[j] += w · row[(lo + j)·s + off]` for every `j` (all in range).
#[inline(always)]
pub(crate) fn axpy_strided(out: &mut [f32], w: f32, row: &[f32], lo: usize, s: usize, off: isize) {
    if out.is_empty() {
        return;
    }
    let start = (lo * s) as isize + off;
    let start = start as usize;
    let n = out.len();
    if s == 1 {
        out.iter_mut()
            .zip(&row[start..start + n])
            .for_each(|(o, &x)| *o += w * x);
    } else {
        out.iter_mut()
            .zip(row[start..].iter().step_by(s))
            .for_each(|(o, &x)| *o += w * x);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The definition, entry by entry.
    fn naive(c: &Conv2d<'_>, x: &[f32], s: Shape2d, os: Shape2d) -> [f32; 256] {
        let mut y = [0f32; 256];
        for o in 0..os.channels {
            for i in 0..os.height {
                for j in 0..os.width {
                    let mut acc = c.bias[o];
                    for ci in 0..s.channels {
                        for u in 0..c.kernel {
                            for v in 0..c.kernel {
                                let yy =
                                    (i * c.stride + u * c.dilation) as isize - c.padding as isize;
                                let xx =
                                    (j * c.stride + v * c.dilation) as isize - c.padding as isize;
                                if yy < 0
                                    || xx < 0
                                    || yy >= s.height as isize
                                    || xx >= s.width as isize
                                {
                                    continue;
                                }
                                let wi = ((o * s.channels + ci) * c.kernel + u) * c.kernel + v;
                                acc += c.weight[wi]
                                    * x[(ci * s.height + yy as usize) * s.width + xx as usize];
                            }
                        }
                    }
                    y[(o * os.height + i) * os.width + j] = acc;
                }
            }
        }
        y
    }

    fn values(n: usize, seed: usize) -> [f32; 512] {
        core::array::from_fn(|i| {
            if i < n {
                (((i + seed) * 7919) % 23) as f32 / 11.0 - 1.0
            } else {
                0.0
            }
        })
    }

    #[test]
    fn matches_the_definition_for_strides_paddings_and_dilations() {
        let s = Shape2d::new(2, 7, 9);
        let x = values(s.len(), 3);
        for &(k, st, p, d) in &[
            (3, 1, 1, 1),
            (5, 2, 2, 1),
            (3, 2, 1, 1),
            (3, 1, 2, 2),
            (3, 1, 3, 3),
        ] {
            let w = values(3 * 2 * k * k, 5);
            let b = [0.5, -0.25, 0.125];
            let c = Conv2d {
                weight: &w[..3 * 2 * k * k],
                bias: &b,
                in_channels: 2,
                out_channels: 3,
                kernel: k,
                stride: st,
                padding: p,
                dilation: d,
            };
            let os = c.output_shape(s).unwrap();
            let want = naive(&c, &x[..s.len()], s, os);
            let mut got = [0f32; 256];
            c.run(
                &x[..s.len()],
                s,
                Epilogue::Identity,
                0,
                &mut got[..os.len()],
            )
            .unwrap();
            for i in 0..os.len() {
                assert!(
                    (got[i] - want[i]).abs() < 1e-5,
                    "k {k} s {st} p {p} d {d}: {i}"
                );
            }
            // One channel at a time, with a residual and ReLU.
            let r = values(os.len(), 9);
            let mut one = [0f32; 256];
            let plane = os.plane();
            c.run(
                &x[..s.len()],
                s,
                Epilogue::AddRelu(&r[..os.len()]),
                1,
                &mut one[..plane],
            )
            .unwrap();
            for i in 0..plane {
                assert!((one[i] - (want[plane + i] + r[plane + i]).max(0.0)).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn rejects_bad_buffers() {
        let w = [0f32; 18];
        let b = [0f32; 2];
        let c = Conv2d {
            weight: &w,
            bias: &b,
            in_channels: 1,
            out_channels: 2,
            kernel: 3,
            stride: 1,
            padding: 1,
            dilation: 1,
        };
        let s = Shape2d::new(1, 4, 4);
        let mut out = [0f32; 32];
        assert!(c
            .run(&[0.0; 16], s, Epilogue::Identity, 0, &mut out)
            .is_ok());
        assert!(c
            .run(&[0.0; 15], s, Epilogue::Identity, 0, &mut out)
            .is_err());
        assert!(c
            .run(&[0.0; 16], s, Epilogue::Identity, 1, &mut out)
            .is_err());
        assert!(c
            .run(&[0.0; 16], s, Epilogue::AddRelu(&[0.0; 3]), 0, &mut out)
            .is_err());
        assert!(c
            .run(
                &[0.0; 16],
                Shape2d::new(2, 2, 4),
                Epilogue::Identity,
                0,
                &mut out
            )
            .is_err());
    }
}

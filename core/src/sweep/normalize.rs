//! Per-camera photometric normalisation: `(I − mean) / std` over the valid mask.
//!
//! Each camera's grey image is brought to zero mean and unit standard
//! deviation over the pixels its valid mask marks (inside the lens' field of
//! view), so that the matching cost compares cameras with different gains and
//! offsets. Pixels outside the mask become `0.0` (the mean).
//!
//! [`local_normalize`] does the same with the mean and deviation of a
//! `(2r+1)²` window around each pixel (mask-weighted), which also removes
//! vignetting and slow shading differences between the cameras.

use super::volume::{check_len, SweepError};
use crate::camera::CameraModel;
use crate::image::ImageView;
use nalgebra::Vector2;

/// Smallest standard deviation used, grey levels: a constant image is
/// divided by this rather than by zero.
pub const MIN_STD: f32 = 1.0;

/// Mean and standard deviation (grey levels) of an image over its mask.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImageStats {
    /// Mean grey level over the mask.
    pub mean: f32,
    /// Standard deviation over the mask, at least [`MIN_STD`].
    pub std: f32,
    /// Pixels in the mask.
    pub count: usize,
}

/// Marks in `mask` (`W·H` bytes, row-major) the pixels that `camera` sees:
/// `1` where the pixel unprojects to a ray within the field of view, else
/// `0`. Returns the number of valid pixels.
pub fn fov_mask<C: CameraModel>(camera: &C, mask: &mut [u8]) -> Result<usize, SweepError> {
    let size = camera.image_size();
    let (w, h) = (size.width as usize, size.height as usize);
    check_len("fov mask", mask.len(), w * h)?;
    let mut n = 0;
    for (i, m) in mask.iter_mut().enumerate() {
        let px = Vector2::new((i % w) as f64, (i / w) as f64);
        let ok = camera.unproject(&px).is_some();
        *m = u8::from(ok);
        n += usize::from(ok);
    }
    Ok(n)
}

/// Mean and standard deviation of `image` over the pixels where `mask` is
/// non-zero (`mask` is `W·H` bytes, row-major). Accumulates in `f64`.
pub fn image_stats(image: &ImageView<'_>, mask: &[u8]) -> Result<ImageStats, SweepError> {
    let (w, h) = (image.width(), image.height());
    check_len("mask", mask.len(), w * h)?;
    let (mut s, mut s2, mut n) = (0f64, 0f64, 0usize);
    for y in 0..h {
        let row = image
            .row(y)
            .ok_or(SweepError::Range { what: "image rows" })?;
        for (&v, &m) in row.iter().zip(&mask[y * w..(y + 1) * w]) {
            if m != 0 {
                let v = f64::from(v);
                s += v;
                s2 += v * v;
                n += 1;
            }
        }
    }
    if n == 0 {
        return Ok(ImageStats {
            mean: 0.0,
            std: MIN_STD,
            count: 0,
        });
    }
    let mean = s / n as f64;
    let var = (s2 / n as f64 - mean * mean).max(0.0);
    Ok(ImageStats {
        mean: mean as f32,
        std: (libm::sqrt(var) as f32).max(MIN_STD),
        count: n,
    })
}

/// Writes `(I − mean)/std` into `out` (`W·H` floats, row-major) where the
/// mask is set, `0.0` elsewhere.
pub fn normalize_image(
    image: &ImageView<'_>,
    mask: &[u8],
    stats: &ImageStats,
    out: &mut [f32],
) -> Result<(), SweepError> {
    let (w, h) = (image.width(), image.height());
    check_len("mask", mask.len(), w * h)?;
    check_len("normalised image", out.len(), w * h)?;
    if !(stats.std > 0.0 && stats.mean.is_finite() && stats.std.is_finite()) {
        return Err(SweepError::BadParameter {
            what: "image stats",
        });
    }
    let inv = 1.0 / stats.std;
    for y in 0..h {
        let row = image
            .row(y)
            .ok_or(SweepError::Range { what: "image rows" })?;
        let o = &mut out[y * w..(y + 1) * w];
        let m = &mask[y * w..(y + 1) * w];
        for ((o, &v), &m) in o.iter_mut().zip(row).zip(m) {
            *o = if m != 0 {
                (f32::from(v) - stats.mean) * inv
            } else {
                0.0
            };
        }
    }
    Ok(())
}

/// Parameters of the normalisation stage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NormalizeParams {
    /// Radius `r` of the local window (pixels of the fisheye image, window
    /// `(2r+1)²`); `0` normalises by the whole image's mean and deviation.
    pub local_radius: usize,
    /// Smallest local deviation used (grey levels): flat, noisy regions are
    /// divided by this instead of amplifying their noise to unit variance.
    pub local_min_std: f32,
    /// Passes of the `[1, 2, 1]/4` binomial blur ([`binomial_blur`]) over
    /// the normalised image before it is warped (anti-aliasing: the fisheye
    /// images hold about two pixels per sweep ray); `0` = none.
    pub prefilter: usize,
}

/// Most blur passes [`NormalizeParams::check`] accepts (16 passes: a
/// Gaussian of variance 8 px² per axis, far more than any sweep wants).
pub const MAX_PREFILTER: usize = 16;

/// Largest local window radius [`NormalizeParams::check`] accepts (pixels).
pub const MAX_LOCAL_RADIUS: usize = 256;

impl NormalizeParams {
    /// `Err` unless `prefilter ≤ MAX_PREFILTER`, `local_radius ≤
    /// MAX_LOCAL_RADIUS` and `local_min_std` is finite and positive.
    pub fn check(&self) -> Result<(), SweepError> {
        if self.prefilter > MAX_PREFILTER {
            return Err(SweepError::BadParameter {
                what: "normalize.prefilter",
            });
        }
        if self.local_radius > MAX_LOCAL_RADIUS {
            return Err(SweepError::BadParameter {
                what: "normalize.local_radius",
            });
        }
        if !(self.local_min_std > 0.0 && self.local_min_std.is_finite()) {
            return Err(SweepError::BadParameter {
                what: "normalize.local_min_std",
            });
        }
        Ok(())
    }
}

impl Default for NormalizeParams {
    /// Local `27 × 27` windows (`r = 13`), a deviation floor of 1 grey
    /// level and two blur passes (measured in `docs/depth.md`). Mean E on `omnislam sim --frames 3 --seed 1`,
    /// first two frames each, urban / indoor / things: the former
    /// `r = 7`, floor 4: 0.42 / 3.70 / 2.44 %; floor 1: 0.34 / 2.76 /
    /// 2.44 % (a floor of 0.5 changes nothing: camera noise keeps every
    /// local deviation above 1); floor 1 with `r = 11`: 0.39 / 1.98 /
    /// 2.38 %; **`r = 13`: 0.42 / 1.75 / 2.44 %**; `r = 15`: 0.44 / 1.63 /
    /// 2.50 %; `r = 21`: — / 1.60 / 2.73 %. The weakly textured ceiling of
    /// `indoor` needs its faint texture amplified over a window wide
    /// enough to hold some of it; wider windows blur small objects' contrast
    /// (things). Prefilter passes at the former `r = 7`, floor 4: `0`:
    /// 0.47 / 4.17 / 2.57 %; `1`: 0.41 / 3.92 / 2.44 %; `2`: 0.42 / 3.70 /
    /// 2.44 %; four passes with floor 1: — / 2.51 / 2.53 %.
    fn default() -> Self {
        Self {
            local_radius: 13,
            local_min_std: 1.0,
            prefilter: 2,
        }
    }
}

/// Floats of scratch [`local_normalize`] needs for a `w × h` image: `5·w·h`.
pub const LOCAL_SCRATCH_PER_PIXEL: usize = 5;

/// Local normalisation: `out = (I − μ)/max(σ, min_std)` where `μ`, `σ` are
/// the mask-weighted mean and deviation over the `(2r+1)²` window around the
/// pixel (box means of `m·I`, `m·I²` and `m`: [`super::cost::box_filter_x`],
/// wrapping at the image's left/right edge, which only meets the black
/// border of a fisheye image, then [`super::cost::box_filter_y`]); `0.0`
/// outside the mask. `scratch` holds [`LOCAL_SCRATCH_PER_PIXEL`]`·w·h` floats.
pub fn local_normalize(
    image: &ImageView<'_>,
    mask: &[u8],
    radius: usize,
    min_std: f32,
    scratch: &mut [f32],
    out: &mut [f32],
) -> Result<(), SweepError> {
    use super::cost::{box_filter_x, box_filter_y};
    if !(min_std > 0.0 && min_std.is_finite()) {
        return Err(SweepError::BadParameter { what: "min_std" });
    }
    let (w, h) = (image.width(), image.height());
    let n = w * h;
    check_len("mask", mask.len(), n)?;
    check_len("normalised image", out.len(), n)?;
    if scratch.len() < LOCAL_SCRATCH_PER_PIXEL * n {
        return Err(SweepError::BufferSize {
            what: "normalisation scratch",
            needed: LOCAL_SCRATCH_PER_PIXEL * n,
            got: scratch.len(),
        });
    }
    let (s1, rest) = scratch.split_at_mut(n);
    let (s2, rest) = rest.split_at_mut(n);
    let (sm, rest) = rest.split_at_mut(n);
    let (tmp, rest) = rest.split_at_mut(n);
    let tmp2 = &mut rest[..n];
    for y in 0..h {
        let row = image
            .row(y)
            .ok_or(SweepError::Range { what: "image rows" })?;
        for (x, &px) in row.iter().enumerate().take(w) {
            let i = y * w + x;
            [s1[i], s2[i], sm[i]] = local_planes(px, mask[i] != 0);
        }
    }
    for buf in [&mut *s1, &mut *s2, &mut *sm] {
        box_filter_x(buf, w, radius, tmp)?;
        box_filter_y(tmp, w, h, radius, tmp2)?;
        buf.copy_from_slice(tmp2);
    }
    for y in 0..h {
        let row = image
            .row(y)
            .ok_or(SweepError::Range { what: "image rows" })?;
        for (x, &px) in row.iter().enumerate().take(w) {
            let i = y * w + x;
            out[i] = local_value(f32::from(px), mask[i] != 0, s1[i], s2[i], sm[i], min_std);
        }
    }
    Ok(())
}

/// What one pixel contributes to the window sums of [`local_normalize`]:
/// `[m·I, (m·I)², m]` with `m` 1 inside the mask, 0 outside (the planes
/// the GPU kernel box-filters, in the same arithmetic).
#[inline]
pub fn local_planes(px: u8, valid: bool) -> [f32; 3] {
    let m = if valid { 1.0 } else { 0.0 };
    let v = f32::from(px) * m;
    [v, v * v, m]
}

/// One pixel of [`local_normalize`] from the window means of `m·I`, `m·I²`
/// and `m` (the GPU kernel's arithmetic).
#[inline]
pub fn local_value(v: f32, valid: bool, b1: f32, b2: f32, bm: f32, min_std: f32) -> f32 {
    if !valid || !(bm > 0.0) {
        return 0.0;
    }
    let mean = b1 / bm;
    let var = (b2 / bm - mean * mean).max(0.0);
    (v - mean) / libm::sqrtf(var).max(min_std)
}

/// `passes` times the separable `[1, 2, 1]/4` blur of the `w × h`
/// row-major `image` in place: first along rows, then along columns, each
/// with the border pixel repeated (`out[0] = (3·v₀ + v₁)/4`, in this order
/// of sums: `(v[x−1] + 2·v[x] + v[x+1]) · 0.25`). `scratch` holds `w·h`
/// floats. One pass is a Gaussian of variance ½ px² per axis.
pub fn binomial_blur(
    image: &mut [f32],
    w: usize,
    h: usize,
    passes: usize,
    scratch: &mut [f32],
) -> Result<(), SweepError> {
    if w == 0 || h == 0 {
        return Err(SweepError::BadDims);
    }
    check_len("blurred image", image.len(), w * h)?;
    if scratch.len() < w * h {
        return Err(SweepError::BufferSize {
            what: "blur scratch",
            needed: w * h,
            got: scratch.len(),
        });
    }
    let tmp = &mut scratch[..w * h];
    for _ in 0..passes {
        for (row, orow) in image.chunks_exact(w).zip(tmp.chunks_exact_mut(w)) {
            for x in 0..w {
                let l = row[x.saturating_sub(1)];
                let r = row[(x + 1).min(w - 1)];
                orow[x] = (l + 2.0 * row[x] + r) * 0.25;
            }
        }
        for y in 0..h {
            let (u, d) = (y.saturating_sub(1), (y + 1).min(h - 1));
            for x in 0..w {
                image[y * w + x] = (tmp[u * w + x] + 2.0 * tmp[y * w + x] + tmp[d * w + x]) * 0.25;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameters_out_of_range_are_refused() {
        assert!(NormalizeParams::default().check().is_ok());
        let bad = [
            NormalizeParams {
                prefilter: MAX_PREFILTER + 1,
                ..NormalizeParams::default()
            },
            NormalizeParams {
                local_radius: MAX_LOCAL_RADIUS + 1,
                ..NormalizeParams::default()
            },
            NormalizeParams {
                local_min_std: f32::NAN,
                ..NormalizeParams::default()
            },
            NormalizeParams {
                local_min_std: 0.0,
                ..NormalizeParams::default()
            },
        ];
        for p in bad {
            assert!(
                matches!(p.check(), Err(SweepError::BadParameter { .. })),
                "{p:?}"
            );
        }
    }

    #[test]
    fn zero_mean_unit_std_over_mask() {
        let data: [u8; 8] = [10, 20, 30, 40, 200, 200, 200, 200];
        let mask = [1u8, 1, 1, 1, 0, 0, 0, 0];
        let img = ImageView::packed(&data, 4, 2).unwrap();
        let st = image_stats(&img, &mask).unwrap();
        assert!((st.mean - 25.0).abs() < 1e-5);
        assert!((st.std - 125f32.sqrt()).abs() < 1e-4);
        let mut out = [9f32; 8];
        normalize_image(&img, &mask, &st, &mut out).unwrap();
        let m: f32 = out[..4].iter().sum::<f32>() / 4.0;
        let v: f32 = out[..4].iter().map(|x| (x - m) * (x - m)).sum::<f32>() / 4.0;
        assert!(m.abs() < 1e-6 && (v - 1.0).abs() < 1e-5);
        assert!(out[4..].iter().all(|&x| x == 0.0));
    }

    #[test]
    fn local_removes_gain_and_offset() {
        // Two images of one texture, the second with gain 1.5 and offset 20:
        // the same local normalisation inside the mask.
        let (w, h) = (24usize, 20usize);
        let a: [u8; 480] = core::array::from_fn(|i| ((i * 37 + (i / 24) * 11) % 100) as u8);
        let b: [u8; 480] = core::array::from_fn(|i| (f32::from(a[i]) * 1.5 + 20.0) as u8);
        let mut mask = [1u8; 480];
        mask[..24].iter_mut().for_each(|m| *m = 0);
        let (va, vb) = (
            ImageView::packed(&a, w, h).unwrap(),
            ImageView::packed(&b, w, h).unwrap(),
        );
        let mut scratch = [0f32; 5 * 480];
        let (mut oa, mut ob) = ([0f32; 480], [0f32; 480]);
        local_normalize(&va, &mask, 2, 1.0, &mut scratch, &mut oa).unwrap();
        local_normalize(&vb, &mask, 2, 1.0, &mut scratch, &mut ob).unwrap();
        for i in 24..480 {
            assert!((oa[i] - ob[i]).abs() < 0.05, "{i}: {} vs {}", oa[i], ob[i]);
        }
        assert!(oa[..24].iter().all(|&v| v == 0.0));
        assert!(local_normalize(&va, &mask, 2, 1.0, &mut scratch[..100], &mut oa).is_err());
    }

    #[test]
    fn binomial_blur_keeps_constants_and_spreads_a_spike() {
        let mut img = [0f32; 20];
        img[7] = 16.0; // (x 2, y 1) of 5 × 4
        let mut scratch = [0f32; 20];
        binomial_blur(&mut img, 5, 4, 1, &mut scratch).unwrap();
        assert_eq!(img[7], 4.0);
        assert_eq!(img[6], 2.0);
        assert_eq!(img[2], 2.0);
        assert_eq!(img[1], 1.0);
        assert!((img.iter().sum::<f32>() - 16.0).abs() < 1e-5);
        let mut c = [3f32; 20];
        binomial_blur(&mut c, 5, 4, 2, &mut scratch).unwrap();
        assert!(c.iter().all(|&v| v == 3.0));
        assert!(binomial_blur(&mut c, 5, 4, 1, &mut scratch[..10]).is_err());
    }

    #[test]
    fn constant_image_and_bad_sizes() {
        let data = [7u8; 6];
        let img = ImageView::packed(&data, 3, 2).unwrap();
        let st = image_stats(&img, &[1; 6]).unwrap();
        assert_eq!(st.std, MIN_STD);
        assert!(image_stats(&img, &[1; 5]).is_err());
        let mut out = [0f32; 5];
        assert!(normalize_image(&img, &[1; 6], &st, &mut out).is_err());
    }
}

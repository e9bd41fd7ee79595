//! The resampling table from a fisheye image to its hybrid image, and the
//! warp that applies it.
//!
//! The table is built once per camera: for every hybrid pixel, its bearing
//! ([`HybridProjection::pixel_to_bearing`]) is projected by the camera model
//! into the fisheye image. What the warp then needs per pixel is only the
//! top-left pixel of the 2 × 2 bilinear neighbourhood and the two fractions,
//! so an entry stores exactly that in integers: `(col, row)` as `u16`, the
//! fractions in [`WEIGHT_BITS`] = 7-bit fixed point (`0 … 128`, a 1/256 px
//! position error at most) and the pixel's mask byte. The warp is then one
//! 8-byte load, four byte loads, six integer multiply-adds and a shift per
//! pixel, without a branch on validity: no float, no division, no camera
//! model in the frame loop. That costs 8 bytes of table per pixel (5.2 MB
//! for the default 840 × 768 image). Storing `(col, row)` rather than a flat
//! index lets one table serve any row stride of the fisheye buffer.

use super::error::HybridError;
use super::projection::HybridProjection;
use crate::camera::CameraModel;
use crate::image::ImageView;
use nalgebra::Vector2;

/// Fraction bits of the bilinear weights in a [`LutEntry`]: positions are
/// rounded to 1/128 of a fisheye pixel.
pub const WEIGHT_BITS: u32 = 7;

/// Weight of a whole pixel, `2^WEIGHT_BITS`.
const ONE: u32 = 1 << WEIGHT_BITS;

/// Rounding offset of the two-stage interpolation (`½` of `ONE²`).
const HALF: u32 = 1 << (2 * WEIGHT_BITS - 1);

/// Value of a valid pixel in the warp's mask (invalid pixels are 0).
pub const MASK_VALID: u8 = 255;

/// Largest fisheye side a table can address (`u16` columns and rows).
const MAX_SOURCE_SIDE: usize = u16::MAX as usize;

/// One hybrid pixel's source in the fisheye image: the top-left pixel
/// `(col, row)` of its bilinear 2 × 2 neighbourhood, the fractions towards
/// the right and bottom neighbours in `WEIGHT_BITS` fixed point, and the
/// pixel's mask byte ([`MASK_VALID`], or 0 for no source: such an entry
/// samples pixel `(0, 0)` and is masked to 0, so the warp has no branch on
/// it). 8 bytes, loaded at once. Only [`HybridLut::build`] makes valid
/// entries, so a table always fits the fisheye size it was built for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(C, align(8))]
pub struct LutEntry {
    col: u16,
    row: u16,
    frac_col: u8,
    frac_row: u8,
    mask: u8,
}

impl LutEntry {
    /// An entry without a source: what a table slice may be filled with
    /// before [`HybridLut::build`] (which overwrites every entry it uses).
    pub const INVALID: Self = Self {
        col: 0,
        row: 0,
        frac_col: 0,
        frac_row: 0,
        mask: 0,
    };

    /// `true` when the entry samples the fisheye image.
    pub fn is_valid(&self) -> bool {
        self.mask != 0
    }

    /// The fisheye position `(col, row)` this entry samples (pixels, as
    /// rounded to 1/128 px), or `None` for an entry without a source.
    pub fn source(&self) -> Option<Vector2<f32>> {
        self.is_valid().then(|| {
            let one = ONE as f32;
            Vector2::new(
                f32::from(self.col) + f32::from(self.frac_col) / one,
                f32::from(self.row) + f32::from(self.frac_row) / one,
            )
        })
    }

    /// The entry sampling the fisheye position `px` of a `width × height`
    /// image (`width, height ≥ 2`). Positions in the outer half pixel are
    /// clamped onto the outermost pixel centres (clamp-to-edge).
    fn at(px: &Vector2<f64>, width: usize, height: usize) -> Self {
        let (col, frac_col) = split(px.x, width);
        let (row, frac_row) = split(px.y, height);
        Self {
            col,
            row,
            frac_col,
            frac_row,
            mask: MASK_VALID,
        }
    }

    /// Bilinear sample of `data` (rows `stride` bytes apart) at this entry,
    /// and its mask value: `(value, MASK_VALID)`, or `(0, 0)` for an entry
    /// without a source (or, for a table not built for this image, a
    /// neighbourhood outside `data`).
    #[inline(always)]
    fn sample(self, data: &[u8], stride: usize) -> (u8, u8) {
        let i = usize::from(self.row) * stride + usize::from(self.col);
        // One bounds check for the whole 2 × 2 neighbourhood: the four reads
        // below are then provably inside `window` (length `stride + 2`).
        let Some(window) = data.get(i..i + stride + 2) else {
            return (0, 0);
        };
        let (Some(&p00), Some(&p01), Some(&p10), Some(&p11)) = (
            window.first(),
            window.get(1),
            window.get(stride),
            window.get(stride + 1),
        ) else {
            return (0, 0);
        };
        let (fc, fr) = (u32::from(self.frac_col), u32::from(self.frac_row));
        let top = u32::from(p00) * (ONE - fc) + u32::from(p01) * fc;
        let bottom = u32::from(p10) * (ONE - fc) + u32::from(p11) * fc;
        // ≤ 255·ONE², so the sum fits u32 and the result fits u8.
        let value = ((top * (ONE - fr) + bottom * fr + HALF) >> (2 * WEIGHT_BITS)) as u8;
        (value & self.mask, self.mask)
    }
}

impl Default for LutEntry {
    /// [`LutEntry::INVALID`].
    fn default() -> Self {
        Self::INVALID
    }
}

/// The top-left index (`≤ n − 2`) and fixed-point fraction of the position
/// `x` along a side of `n ≥ 2` pixels, clamped onto `[0, n − 1]`.
fn split(x: f64, n: usize) -> (u16, u8) {
    let last = (n - 1) as f64;
    let x = x.clamp(0.0, last);
    let i = (libm::floor(x) as usize).min(n - 2);
    let frac = libm::round((x - i as f64) * f64::from(ONE)) as u8;
    (i as u16, frac)
}

/// The resampling table of one camera into its hybrid image (one
/// [`LutEntry`] per hybrid pixel, row-major), in a slice the caller lends.
#[derive(Clone, Copy, Debug)]
pub struct HybridLut<'a> {
    entries: &'a [LutEntry],
    width: usize,
    height: usize,
    source: (usize, usize),
    valid: usize,
}

impl<'a> HybridLut<'a> {
    /// Builds the table of `camera` (any [`CameraModel`], e.g.
    /// [`crate::camera::Camera`]) for `projection` into `storage` (at least
    /// [`HybridProjection::pixel_count`] entries; the first that many are
    /// overwritten). Each hybrid pixel samples the fisheye at
    /// `camera.project(bearing)`; it has no source where the camera does not
    /// see its bearing, and, when `invalid` is given (a mask of the fisheye's
    /// size, **non-zero where a pixel is not to be used**, as OmniMVS'
    /// `invalid_mask`: the vehicle, the rig), where any pixel of its 2 × 2
    /// neighbourhood is masked.
    ///
    /// Errors: a short `storage`, a camera image narrower or shorter than 2
    /// pixels or wider or taller than 65535, or an `invalid` mask of another
    /// size than the camera's image.
    pub fn build<C: CameraModel>(
        projection: &HybridProjection,
        camera: &C,
        invalid: Option<&ImageView<'_>>,
        storage: &'a mut [LutEntry],
    ) -> Result<Self, HybridError> {
        let size = camera.image_size();
        let (sw, sh) = (size.width as usize, size.height as usize);
        if !(2..=MAX_SOURCE_SIDE).contains(&sw) || !(2..=MAX_SOURCE_SIDE).contains(&sh) {
            return Err(HybridError::OutOfRange {
                field: "camera image size",
                expected: "2 to 65535 pixels per side",
            });
        }
        if let Some(m) = invalid {
            if (m.width(), m.height()) != (sw, sh) {
                return Err(HybridError::SourceSizeMismatch {
                    expected: (sw, sh),
                    got: (m.width(), m.height()),
                });
            }
        }
        let n = projection.pixel_count();
        let got = storage.len();
        let table: &'a mut [LutEntry] =
            storage.get_mut(..n).ok_or(HybridError::BufferTooSmall {
                buffer: "table",
                needed: n,
                got,
            })?;
        let width = projection.params().width as usize;
        let masked = |e: &LutEntry| match invalid {
            None => false,
            Some(m) => {
                let (c, r) = (usize::from(e.col), usize::from(e.row));
                [(c, r), (c + 1, r), (c, r + 1), (c + 1, r + 1)]
                    .iter()
                    .any(|&(c, r)| m.get(c, r) != Some(0))
            }
        };
        let mut valid = 0;
        for (row, entries) in table.chunks_exact_mut(width).enumerate() {
            for (col, entry) in entries.iter_mut().enumerate() {
                *entry = projection
                    .pixel_to_bearing(col as f64, row as f64)
                    .and_then(|bearing| camera.project(&bearing))
                    .map(|px| LutEntry::at(&px, sw, sh))
                    .filter(|e| !masked(e))
                    .unwrap_or(LutEntry::INVALID);
                valid += usize::from(entry.is_valid());
            }
        }
        Ok(Self {
            entries: table,
            width,
            height: projection.params().height as usize,
            source: (sw, sh),
            valid,
        })
    }

    /// Hybrid image width, pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Hybrid image height, pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Fisheye image size `(width, height)` the table samples, pixels.
    pub fn source_size(&self) -> (usize, usize) {
        self.source
    }

    /// Number of hybrid pixels with a source.
    pub fn valid_count(&self) -> usize {
        self.valid
    }

    /// The entries, row-major (`width × height`).
    pub fn entries(&self) -> &'a [LutEntry] {
        self.entries
    }

    /// The entry of hybrid pixel `(col, row)`, or `None` outside the image.
    pub fn entry(&self, col: usize, row: usize) -> Option<LutEntry> {
        if col >= self.width {
            return None;
        }
        self.entries.get(row * self.width + col).copied()
    }

    /// Writes the validity mask (packed rows, `width × height` bytes from the
    /// start of `mask`): [`MASK_VALID`] where a hybrid pixel has a source, 0
    /// where not. The same mask [`Self::warp`] writes, without an image: it
    /// never changes for a camera, so callers may compute it once.
    pub fn write_mask(&self, mask: &mut [u8]) -> Result<(), HybridError> {
        let mask = Self::target(mask, self.entries.len(), "mask")?;
        for (m, e) in mask.iter_mut().zip(self.entries) {
            *m = if e.is_valid() { MASK_VALID } else { 0 };
        }
        Ok(())
    }

    /// Resamples the fisheye image `fisheye` (the size the table was built
    /// for, any row stride) into `out` (packed rows, `width × height` bytes
    /// from its start): bilinear, in integer arithmetic, rounded to the
    /// nearest grey level. Pixels without a source get 0 in `out` and 0 in
    /// `mask`, the others [`MASK_VALID`] in `mask`, so that feature detection
    /// can skip what the lens does not see.
    pub fn warp(
        &self,
        fisheye: &ImageView<'_>,
        out: &mut [u8],
        mask: &mut [u8],
    ) -> Result<(), HybridError> {
        let got = (fisheye.width(), fisheye.height());
        if got != self.source {
            return Err(HybridError::SourceSizeMismatch {
                expected: self.source,
                got,
            });
        }
        let n = self.entries.len();
        let out = Self::target(out, n, "hybrid image")?;
        let mask = Self::target(mask, n, "mask")?;
        let (data, stride) = (fisheye.data(), fisheye.stride());
        for ((e, o), m) in self.entries.iter().zip(out).zip(mask) {
            (*o, *m) = e.sample(data, stride);
        }
        Ok(())
    }

    /// The first `n` bytes of `buf`, or the error naming `buffer`.
    fn target<'b>(
        buf: &'b mut [u8],
        n: usize,
        buffer: &'static str,
    ) -> Result<&'b mut [u8], HybridError> {
        let got = buf.len();
        buf.get_mut(..n).ok_or(HybridError::BufferTooSmall {
            buffer,
            needed: n,
            got,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::projection::HybridParams;
    use super::*;
    use crate::camera::{Camera, ImageSize, Ocam};
    use nalgebra::Vector3;

    extern crate std;
    use std::vec;
    use std::vec::Vec;

    /// The built-in rig's lens: an OCam fit of an equidistant 220° lens,
    /// 190 px/rad, on an 800 × 768 sensor.
    pub(crate) fn default_lens() -> Camera {
        Camera::Ocam(crate::camera::builtin_lens().unwrap())
    }

    /// A smooth grey level as a function of the direction only (unit bearing).
    fn shade(b: &Vector3<f64>) -> f64 {
        127.5 + 90.0 * libm::sin(2.5 * b.x + 1.3 * b.y) * libm::cos(1.7 * b.z)
    }

    /// The lens' view of a world painted by `shade`: every fisheye pixel the
    /// lens sees gets the shade of its bearing, the rest 0.
    fn render_fisheye(cam: &Camera) -> Vec<u8> {
        let size = cam.image_size();
        let (w, h) = (size.width as usize, size.height as usize);
        let mut img = vec![0u8; w * h];
        for row in 0..h {
            for col in 0..w {
                if let Some(b) = cam.unproject(&Vector2::new(col as f64, row as f64)) {
                    img[row * w + col] = libm::round(shade(&b)) as u8;
                }
            }
        }
        img
    }

    fn build<'a>(
        proj: &HybridProjection,
        cam: &Camera,
        storage: &'a mut Vec<LutEntry>,
    ) -> HybridLut<'a> {
        *storage = vec![LutEntry::INVALID; proj.pixel_count()];
        HybridLut::build(proj, cam, None, storage).unwrap()
    }

    #[test]
    fn warp_reproduces_an_analytic_scene() {
        let cam = default_lens();
        let fisheye = render_fisheye(&cam);
        let view = ImageView::packed(&fisheye, 800, 768).unwrap();
        let proj = HybridProjection::new(HybridParams::default()).unwrap();
        let mut storage = Vec::new();
        let lut = build(&proj, &cam, &mut storage);
        let n = proj.pixel_count();
        let (mut out, mut mask) = (vec![0u8; n], vec![0u8; n]);
        lut.warp(&view, &mut out, &mut mask).unwrap();
        let (mut worst, mut sum, mut worst_ref) = (0.0_f64, 0.0, 0.0_f64);
        for row in 0..lut.height() {
            for col in 0..lut.width() {
                let i = row * lut.width() + col;
                assert_eq!(mask[i], MASK_VALID, "default image lies inside the lens");
                let b = proj.pixel_to_bearing(col as f64, row as f64).unwrap();
                let err = (f64::from(out[i]) - shade(&b)).abs();
                worst = worst.max(err);
                sum += err;
                // The float bilinear sample at the exact projection.
                let px = cam.project(&b).unwrap();
                let r = view.bilinear(px.x as f32, px.y as f32).unwrap();
                worst_ref = worst_ref.max((f64::from(out[i]) - f64::from(r)).abs());
            }
        }
        let mean = sum / n as f64;
        assert!(worst <= 1.5, "worst {worst} grey levels");
        assert!(mean <= 0.5, "mean {mean} grey levels");
        assert!(worst_ref <= 1.0, "worst against float bilinear {worst_ref}");
    }

    #[test]
    fn defaults_see_the_whole_hybrid_image_over_more_than_190_degrees() {
        let cam = default_lens();
        let proj = HybridProjection::new(HybridParams::default()).unwrap();
        let mut storage = Vec::new();
        let lut = build(&proj, &cam, &mut storage);
        assert_eq!(lut.valid_count(), proj.pixel_count());
        // Horizon row: the azimuths of the outermost valid columns.
        let row = 383;
        let cols: Vec<usize> = (0..lut.width())
            .filter(|&c| lut.entry(c, row).unwrap().is_valid())
            .collect();
        let az = |c: usize| {
            let b = proj.pixel_to_bearing(c as f64, row as f64).unwrap();
            libm::atan2(b.x, b.z).to_degrees()
        };
        let span = az(*cols.last().unwrap()) - az(cols[0]);
        assert!(span >= 190.0, "horizon covered over {span}°");
    }

    #[test]
    fn mask_marks_exactly_what_the_lens_does_not_see() {
        // 1100 px at 190 px/unit reach ±130°, beyond the lens' ±110°.
        let cam = default_lens();
        let proj =
            HybridProjection::new(HybridParams::centred(1100, 500, 190.0, 30f64.to_radians()))
                .unwrap();
        let mut storage = Vec::new();
        let lut = build(&proj, &cam, &mut storage);
        let n = proj.pixel_count();
        let fisheye = render_fisheye(&cam);
        let view = ImageView::packed(&fisheye, 800, 768).unwrap();
        let (mut out, mut mask, mut static_mask) = (vec![7u8; n], vec![7u8; n], vec![7u8; n]);
        lut.warp(&view, &mut out, &mut mask).unwrap();
        lut.write_mask(&mut static_mask).unwrap();
        assert_eq!(mask, static_mask);
        let mut seen = 0;
        for row in 0..lut.height() {
            for col in 0..lut.width() {
                let i = row * lut.width() + col;
                let b = proj.pixel_to_bearing(col as f64, row as f64).unwrap();
                let visible = cam.project(&b).is_some();
                assert_eq!(mask[i] == MASK_VALID, visible, "({col}, {row})");
                assert!(mask[i] == MASK_VALID || (mask[i] == 0 && out[i] == 0));
                seen += usize::from(visible);
            }
        }
        assert_eq!(seen, lut.valid_count());
        assert!(seen > n / 2 && seen < n, "{seen} of {n} visible");
    }

    #[test]
    fn an_invalid_pixel_mask_removes_what_it_covers() {
        let cam = default_lens();
        let proj = HybridProjection::new(HybridParams::default()).unwrap();
        // Mask the fisheye's bottom quarter (non-zero = invalid).
        let mut invalid = vec![0u8; 800 * 768];
        invalid[576 * 800..].fill(1);
        let invalid = ImageView::packed(&invalid, 800, 768).unwrap();
        let mut storage = vec![LutEntry::INVALID; proj.pixel_count()];
        let lut = HybridLut::build(&proj, &cam, Some(&invalid), &mut storage).unwrap();
        let mut masked = 0;
        for row in 0..lut.height() {
            for col in 0..lut.width() {
                let e = lut.entry(col, row).unwrap();
                let b = proj.pixel_to_bearing(col as f64, row as f64).unwrap();
                let px = cam.project(&b).unwrap();
                // Neighbourhood rows floor(y) and floor(y) + 1 must be < 576.
                let clear = libm::floor(px.y) + 1.0 < 576.0;
                assert_eq!(e.is_valid(), clear, "({col}, {row}) at {px:?}");
                masked += usize::from(!clear);
            }
        }
        assert!(masked > 1000);
    }

    #[test]
    fn entries_sample_the_projected_position_and_any_stride_works() {
        let cam = default_lens();
        let proj = HybridProjection::new(HybridParams::default()).unwrap();
        let mut storage = Vec::new();
        let lut = build(&proj, &cam, &mut storage);
        for (col, row) in [(0, 0), (419, 383), (839, 767), (123, 456), (700, 20)] {
            let b = proj.pixel_to_bearing(col as f64, row as f64).unwrap();
            let px = cam.project(&b).unwrap();
            let src = lut.entry(col, row).unwrap().source().unwrap();
            assert!((f64::from(src.x) - px.x).abs() <= 0.5 / 128.0 + 1e-6);
            assert!((f64::from(src.y) - px.y).abs() <= 0.5 / 128.0 + 1e-6);
        }
        assert!(lut.entry(840, 0).is_none());
        assert!(LutEntry::INVALID.source().is_none());
        // The same image in a strided buffer warps to the same result.
        let fisheye = render_fisheye(&cam);
        let stride = 813;
        let mut padded = vec![99u8; stride * 768];
        for r in 0..768 {
            padded[r * stride..r * stride + 800].copy_from_slice(&fisheye[r * 800..(r + 1) * 800]);
        }
        let n = proj.pixel_count();
        let (mut a, mut b, mut m) = (vec![0u8; n], vec![0u8; n], vec![0u8; n]);
        let packed = ImageView::packed(&fisheye, 800, 768).unwrap();
        let strided = ImageView::new(&padded, 800, 768, stride).unwrap();
        lut.warp(&packed, &mut a, &mut m).unwrap();
        lut.warp(&strided, &mut b, &mut m).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn fixed_point_bilinear_matches_the_float_formula() {
        // A 2×2 image: every fraction at every corner combination.
        let data = [10u8, 250, 0, 77];
        for fc in 0..=128u8 {
            for fr in [0u8, 1, 33, 64, 127, 128] {
                let e = LutEntry {
                    col: 0,
                    row: 0,
                    frac_col: fc,
                    frac_row: fr,
                    mask: MASK_VALID,
                };
                let (x, y) = (f64::from(fc) / 128.0, f64::from(fr) / 128.0);
                let top = 10.0 * (1.0 - x) + 250.0 * x;
                let bottom = 0.0 * (1.0 - x) + 77.0 * x;
                let expect = top * (1.0 - y) + bottom * y;
                let (v, m) = e.sample(&data, 2);
                assert_eq!(m, MASK_VALID);
                let got = f64::from(v);
                assert!(
                    (got - expect).abs() <= 0.5 + 1e-9,
                    "{fc} {fr}: {got} {expect}"
                );
            }
        }
        // A neighbourhood outside the buffer is no sample, not a panic.
        let far = LutEntry {
            col: 1,
            row: 1,
            frac_col: 0,
            frac_row: 0,
            mask: MASK_VALID,
        };
        assert_eq!(far.sample(&data, 2), (0, 0));
        assert_eq!(LutEntry::INVALID.sample(&data, 2), (0, 0));
    }

    #[test]
    fn short_buffers_and_wrong_sizes_are_typed_errors() {
        let cam = default_lens();
        let proj = HybridProjection::new(HybridParams::default()).unwrap();
        let n = proj.pixel_count();
        let mut short = vec![LutEntry::INVALID; n - 1];
        assert_eq!(
            HybridLut::build(&proj, &cam, None, &mut short).unwrap_err(),
            HybridError::BufferTooSmall {
                buffer: "table",
                needed: n,
                got: n - 1
            }
        );
        let small_mask = vec![0u8; 10 * 10];
        let small_mask = ImageView::packed(&small_mask, 10, 10).unwrap();
        let mut storage = vec![LutEntry::INVALID; n + 5];
        assert_eq!(
            HybridLut::build(&proj, &cam, Some(&small_mask), &mut storage).unwrap_err(),
            HybridError::SourceSizeMismatch {
                expected: (800, 768),
                got: (10, 10)
            }
        );
        let thin = Ocam::new(
            &[-190.0, 0.0, 2e-3],
            &[298.0, 188.0],
            [383.5, 0.0],
            [1.0, 0.0, 0.0],
            ImageSize {
                width: 1,
                height: 768,
            },
            220f64.to_radians(),
        )
        .unwrap();
        assert!(matches!(
            HybridLut::build(&proj, &thin, None, &mut storage).unwrap_err(),
            HybridError::OutOfRange {
                field: "camera image size",
                ..
            }
        ));
        // A longer slice is fine: the table uses its first n entries.
        let lut = HybridLut::build(&proj, &cam, None, &mut storage).unwrap();
        assert_eq!(lut.entries().len(), n);
        let img = vec![0u8; 800 * 768];
        let view = ImageView::packed(&img, 800, 768).unwrap();
        let (mut out, mut mask) = (vec![0u8; n], vec![0u8; n]);
        let mut short_out = vec![0u8; n - 1];
        assert_eq!(
            lut.warp(&view, &mut short_out, &mut mask).unwrap_err(),
            HybridError::BufferTooSmall {
                buffer: "hybrid image",
                needed: n,
                got: n - 1
            }
        );
        assert_eq!(
            lut.warp(&view, &mut out, &mut short_out).unwrap_err(),
            HybridError::BufferTooSmall {
                buffer: "mask",
                needed: n,
                got: n - 1
            }
        );
        assert!(matches!(
            lut.write_mask(&mut short_out).unwrap_err(),
            HybridError::BufferTooSmall { buffer: "mask", .. }
        ));
        let other = ImageView::packed(&img, 799, 768).unwrap();
        assert_eq!(
            lut.warp(&other, &mut out, &mut mask).unwrap_err(),
            HybridError::SourceSizeMismatch {
                expected: (800, 768),
                got: (799, 768)
            }
        );
        assert!(lut.warp(&view, &mut out, &mut mask).is_ok());
    }
}

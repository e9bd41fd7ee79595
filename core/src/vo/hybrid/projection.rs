//! The hybrid projection itself: parameters, and the exact mapping between
//! hybrid pixels and unit bearings in the camera frame (both directions,
//! closed form; the formula and its reasons are on [`HybridProjection`].

use super::error::HybridError;
use crate::camera::ImageSize;
use core::f64::consts::PI;
use nalgebra::{Matrix2x3, Vector2, Vector3};

/// Focal length of the default hybrid image, pixels: the built-in lens'
/// angular resolution at its centre (190 px/rad), so the perspective centre
/// keeps the fisheye's detail without inventing any.
pub const DEFAULT_FOCAL: f64 = 190.0;

/// Seam azimuth of the default hybrid image, radians (30°): a 60° pinhole
/// centre; the pinhole's horizontal stretch towards its edge and the
/// periphery's rise in vertical scale are both only `1/cos 30° = 1.15`.
pub const DEFAULT_SEAM: f64 = PI / 6.0;

/// Width of the default hybrid image, pixels: with [`DEFAULT_FOCAL`] and
/// [`DEFAULT_SEAM`] it covers 200.4° horizontally (±100.2°), inside the
/// 220° lens with 10° to spare on each side.
pub const DEFAULT_WIDTH: u32 = 840;

/// Height of the default hybrid image, pixels (the fisheye's 768): ±63.7°
/// of elevation on the central column, ±56.6° in the far periphery.
pub const DEFAULT_HEIGHT: u32 = 768;

/// Largest seam azimuth accepted, radians (75°): beyond it the pinhole centre
/// stretches its edge by more than `1/cos² 75° ≈ 15`.
pub const MAX_SEAM: f64 = 75.0 * PI / 180.0;

/// What a hybrid image is: its size, focal length, principal point and seam.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HybridParams {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal length `f`, pixels: pixels per unit of the image plane in the
    /// centre, i.e. px/rad on the optical axis.
    pub focal: f64,
    /// Principal point `(col, row)`, pixels: where the optical axis +z lands.
    /// It must lie inside the image.
    pub principal: [f64; 2],
    /// Seam azimuth `λₛ`, radians, in `[0, MAX_SEAM]`: the pinhole centre
    /// spans `|azimuth| ≤ λₛ`; `0` makes the whole image cylindrical.
    pub seam: f64,
}

impl HybridParams {
    /// A `width × height` hybrid image with focal length `focal` (pixels),
    /// seam `seam` (radians) and the principal point at the image centre
    /// `((W − 1)/2, (H − 1)/2)`.
    pub fn centred(width: u32, height: u32, focal: f64, seam: f64) -> Self {
        Self {
            width,
            height,
            focal,
            principal: [
                0.5 * (f64::from(width) - 1.0),
                0.5 * (f64::from(height) - 1.0),
            ],
            seam,
        }
    }
}

impl Default for HybridParams {
    /// The hybrid image for the built-in 800 × 768, 220° OCam lens:
    /// [`DEFAULT_WIDTH`] × [`DEFAULT_HEIGHT`], [`DEFAULT_FOCAL`],
    /// [`DEFAULT_SEAM`], principal point at the centre.
    fn default() -> Self {
        Self::centred(DEFAULT_WIDTH, DEFAULT_HEIGHT, DEFAULT_FOCAL, DEFAULT_SEAM)
    }
}

/// A validated hybrid projection (pinhole centre, cylindrical periphery,
/// C¹ seam), mapping hybrid pixels `(col, row)` to exact unit bearings in
/// the camera frame and back.
///
/// # The mapping
///
/// A bearing `(x, y, z)` (camera frame: x right, y down, z forward) is
/// described by its **azimuth** `λ = atan2(x, z)` around the vertical axis
/// and its **height on the unit cylinder** `t = y / √(x² + z²)` (`t = tan φ`,
/// `φ` the elevation, positive down). With the seam azimuth `λₛ`,
/// `A = tan λₛ`, `K = 1 / cos² λₛ`, `Kᵥ = 1 / cos λₛ`, the blend width
/// `δ = tan(λₛ / 2)` (radians of azimuth) and `d = |λ| − λₛ`, the normalised
/// image coordinates `(a, b)` are
///
/// ```text
///          |λ| ≤ λₛ (pinhole)         |λ| > λₛ (cylinder)
///   a  =   x / z  (= tan λ)           sgn λ · (A + K·d)
///   b  =   y / z  (= t / cos λ)       t · g(d),   g(d) = Kᵥ + (K − Kᵥ)·tanh(d / δ)
/// ```
///
/// and the pixel is `(col, row) = (c_u + f·a, c_v + f·b)`, with `f` the focal
/// length in pixels and `(c_u, c_v)` the principal point.
///
/// * **Centre** (`|λ| ≤ λₛ`): an exact pinhole image, `f` px per unit of the
///   plane `z = 1`: straight lines stay straight and features look as a
///   normal camera sees them.
/// * **Periphery**: `a` is linear in the azimuth (`f·K` px/rad at every
///   azimuth), and `b` linear in `tan φ` at each azimuth, so vertical lines
///   of the world stay vertical columns of the image, and the resolution
///   stays finite up to and beyond 180° (a pinhole image would need an
///   infinite plane at 90°). A few `δ` past the seam (`g` is within 0.1 %
///   of `K` at `d = 4δ` for every seam allowed), `g = K`: the image is the
///   central cylindrical projection of radius `f·K`, as sharp vertically as
///   horizontally on the horizon, so features there keep their shape.
/// * **Seam**: the mapping is C¹ in both coordinates. `a` and `da/dλ` are
///   `tan λₛ` and `K = 1/cos² λₛ` on both sides, so the horizontal
///   resolution has no jump. `b` is `Kᵥ·t` on both sides, `∂b/∂t = Kᵥ`, and
///   `∂b/∂λ = t·Kᵥ·tan λₛ` on both sides (the pinhole's `t·sin λ/cos² λ`;
///   `t·g′(0) = t·(K − Kᵥ)/δ`, equal because `tan λₛ·tan(λₛ/2) = Kᵥ − 1`),
///   so lines of the world do not turn where they cross it.
/// * **Why the blend**: continuity of `b` forces the cylinder's vertical
///   scale to start at the pinhole's `Kᵥ` and with its slope; `g` then rises
///   to `K`, and `δ = tan(λₛ/2)` is the one width for which a `tanh` rise of
///   `K − Kᵥ` starts with exactly that slope. Jumping to a constant `Kᵥ`
///   instead would keep `b` continuous but turn every line crossing the seam
///   off the horizon (by up to `atan(t·sin λₛ)`) and leave the periphery
///   stretched horizontally by `1/cos λₛ`.
/// * **Cost**: over the blend the vertical scale grows by `K/Kᵥ = 1/cos λₛ`,
///   and the pinhole stretches horizontally by `1/cos λ` towards its edge:
///   both 1.15 at the default 30°. A small seam keeps them small.
///
/// Inverting is closed form on both sides: for `|a| ≤ A` the bearing is
/// `(a, b, 1)` normalised; otherwise `λ = sgn a · (λₛ + (|a| − A)/K)`,
/// `t = b / g(|λ| − λₛ)` and the bearing is `(sin λ, t, cos λ) / √(1 + t²)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HybridProjection {
    params: HybridParams,
    /// `A = tan λₛ`: the normalised column of the seam.
    tan_seam: f64,
    /// `K = 1/cos² λₛ`: normalised columns per radian of azimuth beyond the
    /// seam, and the far periphery's vertical scale.
    k_h: f64,
    /// `Kᵥ = 1/cos λₛ`: the vertical scale at the seam.
    k_v: f64,
    /// `δ = tan(λₛ/2)`: width of the vertical-scale blend, radians.
    blend: f64,
}

impl HybridProjection {
    /// Validates `params`: finite values, a non-empty image whose pixel count
    /// fits `usize`, `focal > 0`, `seam` in `[0, MAX_SEAM]`, the principal
    /// point inside the image, and at most ±180° of azimuth between the
    /// image's left and right edges.
    pub fn new(params: HybridParams) -> Result<Self, HybridError> {
        let finite = |field, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(HybridError::NonFinite { field })
            }
        };
        finite("focal", params.focal)?;
        finite("seam", params.seam)?;
        finite("principal", params.principal[0])?;
        finite("principal", params.principal[1])?;
        if params.width == 0 || params.height == 0 {
            return Err(HybridError::ZeroImageSize);
        }
        if (params.width as usize)
            .checked_mul(params.height as usize)
            .is_none()
        {
            return Err(HybridError::OutOfRange {
                field: "width",
                expected: "such that width × height fits in usize",
            });
        }
        if !(params.focal > 0.0) {
            return Err(HybridError::OutOfRange {
                field: "focal",
                expected: "positive (pixels)",
            });
        }
        if !(params.seam >= 0.0 && params.seam <= MAX_SEAM) {
            return Err(HybridError::OutOfRange {
                field: "seam",
                expected: "in [0°, 75°]",
            });
        }
        let size = ImageSize {
            width: params.width,
            height: params.height,
        };
        if !size.contains(&Vector2::new(params.principal[0], params.principal[1])) {
            return Err(HybridError::OutOfRange {
                field: "principal",
                expected: "inside the image",
            });
        }
        let cos = libm::cos(params.seam);
        let proj = Self {
            params,
            tan_seam: libm::tan(params.seam),
            k_h: 1.0 / (cos * cos),
            k_v: 1.0 / cos,
            blend: libm::tan(0.5 * params.seam),
        };
        let (left, right) = proj.horizontal_extent();
        if !(left >= -PI && right <= PI) {
            return Err(HybridError::OutOfRange {
                field: "width",
                expected: "at most ±180° of azimuth from the principal point",
            });
        }
        Ok(proj)
    }

    /// The parameters.
    pub fn params(&self) -> &HybridParams {
        &self.params
    }

    /// Image size of the hybrid image.
    pub fn image_size(&self) -> ImageSize {
        ImageSize {
            width: self.params.width,
            height: self.params.height,
        }
    }

    /// Number of pixels, `width × height` (fits `usize`: checked by [`Self::new`]).
    pub fn pixel_count(&self) -> usize {
        self.params.width as usize * self.params.height as usize
    }

    /// Azimuths `(left, right)` (radians, about +y from +z, positive to the
    /// right) of the image's outer edges, columns `−0.5` and `W − 0.5`: the
    /// horizontal field of view is `right − left`.
    pub fn horizontal_extent(&self) -> (f64, f64) {
        let f = self.params.focal;
        let cu = self.params.principal[0];
        let left = (-0.5 - cu) / f;
        let right = (f64::from(self.params.width) - 0.5 - cu) / f;
        (self.azimuth_of(left), self.azimuth_of(right))
    }

    /// Columns (sub-pixel) of the two seams, left and right: the pinhole
    /// centre lies between them.
    pub fn seam_columns(&self) -> (f64, f64) {
        let d = self.params.focal * self.tan_seam;
        (self.params.principal[0] - d, self.params.principal[0] + d)
    }

    /// Vertical scale `g(d)` of the periphery at `d = |λ| − λₛ ≥ 0` radians
    /// past the seam: `Kᵥ` at the seam, rising to `K`.
    fn vertical_scale(&self, d: f64) -> f64 {
        if self.blend > 0.0 {
            self.k_v + (self.k_h - self.k_v) * libm::tanh(d / self.blend)
        } else {
            // λₛ = 0: K = Kᵥ = 1, a pure cylinder.
            self.k_v
        }
    }

    /// Azimuth `λ` of the normalised column `a` (either region).
    fn azimuth_of(&self, a: f64) -> f64 {
        if a.abs() <= self.tan_seam {
            libm::atan(a)
        } else {
            let l = self.params.seam + (a.abs() - self.tan_seam) / self.k_h;
            if a < 0.0 {
                -l
            } else {
                l
            }
        }
    }

    /// Exact unit bearing (camera frame) of the hybrid pixel `(col, row)`
    /// (sub-pixel; pixel centres on integers). `None` for non-finite input
    /// or a position outside the image (`−0.5 ≤ col < W − 0.5`,
    /// `−0.5 ≤ row < H − 0.5`). Whether the fisheye sees that bearing is the
    /// lookup table's business ([`super::HybridLut`]).
    pub fn pixel_to_bearing(&self, col: f64, row: f64) -> Option<Vector3<f64>> {
        let px = Vector2::new(col, row);
        if !(col.is_finite() && row.is_finite()) || !self.image_size().contains(&px) {
            return None;
        }
        let f = self.params.focal;
        let a = (col - self.params.principal[0]) / f;
        let b = (row - self.params.principal[1]) / f;
        if a.abs() <= self.tan_seam {
            let ray = Vector3::new(a, b, 1.0);
            Some(ray / ray.norm())
        } else {
            let lambda = self.azimuth_of(a);
            let t = b / self.vertical_scale(lambda.abs() - self.params.seam);
            let ray = Vector3::new(libm::sin(lambda), t, libm::cos(lambda));
            Some(ray / libm::sqrt(1.0 + t * t))
        }
    }

    /// Hybrid pixel `(col, row)` of the direction `bearing` (camera frame,
    /// any non-zero length). `None` for a non-finite or zero vector, a
    /// direction straight up or down (`x = z = 0`, where the azimuth is
    /// undefined), or a pixel outside the image.
    pub fn bearing_to_pixel(&self, bearing: &Vector3<f64>) -> Option<Vector2<f64>> {
        let (x, y, z) = (bearing.x, bearing.y, bearing.z);
        if !(x.is_finite() && y.is_finite() && z.is_finite()) {
            return None;
        }
        let rho = libm::hypot(x, z);
        if !(rho > 0.0) {
            return None;
        }
        let lambda = libm::atan2(x, z);
        let (a, b) = if lambda.abs() <= self.params.seam {
            // |λ| ≤ λₛ ≤ 75° gives z ≥ ρ·cos 75° > 0.
            (x / z, y / z)
        } else {
            let d = lambda.abs() - self.params.seam;
            let a = self.tan_seam + self.k_h * d;
            (
                if lambda < 0.0 { -a } else { a },
                self.vertical_scale(d) * (y / rho),
            )
        };
        let f = self.params.focal;
        let px = Vector2::new(
            self.params.principal[0] + f * a,
            self.params.principal[1] + f * b,
        );
        self.image_size().contains(&px).then_some(px)
    }

    /// [`Self::bearing_to_pixel`] and its Jacobian `∂(col, row)/∂bearing`
    /// (2 × 3, pixels per unit of the camera-frame vector; for a point
    /// `p_cam` in metres, pixels per metre), for the same input and with the
    /// same `None`s. One-sided at the seam, where both sides agree (C¹).
    pub fn bearing_to_pixel_with_jacobian(
        &self,
        bearing: &Vector3<f64>,
    ) -> Option<(Vector2<f64>, Matrix2x3<f64>)> {
        let px = self.bearing_to_pixel(bearing)?;
        let (x, y, z) = (bearing.x, bearing.y, bearing.z);
        let f = self.params.focal;
        let lambda = libm::atan2(x, z);
        let j = if lambda.abs() <= self.params.seam {
            // (a, b) = (x, y) / z
            Matrix2x3::new(1.0 / z, 0.0, -x / (z * z), 0.0, 1.0 / z, -y / (z * z)) * f
        } else {
            let rho2 = x * x + z * z;
            let rho = libm::sqrt(rho2);
            let t = y / rho;
            let d = lambda.abs() - self.params.seam;
            let sign = if lambda < 0.0 { -1.0 } else { 1.0 };
            // ∂λ/∂p and ∂t/∂p
            let dl = [z / rho2, 0.0, -x / rho2];
            let dt = [-x * t / rho2, 1.0 / rho, -z * t / rho2];
            let g = self.vertical_scale(d);
            let dg = if self.blend > 0.0 {
                let th = libm::tanh(d / self.blend);
                (self.k_h - self.k_v) / self.blend * (1.0 - th * th)
            } else {
                0.0
            };
            let mut j = Matrix2x3::zeros();
            for i in 0..3 {
                // a = sgn λ·(A + K·d): ∂a/∂λ = K on both sides.
                j[(0, i)] = f * self.k_h * dl[i];
                // b = t·g(d), ∂d/∂λ = sgn λ
                j[(1, i)] = f * (g * dt[i] + t * dg * sign * dl[i]);
            }
            j
        };
        Some((px, j))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn default_projection() -> HybridProjection {
        HybridProjection::new(HybridParams::default()).unwrap()
    }

    /// Angle between two directions, radians (stable for tiny angles).
    fn angle(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
        libm::atan2(a.cross(b).norm(), a.dot(b))
    }

    /// Direction of azimuth `lambda` and height `t = tan φ` on the unit cylinder.
    fn direction(lambda: f64, t: f64) -> Vector3<f64> {
        Vector3::new(libm::sin(lambda), t, libm::cos(lambda))
    }

    /// Azimuths covering the image from edge to edge, with the seams, the
    /// centre and points a hair either side of each seam.
    fn azimuths(p: &HybridProjection) -> heapless::Vec<f64, 600> {
        let (left, right) = p.horizontal_extent();
        let s = p.params().seam;
        let mut out = heapless::Vec::new();
        let n = 500;
        for i in 0..=n {
            let u = f64::from(i) / f64::from(n);
            out.push(left + (right - left) * (1e-9 + u * (1.0 - 2e-9)))
                .unwrap();
        }
        for d in [0.0, 1e-12, -1e-12, 1e-7, -1e-7] {
            out.push(s + d).unwrap();
            out.push(-s + d).unwrap();
        }
        out.push(0.0).unwrap();
        out
    }

    #[test]
    fn bearing_to_pixel_to_bearing_is_exact_over_the_whole_image() {
        for params in [
            HybridParams::default(),
            HybridParams::centred(1200, 500, 150.0, 0.6),
            HybridParams::centred(700, 700, 120.0, 0.0),
            HybridParams {
                principal: [300.0, 200.5],
                ..HybridParams::default()
            },
        ] {
            let p = HybridProjection::new(params).unwrap();
            let mut worst = 0.0_f64;
            let mut checked = 0;
            for &lambda in azimuths(&p).iter() {
                for j in -40..=40 {
                    let t = f64::from(j) / 40.0 * 2.5;
                    let d = direction(lambda, t);
                    let Some(px) = p.bearing_to_pixel(&(d * 3.0)) else {
                        continue;
                    };
                    let back = p.pixel_to_bearing(px.x, px.y).unwrap();
                    assert!((back.norm() - 1.0).abs() < 1e-12);
                    worst = worst.max(angle(&back, &d));
                    checked += 1;
                }
            }
            assert!(checked > 10_000, "{checked} directions checked");
            assert!(worst <= 1e-12, "worst round-trip error {worst} rad");
        }
    }

    #[test]
    fn pixel_to_bearing_to_pixel_is_exact_over_the_whole_image() {
        let p = default_projection();
        let (w, h) = (p.params().width, p.params().height);
        let (s0, s1) = p.seam_columns();
        let mut worst = 0.0_f64;
        let mut check = |col: f64, row: f64| {
            let b = p.pixel_to_bearing(col, row).unwrap();
            let back = p.bearing_to_pixel(&b).unwrap();
            worst = worst.max((back - Vector2::new(col, row)).norm());
        };
        for row in 0..h {
            for col in 0..w {
                check(f64::from(col), f64::from(row));
            }
            for c in [
                s0,
                s1,
                s0 - 1e-9,
                s0 + 1e-9,
                s1 - 1e-9,
                s1 + 1e-9,
                -0.49,
                839.49,
            ] {
                check(c, f64::from(row) + 0.25);
            }
        }
        assert!(worst <= 1e-9, "worst pixel round trip {worst} px");
    }

    #[test]
    fn outside_the_image_or_degenerate_input_has_no_answer() {
        let p = default_projection();
        assert!(p.pixel_to_bearing(-0.51, 10.0).is_none());
        assert!(p.pixel_to_bearing(839.5, 10.0).is_none());
        assert!(p.pixel_to_bearing(10.0, 767.5).is_none());
        assert!(p.pixel_to_bearing(f64::NAN, 10.0).is_none());
        assert!(p.pixel_to_bearing(-0.5, -0.5).is_some());
        // Straight down, straight behind, and zero/NaN have no pixel.
        assert!(p.bearing_to_pixel(&Vector3::new(0.0, 1.0, 0.0)).is_none());
        assert!(p.bearing_to_pixel(&Vector3::new(0.0, 0.0, -1.0)).is_none());
        assert!(p.bearing_to_pixel(&Vector3::zeros()).is_none());
        assert!(p
            .bearing_to_pixel(&Vector3::new(f64::NAN, 0.0, 1.0))
            .is_none());
        // 54° above the horizon is still inside; 70° is above the top row.
        assert!(p.bearing_to_pixel(&direction(1.0, -1.4)).is_some());
        assert!(p.bearing_to_pixel(&direction(1.0, -2.8)).is_none());
    }

    #[test]
    fn defaults_cover_more_than_190_degrees_horizontally() {
        let p = default_projection();
        let (left, right) = p.horizontal_extent();
        let fov = (right - left).to_degrees();
        assert!((190.0..=205.0).contains(&fov), "coverage {fov}°");
        assert!((left + right).abs() < 1e-12, "symmetric");
        // The edges' pixels really look that far out.
        let edge = p.pixel_to_bearing(839.0, 383.5).unwrap();
        assert!(libm::atan2(edge.x, edge.z).to_degrees() > 95.0);
        // The centre is an exact pinhole camera with focal `f`.
        let px = p.bearing_to_pixel(&Vector3::new(0.1, -0.2, 1.0)).unwrap();
        assert!((px - Vector2::new(419.5 + 19.0, 383.5 - 38.0)).norm() < 1e-12);
    }

    /// One-sided derivatives at `x0` of order h² (three-point stencils).
    fn one_sided(g: impl Fn(f64) -> f64, x0: f64, h: f64) -> (f64, f64) {
        let left = (3.0 * g(x0) - 4.0 * g(x0 - h) + g(x0 - 2.0 * h)) / (2.0 * h);
        let right = (-3.0 * g(x0) + 4.0 * g(x0 + h) - g(x0 + 2.0 * h)) / (2.0 * h);
        (left, right)
    }

    #[test]
    fn the_seam_has_no_jump_in_value_or_slope() {
        for params in [
            HybridParams::default(),
            HybridParams::centred(1400, 768, 200.0, 0.9),
        ] {
            let p = HybridProjection::new(params).unwrap();
            let s = params.seam;
            let f = params.focal;
            let k_v = 1.0 / libm::cos(s);
            let k_h = k_v * k_v;
            for t in [0.0, 0.4, -1.0] {
                let col = |l: f64| p.bearing_to_pixel(&direction(l, t)).unwrap().x;
                let row = |l: f64| p.bearing_to_pixel(&direction(l, t)).unwrap().y;
                for side in [s, -s] {
                    // Value: no step across the seam, in either coordinate.
                    let eps = 1e-10;
                    assert!((col(side + eps) - col(side - eps)).abs() < 1e-6);
                    assert!((row(side + eps) - row(side - eps)).abs() < 1e-6);
                    // Horizontal slope ∂col/∂λ: the same f·K on both sides.
                    let (dl, dr) = one_sided(col, side, 1e-4);
                    assert!((dl - dr).abs() < 1e-4 * f, "∂col/∂λ {dl} vs {dr}");
                    assert!((dl - f * k_h).abs() < 1e-4 * f);
                    // Vertical scale ∂row/∂t: f·Kᵥ on both sides.
                    let row_t =
                        |l: f64| move |tt: f64| p.bearing_to_pixel(&direction(l, tt)).unwrap().y;
                    let (_, up_in) = one_sided(row_t(side * (1.0 - 1e-9)), t, 1e-4);
                    let (_, up_out) = one_sided(row_t(side * (1.0 + 1e-9)), t, 1e-4);
                    assert!((up_in - up_out).abs() < 1e-4 * f);
                    assert!((up_in - f * k_v).abs() < 1e-4 * f);
                    // ∂row/∂λ: f·t·Kᵥ·tan λₛ·sgn λ on both sides (lines
                    // do not turn at the seam).
                    let (rl, rr) = one_sided(row, side, 1e-4);
                    assert!((rl - rr).abs() < 1e-4 * f, "∂row/∂λ {rl} vs {rr}");
                    let expect = f * t * k_v * libm::tan(side);
                    assert!((rl - expect).abs() < 1e-4 * f, "{rl} vs {expect}");
                }
            }
            // The inverse too: the bearing is C¹ in col across the seam
            // columns, on the horizon row and off it.
            let (s0, s1) = p.seam_columns();
            let cv = params.principal[1];
            for c in [s0, s1] {
                for row in [cv, cv - 150.0, cv + 300.0] {
                    for k in 0..3 {
                        let g = |col: f64| p.pixel_to_bearing(col, row).unwrap()[k];
                        let (dl, dr) = one_sided(g, c, 1e-2);
                        assert!((dl - dr).abs() < 1e-7, "d bearing/d col {dl} vs {dr}");
                    }
                }
            }
        }
    }

    #[test]
    fn the_far_periphery_is_as_sharp_vertically_as_horizontally() {
        // On the horizon, px per radian along the azimuth and along the
        // elevation agree once the blend has settled (d ≥ 4δ), and the
        // vertical scale rises monotonically from the seam's to there.
        for params in [
            HybridParams::default(),
            HybridParams::centred(1400, 768, 200.0, 0.9),
        ] {
            let p = HybridProjection::new(params).unwrap();
            let s = params.seam;
            let settled = s + 4.0 * libm::tan(0.5 * s);
            let (_, right) = p.horizontal_extent();
            let scales = |l: f64| {
                let at = |l: f64, phi: f64| {
                    let d = Vector3::new(
                        libm::cos(phi) * libm::sin(l),
                        libm::sin(phi),
                        libm::cos(phi) * libm::cos(l),
                    );
                    p.bearing_to_pixel(&d).unwrap()
                };
                let h = 1e-5;
                let du = (at(l + h, 0.0).x - at(l - h, 0.0).x) / (2.0 * h);
                let dv = (at(l, h).y - at(l, -h).y) / (2.0 * h);
                (du, dv)
            };
            let mut last = 0.0;
            for i in 0..=50 {
                let l = s + 1e-6 + (right - 0.01 - s) * f64::from(i) / 50.0;
                let (du, dv) = scales(l);
                assert!(dv >= last - 1e-6, "vertical scale falls at {l}");
                last = dv;
                if l >= settled {
                    assert!((du - dv).abs() < 1e-3 * du, "{l}: {du} vs {dv}");
                }
            }
            let (du, dv) = scales(s + 1e-6);
            assert!(
                du / dv > 1.1,
                "at the seam the pinhole's aspect: {du} / {dv}"
            );
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        for params in [
            HybridParams::default(),
            HybridParams::centred(1400, 768, 200.0, 0.9),
            HybridParams::centred(700, 700, 120.0, 0.0),
        ] {
            let p = HybridProjection::new(params).unwrap();
            let (left, right) = p.horizontal_extent();
            let s = params.seam;
            let mut checked = 0;
            let mut lambdas: heapless::Vec<f64, 80> = (0..60)
                .map(|i| left + 0.01 + (right - left - 0.02) * f64::from(i) / 59.0)
                .collect();
            for l in [s - 1e-3, s + 1e-3, -s - 1e-3, -s + 1e-3] {
                lambdas.push(l).unwrap();
            }
            for &l in lambdas.iter() {
                for t in [-1.0, -0.3, 0.0, 0.5, 1.2] {
                    let b = direction(l, t) * 2.5;
                    let Some((px, j)) = p.bearing_to_pixel_with_jacobian(&b) else {
                        continue;
                    };
                    assert_eq!(Some(px), p.bearing_to_pixel(&b));
                    let h = 1e-6;
                    for k in 0..3 {
                        let mut e = Vector3::zeros();
                        e[k] = h;
                        let (Some(hi), Some(lo)) =
                            (p.bearing_to_pixel(&(b + e)), p.bearing_to_pixel(&(b - e)))
                        else {
                            continue;
                        };
                        let fd = (hi - lo) / (2.0 * h);
                        let err = (fd - j.column(k)).norm();
                        assert!(err < 1e-5 * (1.0 + fd.norm()), "λ {l} t {t} k {k}: {err}");
                    }
                    checked += 1;
                }
            }
            assert!(checked > 150, "{checked}");
        }
    }

    #[test]
    fn a_kinked_seam_would_be_caught() {
        // The C⁰-only join (a cylinder of radius 1/cos λₛ, slope K_v instead
        // of K) has a slope jump the finite differences above resolve.
        let s = DEFAULT_SEAM;
        let kinked = |l: f64| {
            if l <= s {
                libm::tan(l)
            } else {
                libm::tan(s) + (l - s) / libm::cos(s)
            }
        };
        let (dl, dr) = one_sided(kinked, s, 1e-4);
        // 100 times the tolerance of the seam test (1e-4 per unit of a).
        assert!((dl - dr).abs() > 100.0 * 1e-4, "{dl} vs {dr}");
    }

    #[test]
    fn lines_stay_straight_in_the_centre_and_verticals_stay_vertical_everywhere() {
        let p = default_projection();
        // A 3D line in front of the camera within the pinhole centre.
        let (a, d) = (Vector3::new(-0.4, -0.3, 2.0), Vector3::new(0.5, 0.4, 0.3));
        let px = |s: f64| p.bearing_to_pixel(&(a + d * s)).unwrap();
        let (p0, p1) = (px(0.0), px(1.0));
        let n = Vector2::new(p1.y - p0.y, p0.x - p1.x).normalize();
        for i in 1..10 {
            assert!((px(f64::from(i) / 10.0) - p0).dot(&n).abs() < 1e-9);
        }
        // A vertical line (constant x, z) maps to one column, at any azimuth.
        for lambda in [0.2, 0.9, -1.5, 1.7] {
            let c0 = p.bearing_to_pixel(&direction(lambda, -1.0)).unwrap().x;
            for t in [-0.5, 0.0, 0.7, 1.5] {
                let c = p.bearing_to_pixel(&direction(lambda, t)).unwrap().x;
                assert!((c - c0).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn bad_parameters_are_typed_errors() {
        let d = HybridParams::default();
        let err = |p: HybridParams| HybridProjection::new(p).unwrap_err();
        assert_eq!(
            err(HybridParams {
                focal: f64::NAN,
                ..d
            }),
            HybridError::NonFinite { field: "focal" }
        );
        assert_eq!(
            err(HybridParams {
                principal: [f64::INFINITY, 0.0],
                ..d
            }),
            HybridError::NonFinite { field: "principal" }
        );
        assert_eq!(
            err(HybridParams { width: 0, ..d }),
            HybridError::ZeroImageSize
        );
        assert!(matches!(
            err(HybridParams { focal: -1.0, ..d }),
            HybridError::OutOfRange { field: "focal", .. }
        ));
        for seam in [-0.1, 1.4, f64::NAN] {
            assert!(matches!(
                err(HybridParams { seam, ..d }),
                HybridError::OutOfRange { field: "seam", .. } | HybridError::NonFinite { .. }
            ));
        }
        assert!(matches!(
            err(HybridParams {
                principal: [900.0, 10.0],
                ..d
            }),
            HybridError::OutOfRange {
                field: "principal",
                ..
            }
        ));
        // 2000 px at 190 px/unit spans more than 360° of azimuth.
        assert!(matches!(
            err(HybridParams::centred(2000, 768, 190.0, DEFAULT_SEAM)),
            HybridError::OutOfRange { field: "width", .. }
        ));
        // MAX_SEAM and 0 are valid.
        assert!(HybridProjection::new(HybridParams::centred(800, 600, 100.0, MAX_SEAM)).is_ok());
        assert!(HybridProjection::new(HybridParams { seam: 0.0, ..d }).is_ok());
    }
}

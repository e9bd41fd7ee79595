//! The perspective-three-point problem by Lambda Twist (Persson & Nordberg,
//! "Lambda Twist: An Accurate Fast Robust Perspective Three Point (P3P)
//! Solver", ECCV 2018).
//!
//! Given three unit bearings `yᵢ` (camera frame) and the three world points
//! `xᵢ` they see, find every pose `T_cam_world = (R, t)` with
//! `λᵢ yᵢ = R xᵢ + t`, `λᵢ > 0`. The distances between the points give three
//! quadrics in the depths `λ = (λ₁, λ₂, λ₃)`:
//!
//! `λᵢ² + λⱼ² + bᵢⱼ λᵢ λⱼ = aᵢⱼ`, `bᵢⱼ = −2 yᵢ·yⱼ`, `aᵢⱼ = |xᵢ − xⱼ|²`.
//!
//! Eliminating the constants gives two homogeneous conics `D₁`, `D₂` whose
//! pencil holds a degenerate member `D₀ = D₁ + γ D₂` (`det D₀ = 0`, one real
//! root of a cubic in `γ`). A degenerate conic is a pair of lines; each line
//! meets a second member of the pencil in two points, so at most four
//! depth triples, which Newton's method then polishes on the three original
//! equations. The pose follows from the two triangles `{λᵢ yᵢ}` and `{xᵢ}`.
//!
//! Departures from the paper, for robustness (the paper's speed tricks are
//! not needed at RANSAC's scale here):
//! * The cubic is solved in `γ` or in `μ = 1/γ`, whichever keeps the leading
//!   coefficient the larger, so a singular `D₂` is no special case; its root
//!   is the paper's (an extreme real root from a two-term starting point)
//!   polished by Newton.
//! * `D₀` is diagonalised by a general symmetric eigensolver, not the paper's
//!   closed form that assumes a well-conditioned null vector.
//! * Each line is parametrised by an orthonormal basis of its points, so no
//!   division by one of the line's coefficients (which may vanish).
//! * The rotation is built from orthonormal frames of the two triangles, so
//!   it is a rotation exactly; Newton's method on the six tangent-plane
//!   residuals of the three bearings then polishes the pose (it removes the
//!   error a thin triangle's frame carries).
//! * Every candidate is checked against the input (bearing parallel to
//!   `R xᵢ + t`, in front) before it is returned: degenerate or non-finite
//!   input gives no solution, never a wrong one.

use super::{bearing_residual, tangent_basis};
use crate::math::{hat, Se3, So3};
use nalgebra::{Matrix3, Matrix3x6, Matrix6, Rotation3, UnitQuaternion, Vector2, Vector3, Vector6};

/// At most four poses: the solutions of one P3P problem.
pub type P3pSolutions = heapless::Vec<Se3, 4>;

/// A candidate is returned only if every bearing is parallel to `R xᵢ + t`
/// within this sine of an angle (exact solutions reach ~1e-15).
const ACCEPT_SINE: f64 = 1e-7;

/// Pairs of bearings closer than this sine of their angle are degenerate.
const MIN_BEARING_SINE: f64 = 1e-9;

/// Triangles whose area is below this fraction of `|d₁₂| |d₁₃|` (the sine of
/// their angle at `x₁`) are degenerate: the points are collinear.
const MIN_TRIANGLE_SINE: f64 = 1e-9;

/// Every pose `T_cam_world` (camera from world) under which the unit
/// `bearings` (camera frame) see the `points` (world frame) in front of the
/// camera: up to four, none for degenerate input (coincident or collinear
/// points, parallel bearings, non-finite values).
///
/// Bearings need not have unit length (they are normalised) but must be
/// non-zero; they may point anywhere on the sphere, behind the camera's
/// `z = 0` plane included. Solutions are distinct and in no particular
/// order; the true pose of noise-free data is among them.
pub fn p3p(bearings: &[Vector3<f64>; 3], points: &[Vector3<f64>; 3]) -> P3pSolutions {
    let mut solutions = P3pSolutions::new();
    if bearings
        .iter()
        .chain(points.iter())
        .any(|v| v.iter().any(|c| !c.is_finite()))
    {
        return solutions;
    }
    let mut y = [Vector3::zeros(); 3];
    for (yi, b) in y.iter_mut().zip(bearings) {
        let n = b.norm();
        if !(n > 0.0) || !n.is_finite() {
            return solutions;
        }
        *yi = b / n;
    }
    for (i, j) in [(0, 1), (0, 2), (1, 2)] {
        if !(y[i].cross(&y[j]).norm() > MIN_BEARING_SINE) {
            return solutions;
        }
    }
    let [x1, x2, x3] = points;
    let d12 = x1 - x2;
    let d13 = x1 - x3;
    let d23 = x2 - x3;
    let n12 = d12.norm();
    let n13 = d13.norm();
    let normal = d12.cross(&d13);
    if !(n12 > 0.0) || !(n13 > 0.0) || !(normal.norm() > MIN_TRIANGLE_SINE * n12 * n13) {
        return solutions;
    }
    // Work at unit scale: the largest squared side becomes 1, the depths
    // scale by 1/√scale.
    let (a12, a13, a23) = (d12.norm_squared(), d13.norm_squared(), d23.norm_squared());
    let scale = a12.max(a13).max(a23);
    let (a12, a13, a23) = (a12 / scale, a13 / scale, a23 / scale);
    let b12 = -2.0 * y[0].dot(&y[1]);
    let b13 = -2.0 * y[0].dot(&y[2]);
    let b23 = -2.0 * y[1].dot(&y[2]);
    let e12 = Matrix3::new(1.0, 0.5 * b12, 0.0, 0.5 * b12, 1.0, 0.0, 0.0, 0.0, 0.0);
    let e13 = Matrix3::new(1.0, 0.0, 0.5 * b13, 0.0, 0.0, 0.0, 0.5 * b13, 0.0, 1.0);
    let e23 = Matrix3::new(0.0, 0.0, 0.0, 0.0, 1.0, 0.5 * b23, 0.0, 0.5 * b23, 1.0);
    let equations = Equations {
        a: [a12, a13, a23],
        b: [b12, b13, b23],
    };
    // λᵀ D λ = 0 for both: the constants a cancel.
    let d1 = e12 * a23 - e23 * a12;
    let d2 = e23 * a13 - e13 * a23;
    let Some((d0, partner)) = degenerate_member(&d1, &d2) else {
        return solutions;
    };
    // Sum of the three quadrics: positive definite for non-parallel bearings,
    // it fixes the scale of a direction λ.
    let e_sum = e12 + e13 + e23;
    let a_sum = a12 + a13 + a23;

    let mut lambdas: heapless::Vec<Vector3<f64>, 4> = heapless::Vec::new();
    for line in line_pair(&d0) {
        for direction in line_conic_intersections(&line, &partner) {
            // A direction and its negation are the same projective point.
            let dir = if direction.sum() < 0.0 {
                -direction
            } else {
                direction
            };
            if !(dir.min() > 0.0) {
                continue;
            }
            let q = dir.dot(&(e_sum * dir));
            if !(q > 0.0) {
                continue;
            }
            let lambda = equations.refine(dir * libm::sqrt(a_sum / q));
            if !(lambda.min() > 0.0) || !lambda.iter().all(|v| v.is_finite()) {
                continue;
            }
            let duplicate = lambdas
                .iter()
                .any(|l| (l - lambda).norm() <= 1e-9 * lambda.norm());
            if !duplicate {
                // Two lines meet the partner conic in at most four points: the
                // capacity cannot be exceeded.
                let _ = lambdas.push(lambda);
            }
        }
    }

    let frame_world = orthonormal_frame(&d12, &d13);
    let centroid_world = (x1 + x2 + x3) / 3.0;
    let root_scale = libm::sqrt(scale);
    for lambda in &lambdas {
        let p = [
            y[0] * (lambda[0] * root_scale),
            y[1] * (lambda[1] * root_scale),
            y[2] * (lambda[2] * root_scale),
        ];
        let frame_cam = orthonormal_frame(&(p[0] - p[1]), &(p[0] - p[2]));
        let r = frame_cam * frame_world.transpose();
        let t = (p[0] + p[1] + p[2]) / 3.0 - r * centroid_world;
        if !r.iter().chain(t.iter()).all(|v| v.is_finite()) {
            continue;
        }
        let genuine = y.iter().zip(points).all(|(yi, xi)| {
            let pc = r * xi + t;
            yi.dot(&pc) > 0.0 && yi.cross(&pc).norm() <= ACCEPT_SINE * pc.norm()
        });
        if genuine {
            let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
            let pose = polish(Se3::new(So3::from_quaternion(q), t), &y, points);
            // At most four depth triples: the capacity cannot be exceeded.
            let _ = solutions.push(pose);
        }
    }
    solutions
}

/// Newton's method on the pose itself: the three tangent-plane residuals of
/// the bearings (six equations, six unknowns, left perturbation
/// `T ← exp(δ) · T`), keeping a step only when it lowers the largest residual.
fn polish(mut pose: Se3, y: &[Vector3<f64>; 3], x: &[Vector3<f64>; 3]) -> Se3 {
    let bases: [_; 3] = core::array::from_fn(|k| tangent_basis(&y[k]));
    let eval = |T: &Se3| -> Option<(Vector6<f64>, Matrix6<f64>)> {
        let mut r = Vector6::zeros();
        let mut jac = Matrix6::zeros();
        for k in 0..3 {
            let pc = T.transform_point(&x[k]);
            let (rk, dk) = bearing_residual(&bases[k], &y[k], &pc)?;
            let mut dp = Matrix3x6::zeros();
            dp.fixed_view_mut::<3, 3>(0, 0)
                .copy_from(&Matrix3::identity());
            dp.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-hat(&pc)));
            r.fixed_rows_mut::<2>(2 * k).copy_from(&rk);
            jac.fixed_view_mut::<2, 6>(2 * k, 0).copy_from(&(dk * dp));
        }
        Some((r, jac))
    };
    let Some((mut r, mut jac)) = eval(&pose) else {
        return pose;
    };
    for _ in 0..3 {
        if r.amax() == 0.0 {
            break;
        }
        let Some(step) = jac.lu().solve(&r) else {
            break;
        };
        let next = Se3::exp(&(-step)).compose(&pose);
        let Some((r_next, jac_next)) = eval(&next) else {
            break;
        };
        if !(r_next.amax() < r.amax()) {
            break;
        }
        pose = next;
        r = r_next;
        jac = jac_next;
    }
    pose
}

/// The three depth equations `λᵢ² + λⱼ² + bᵢⱼ λᵢ λⱼ = aᵢⱼ` for the pairs
/// (1,2), (1,3), (2,3).
struct Equations {
    a: [f64; 3],
    b: [f64; 3],
}

impl Equations {
    const PAIRS: [(usize, usize); 3] = [(0, 1), (0, 2), (1, 2)];

    fn residual(&self, l: &Vector3<f64>) -> Vector3<f64> {
        let mut r = Vector3::zeros();
        for (k, (i, j)) in Self::PAIRS.into_iter().enumerate() {
            r[k] = l[i] * l[i] + l[j] * l[j] + self.b[k] * l[i] * l[j] - self.a[k];
        }
        r
    }

    /// Newton's method on the three equations (a square system), keeping a
    /// step only when it lowers the residual.
    fn refine(&self, mut l: Vector3<f64>) -> Vector3<f64> {
        let mut r = self.residual(&l);
        for _ in 0..8 {
            if r.amax() < 1e-16 {
                break;
            }
            let mut jac = Matrix3::zeros();
            for (k, (i, j)) in Self::PAIRS.into_iter().enumerate() {
                jac[(k, i)] = 2.0 * l[i] + self.b[k] * l[j];
                jac[(k, j)] = 2.0 * l[j] + self.b[k] * l[i];
            }
            let Some(step) = jac.lu().solve(&r) else {
                break;
            };
            let next = l - step;
            let r_next = self.residual(&next);
            if !(r_next.amax() < r.amax()) {
                break;
            }
            l = next;
            r = r_next;
        }
        l
    }
}

/// The cofactor (adjugate transposed; equal for symmetric input) matrix.
fn adjugate(m: &Matrix3<f64>) -> Matrix3<f64> {
    let c = |r0: usize, r1: usize, c0: usize, c1: usize| {
        m[(r0, c0)] * m[(r1, c1)] - m[(r0, c1)] * m[(r1, c0)]
    };
    Matrix3::new(
        c(1, 2, 1, 2),
        -c(0, 2, 1, 2),
        c(0, 1, 1, 2),
        -c(1, 2, 0, 2),
        c(0, 2, 0, 2),
        -c(0, 1, 0, 2),
        c(1, 2, 0, 1),
        -c(0, 2, 0, 1),
        c(0, 1, 0, 1),
    )
}

/// A degenerate member `D₀` of the pencil of `d1`, `d2` and a second,
/// distinct member to intersect its lines with; `None` if the pencil is
/// identically zero or the cubic has no finite root.
fn degenerate_member(d1: &Matrix3<f64>, d2: &Matrix3<f64>) -> Option<(Matrix3<f64>, Matrix3<f64>)> {
    // det(D₁ + γ D₂) = p₀ + p₁ γ + p₂ γ² + p₃ γ³.
    let p0 = d1.determinant();
    let p1 = (adjugate(d1) * d2).trace();
    let p2 = (adjugate(d2) * d1).trace();
    let p3 = d2.determinant();
    let (c1, c2) = if p3.abs() >= p0.abs() {
        if p3 == 0.0 {
            // Both D₁ and D₂ are singular: D₁ is the degenerate member.
            (1.0, 0.0)
        } else {
            (1.0, cubic_root(p2 / p3, p1 / p3, p0 / p3))
        }
    } else {
        // det(μ D₁ + D₂) = p₀ μ³ + p₁ μ² + p₂ μ + p₃.
        (cubic_root(p1 / p0, p2 / p0, p3 / p0), 1.0)
    };
    if !c1.is_finite() || !c2.is_finite() {
        return None;
    }
    let d0 = d1 * c1 + d2 * c2;
    // Orthogonal coefficients: never proportional to D₀.
    let partner = d2 * c1 - d1 * c2;
    Some((d0, partner))
}

/// One real root of the monic cubic `h(x) = x³ + b x² + c x + d`: the paper's
/// choice (the root beyond the stationary point on the side where `h` does
/// not change sign, or from the inflection point if `h` is monotonic),
/// polished by Newton's method to machine precision.
fn cubic_root(b: f64, c: f64, d: f64) -> f64 {
    let h = |x: f64| ((x + b) * x + c) * x + d;
    let dh = |x: f64| (3.0 * x + 2.0 * b) * x + c;
    let disc = b * b - 3.0 * c;
    let mut x = if disc > 0.0 {
        let v = libm::sqrt(disc);
        let t1 = (-b - v) / 3.0;
        let k1 = h(t1);
        if k1 > 0.0 {
            // h ≈ k₁ − v (x − t₁)² near the local maximum.
            t1 - libm::sqrt(k1 / v)
        } else {
            let t2 = (-b + v) / 3.0;
            t2 + libm::sqrt(-h(t2) / v)
        }
    } else {
        // Monotonic: from the inflection point, where h ≈ (x − x₀)³ + h(x₀)
        // when the slope there vanishes.
        let x0 = -b / 3.0;
        x0 - libm::cbrt(h(x0))
    };
    let mut best = (h(x).abs(), x);
    for _ in 0..60 {
        let fx = h(x);
        let fpx = dh(x);
        if fx == 0.0 || !(fpx != 0.0) {
            break;
        }
        let next = x - fx / fpx;
        if !next.is_finite() {
            break;
        }
        let converged = (next - x).abs() <= 1e-15 * (1.0 + x.abs());
        x = next;
        let e = h(x).abs();
        if e < best.0 {
            best = (e, x);
        }
        if converged {
            break;
        }
    }
    best.1
}

/// The two lines `l` (`l · λ = 0`) of the degenerate conic `d0`:
/// `λᵀ D₀ λ = σ₁ (v₁·λ)² + σ₂ (v₂·λ)²` with `σ₂ = −s² σ₁` factors into
/// `(v₁ − s v₂)·λ` and `(v₁ + s v₂)·λ`. When the conic is a single real point
/// (`σ₁`, `σ₂` of one sign), `s = 0` gives the line through that point, as in
/// the paper; an empty set when `d0` vanishes.
fn line_pair(d0: &Matrix3<f64>) -> heapless::Vec<Vector3<f64>, 2> {
    let mut lines = heapless::Vec::new();
    let Some(eig) = d0.try_symmetric_eigen(f64::EPSILON, 200) else {
        return lines;
    };
    // Order by |σ|: the largest two span the conic, the smallest is ~0.
    let mut order = [0usize, 1, 2];
    order.sort_unstable_by(|&i, &j| {
        eig.eigenvalues[j]
            .abs()
            .total_cmp(&eig.eigenvalues[i].abs())
    });
    let s1 = eig.eigenvalues[order[0]];
    let s2 = eig.eigenvalues[order[1]];
    if !(s1.abs() > 0.0) {
        return lines;
    }
    let v1 = eig.eigenvectors.column(order[0]).into_owned();
    let v2 = eig.eigenvectors.column(order[1]).into_owned();
    let s = libm::sqrt((-s2 / s1).max(0.0));
    let _ = lines.push(v1 - v2 * s);
    if s > 0.0 {
        let _ = lines.push(v1 + v2 * s);
    }
    lines
}

/// The (projective) points `λ` with `l · λ = 0` and `λᵀ C λ = 0`, as unit
/// vectors: zero, one or two.
fn line_conic_intersections(
    l: &Vector3<f64>,
    conic: &Matrix3<f64>,
) -> heapless::Vec<Vector3<f64>, 2> {
    let mut out = heapless::Vec::new();
    let n = l.norm();
    if !(n > 0.0) {
        return out;
    }
    let l = l / n;
    // Orthonormal basis {p, q} of the line's points.
    let a = if l.x.abs() <= l.y.abs() && l.x.abs() <= l.z.abs() {
        Vector3::x()
    } else if l.y.abs() <= l.z.abs() {
        Vector3::y()
    } else {
        Vector3::z()
    };
    let p = l.cross(&a).normalize();
    let q = l.cross(&p);
    // (α p + β q)ᵀ C (α p + β q) = A α² + 2 B α β + C β².
    let ca = p.dot(&(conic * p));
    let cb = p.dot(&(conic * q));
    let cc = q.dot(&(conic * q));
    let mut disc = cb * cb - ca * cc;
    let tol = 1e-14 * (cb * cb + ca.abs() * cc.abs());
    if disc < 0.0 {
        if disc < -tol {
            return out;
        }
        disc = 0.0;
    }
    let root = libm::sqrt(disc);
    // Roots (α : β) without cancellation: w = −(B + sign(B)·√disc).
    let w = -(cb + if cb >= 0.0 { root } else { -root });
    let roots: [Vector2<f64>; 2] = if w == 0.0 {
        // B = 0 and disc = 0: A·C = 0, a double root on an axis.
        if ca.abs() <= cc.abs() {
            [Vector2::new(1.0, 0.0), Vector2::new(1.0, 0.0)]
        } else {
            [Vector2::new(0.0, 1.0), Vector2::new(0.0, 1.0)]
        }
    } else {
        // A α + (B ± √disc) β = 0 and (B ∓ √disc) α + C β = 0 give the
        // roots (w, A) and (C, w) as (α, β).
        [Vector2::new(w, ca), Vector2::new(cc, w)]
    };
    for r in roots {
        if r.norm() > 0.0 {
            let _ = out.push((p * r.x + q * r.y).normalize());
        }
    }
    out
}

/// Rotation whose columns are the orthonormal frame of the triangle with
/// edges `u`, `v`: `u/|u|`, then the in-plane normal, then the plane normal.
fn orthonormal_frame(u: &Vector3<f64>, v: &Vector3<f64>) -> Matrix3<f64> {
    let e1 = u.normalize();
    let e3 = u.cross(v).normalize();
    let e2 = e3.cross(&e1);
    Matrix3::from_columns(&[e1, e2, e3])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Rng;

    /// A unit bearing at most `max_off_axis` radians from the camera's +z.
    fn bearing_in_cone(rng: &mut Rng, max_off_axis: f64) -> Vector3<f64> {
        let cos_min = libm::cos(max_off_axis);
        let z = rng.uniform(cos_min, 1.0);
        let r = libm::sqrt((1.0 - z * z).max(0.0));
        let phi = rng.uniform(0.0, 2.0 * core::f64::consts::PI);
        Vector3::new(r * libm::cos(phi), r * libm::sin(phi), z)
    }

    fn random_pose(rng: &mut Rng, translation: f64) -> Se3 {
        let mut xi = Vector6::zeros();
        for k in 0..3 {
            xi[k] = rng.uniform(-translation, translation);
        }
        // A random rotation up to π about a random axis.
        let axis = Vector3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
        let angle = rng.uniform(0.0, core::f64::consts::PI);
        let w = axis * angle;
        let rot = So3::exp(&w);
        Se3::new(rot, Vector3::new(xi[0], xi[1], xi[2]))
    }

    struct Problem {
        T_cam_world: Se3,
        bearings: [Vector3<f64>; 3],
        points: [Vector3<f64>; 3],
    }

    fn random_problem(rng: &mut Rng, max_off_axis: f64) -> Problem {
        let T_cam_world = random_pose(rng, 5.0);
        let T_world_cam = T_cam_world.inverse();
        let mut bearings = [Vector3::zeros(); 3];
        let mut points = [Vector3::zeros(); 3];
        for k in 0..3 {
            bearings[k] = bearing_in_cone(rng, max_off_axis);
            let depth = rng.uniform(0.5, 20.0);
            points[k] = T_world_cam.transform_point(&(bearings[k] * depth));
        }
        Problem {
            T_cam_world,
            bearings,
            points,
        }
    }

    fn pose_distance(a: &Se3, b: &Se3) -> (f64, f64) {
        let dr = (a.rotation.matrix() - b.rotation.matrix()).abs().max();
        let dt = (a.translation - b.translation).abs().max();
        (dr, dt)
    }

    /// Sine of the worst angle between a bearing and `R xᵢ + t`, and the
    /// smallest `bearing · (R xᵢ + t)` (positive: in front).
    fn worst_fit(T: &Se3, p: &Problem) -> (f64, f64) {
        let mut sine: f64 = 0.0;
        let mut front = f64::INFINITY;
        for (b, x) in p.bearings.iter().zip(&p.points) {
            let pc = T.transform_point(x);
            sine = sine.max(b.cross(&pc).norm() / pc.norm());
            front = front.min(b.dot(&pc));
        }
        (sine, front)
    }

    /// Condition of the depth equations at the true depths: the smallest
    /// singular value of their Jacobian relative to the largest. Near the
    /// "danger cylinder" two solutions merge and no solver can be exact.
    fn conditioning(p: &Problem) -> f64 {
        let l: [f64; 3] =
            core::array::from_fn(|k| p.T_cam_world.transform_point(&p.points[k]).norm());
        let y = &p.bearings;
        let b = |i: usize, j: usize| -2.0 * y[i].dot(&y[j]);
        let mut jac = Matrix3::zeros();
        for (k, (i, j)) in [(0, 1), (0, 2), (1, 2)].into_iter().enumerate() {
            jac[(k, i)] = 2.0 * l[i] + b(i, j) * l[j];
            jac[(k, j)] = 2.0 * l[j] + b(i, j) * l[i];
        }
        let sv = jac.singular_values();
        sv.min() / sv.max()
    }

    /// Runs `count` random problems; returns (histogram of solution counts,
    /// problems skipped as ill-conditioned).
    fn check_random(seed: u64, count: usize, max_off_axis: f64) -> ([usize; 5], usize) {
        let mut rng = Rng::new(seed);
        let mut histogram = [0usize; 5];
        let mut skipped = 0;
        for n in 0..count {
            let p = random_problem(&mut rng, max_off_axis);
            let sols = p3p(&p.bearings, &p.points);
            histogram[sols.len()] += 1;
            // Every returned solution is a genuine solution.
            for s in &sols {
                let (sine, front) = worst_fit(s, &p);
                assert!(sine <= 1e-9, "problem {n}: solution off by sine {sine:e}");
                assert!(front > 0.0, "problem {n}: solution behind a bearing");
            }
            // Where two solutions nearly merge (the "danger cylinder"), the
            // problem itself amplifies the rounding of its input beyond
            // 1e-9; such problems are checked for genuineness only.
            if conditioning(&p) < 1e-6 {
                skipped += 1;
                continue;
            }
            // The true pose is among them.
            let best = sols
                .iter()
                .map(|s| pose_distance(s, &p.T_cam_world))
                .min_by(|a, b| (a.0 + a.1).total_cmp(&(b.0 + b.1)));
            let Some((dr, dt)) = best else {
                panic!("problem {n}: no solution");
            };
            assert!(
                dr <= 1e-9 && dt <= 1e-9,
                "problem {n}: rotation {dr:e}, translation {dt:e}"
            );
        }
        (histogram, skipped)
    }

    #[test]
    fn exact_on_noise_free_random_problems() {
        let (histogram, skipped) = check_random(1, 50_000, 60f64.to_radians());
        // Two- and four-solution configurations were both met.
        assert!(histogram[0] == 0, "histogram {histogram:?}");
        assert!(
            histogram[2] > 100 && histogram[4] > 10,
            "histogram {histogram:?}"
        );
        assert!(skipped < 50, "skipped {skipped}");
    }

    #[test]
    fn exact_on_fisheye_bearings_up_to_110_degrees_off_axis() {
        let (histogram, skipped) = check_random(2, 50_000, 110f64.to_radians());
        assert!(histogram[0] == 0, "histogram {histogram:?}");
        assert!(
            histogram[2] > 100 && histogram[4] > 10,
            "histogram {histogram:?}"
        );
        assert!(skipped < 50, "skipped {skipped}");
    }

    #[test]
    fn exact_with_every_bearing_behind_the_image_plane() {
        let mut rng = Rng::new(3);
        for n in 0..2000 {
            let T_cam_world = random_pose(&mut rng, 5.0);
            let T_world_cam = T_cam_world.inverse();
            let mut bearings = [Vector3::zeros(); 3];
            let mut points = [Vector3::zeros(); 3];
            for k in 0..3 {
                // 95° … 110° off the axis: z < 0.
                let mut b;
                loop {
                    b = bearing_in_cone(&mut rng, 110f64.to_radians());
                    if b.z < -libm::sin(5f64.to_radians()) {
                        break;
                    }
                }
                bearings[k] = b;
                points[k] = T_world_cam.transform_point(&(b * rng.uniform(0.5, 20.0)));
            }
            let p = Problem {
                T_cam_world,
                bearings,
                points,
            };
            let sols = p3p(&p.bearings, &p.points);
            for s in &sols {
                let (sine, front) = worst_fit(s, &p);
                assert!(sine <= 1e-9 && front > 0.0, "problem {n}");
            }
            if conditioning(&p) < 1e-6 {
                continue;
            }
            let found = sols.iter().any(|s| {
                let (dr, dt) = pose_distance(s, &p.T_cam_world);
                dr <= 1e-9 && dt <= 1e-9
            });
            assert!(
                found,
                "problem {n}: true pose not among {} solutions",
                sols.len()
            );
        }
    }

    /// Every solution branch: on problems with four solutions, each of the
    /// four is exact when it is itself taken as the truth (regenerate the
    /// bearings from it), so no branch carries a larger error.
    #[test]
    fn every_branch_of_four_solution_problems_is_exact() {
        let mut rng = Rng::new(4);
        let mut four = 0;
        while four < 200 {
            let p = random_problem(&mut rng, 110f64.to_radians());
            let sols = p3p(&p.bearings, &p.points);
            if sols.len() != 4 || conditioning(&p) < 1e-6 {
                continue;
            }
            four += 1;
            for s in &sols {
                // Each branch's own noise-free problem: its depths along the
                // same bearings. It must come back as one of the solutions.
                let q = Problem {
                    T_cam_world: *s,
                    bearings: core::array::from_fn(|k| s.transform_point(&p.points[k]).normalize()),
                    points: p.points,
                };
                let again = p3p(&q.bearings, &q.points);
                let found = again.iter().any(|a| {
                    let (dr, dt) = pose_distance(a, s);
                    dr <= 1e-9 && dt <= 1e-9
                });
                assert!(found, "a branch did not reproduce itself");
            }
        }
    }

    #[test]
    fn symmetric_configuration_has_its_four_known_solutions() {
        // An equilateral triangle seen from its axis, bearings 20° off axis
        // at 120° spacing, so c = cos(angle between bearings) > ½. With
        // λ₁ = λ₂ = u the equations give λ₃ = u (the truth) or u (2c − 1):
        // four solutions in closed form, the depths (u, u, u), and
        // (u, u, u (2c − 1)) with the odd one at each of the three places.
        let r = libm::tan(20f64.to_radians());
        let mut bearings = [Vector3::zeros(); 3];
        let mut points = [Vector3::zeros(); 3];
        for k in 0..3 {
            let phi = 2.0 * core::f64::consts::PI * k as f64 / 3.0;
            let d = Vector3::new(r * libm::cos(phi), r * libm::sin(phi), 1.0);
            bearings[k] = d.normalize();
            points[k] = d * 4.0;
        }
        let sols = p3p(&bearings, &points);
        let p = Problem {
            T_cam_world: Se3::identity(),
            bearings,
            points,
        };
        assert_eq!(sols.len(), 4);
        let u = points[0].norm();
        let c = bearings[0].dot(&bearings[1]);
        let mut expected = [
            Vector3::new(u, u, u),
            Vector3::new(u * (2.0 * c - 1.0), u, u),
            Vector3::new(u, u * (2.0 * c - 1.0), u),
            Vector3::new(u, u, u * (2.0 * c - 1.0)),
        ];
        for s in &sols {
            let (sine, front) = worst_fit(s, &p);
            assert!(sine <= 1e-12 && front > 0.0);
            let depths = Vector3::from_fn(|k, _| s.transform_point(&points[k]).norm());
            let hit = expected
                .iter()
                .position(|e| (e - depths).amax() <= 1e-9 * u)
                .unwrap_or_else(|| panic!("depths {depths:?} are none of the four"));
            // Each known solution is met once.
            expected[hit] = Vector3::repeat(f64::NAN);
        }
        assert!(sols.iter().any(|s| {
            let (dr, dt) = pose_distance(s, &Se3::identity());
            dr <= 1e-9 && dt <= 1e-9
        }));
    }

    #[test]
    fn symmetric_configuration_past_60_degrees_has_one_solution() {
        // Bearings 40° off axis: c < ½, so u (2c − 1) < 0 and only the true
        // pose remains.
        let r = libm::tan(40f64.to_radians());
        let mut bearings = [Vector3::zeros(); 3];
        let mut points = [Vector3::zeros(); 3];
        for k in 0..3 {
            let phi = 2.0 * core::f64::consts::PI * k as f64 / 3.0;
            let d = Vector3::new(r * libm::cos(phi), r * libm::sin(phi), 1.0);
            bearings[k] = d.normalize();
            points[k] = d * 4.0;
        }
        assert!(bearings[0].dot(&bearings[1]) < 0.5);
        let sols = p3p(&bearings, &points);
        assert_eq!(sols.len(), 1);
        let (dr, dt) = pose_distance(&sols[0], &Se3::identity());
        assert!(dr <= 1e-9 && dt <= 1e-9);
    }

    #[test]
    fn degenerate_input_gives_no_solution() {
        let b = [
            Vector3::new(0.1, 0.0, 1.0).normalize(),
            Vector3::new(0.0, 0.2, 1.0).normalize(),
            Vector3::new(-0.1, -0.1, 1.0).normalize(),
        ];
        let good = [
            Vector3::new(1.0, 0.0, 5.0),
            Vector3::new(0.0, 1.0, 5.0),
            Vector3::new(-1.0, -1.0, 6.0),
        ];
        let collinear = [
            Vector3::new(0.0, 0.0, 5.0),
            Vector3::new(1.0, 1.0, 6.0),
            Vector3::new(2.0, 2.0, 7.0),
        ];
        assert!(p3p(&b, &collinear).is_empty());
        let equal = [good[0], good[0], good[2]];
        assert!(p3p(&b, &equal).is_empty());
        let all_equal = [good[0]; 3];
        assert!(p3p(&b, &all_equal).is_empty());
        let mut nan = good;
        nan[1].y = f64::NAN;
        assert!(p3p(&b, &nan).is_empty());
        let mut inf = b;
        inf[2].x = f64::INFINITY;
        assert!(p3p(&inf, &good).is_empty());
        let parallel = [b[0], b[0], b[2]];
        assert!(p3p(&parallel, &good).is_empty());
        let zero = [b[0], Vector3::zeros(), b[2]];
        assert!(p3p(&zero, &good).is_empty());
    }

    #[test]
    fn non_unit_bearings_are_normalised() {
        let mut rng = Rng::new(9);
        let p = random_problem(&mut rng, 80f64.to_radians());
        let scaled = [
            p.bearings[0] * 3.0,
            p.bearings[1] * 0.2,
            p.bearings[2] * 10.0,
        ];
        let a = p3p(&p.bearings, &p.points);
        let b = p3p(&scaled, &p.points);
        assert_eq!(a.len(), b.len());
        for (s, t) in a.iter().zip(&b) {
            let (dr, dt) = pose_distance(s, t);
            assert!(dr < 1e-12 && dt < 1e-12);
        }
    }

    #[test]
    fn cubic_root_is_a_root() {
        let mut rng = Rng::new(11);
        for _ in 0..10_000 {
            let b = rng.uniform(-10.0, 10.0);
            let c = rng.uniform(-10.0, 10.0);
            let d = rng.uniform(-10.0, 10.0);
            let x = cubic_root(b, c, d);
            let h = ((x + b) * x + c) * x + d;
            let scale = 1.0 + x.abs() * x * x + (b * x * x).abs() + (c * x).abs() + d.abs();
            assert!(h.abs() <= 1e-13 * scale, "b {b} c {c} d {d}: h({x}) = {h}");
        }
        // Triple root and a flat inflection.
        assert!((cubic_root(-3.0, 3.0, -1.0) - 1.0).abs() < 1e-5);
        assert!((cubic_root(0.0, 0.0, -8.0) - 2.0).abs() < 1e-14);
    }
}

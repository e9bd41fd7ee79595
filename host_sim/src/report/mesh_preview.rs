//! The mesh preview: a software rendering of the fused mesh on the CPU,
//! an orthographic oblique view from above fitted to the mesh's bounds,
//! with a z-buffer, flat Lambert shading on the colour of each pixel's
//! height (the trajectory's ramp), supersampled for smooth edges.
//!
//! The view looks down at `elevation` from the horizontal towards the
//! azimuth `azimuth` (0 = the world's `+z`, positive towards `+x`); the
//! image's right is horizontal in the world, so the ground stays level.
//! By default the azimuth is chosen so that the mesh's longest horizontal
//! extent (its footprint's principal axis) runs across the image, turned
//! by [`AUTO_TWIST`] so that walls along it are seen at an angle.

use super::svg_trajectory::height_colour;
use crate::map::Mesh;

/// The background grey of the preview.
pub const BACKGROUND: [u8; 3] = [244, 244, 244];

/// How the preview looks at the mesh.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshView {
    /// Image columns.
    pub width: usize,
    /// Image rows.
    pub height: usize,
    /// Direction the view looks towards, radians about the vertical (0 =
    /// world `+z`, π/2 = world `+x`); `None`: chosen from the mesh (see
    /// the module doc).
    pub azimuth: Option<f64>,
    /// Angle of the view below the horizontal, radians (π/2 = straight
    /// down).
    pub elevation: f64,
    /// Samples per pixel along each axis (the image is rendered this many
    /// times larger and averaged down).
    pub supersample: usize,
    /// Triangles whose every vertex is higher than this (metres, height
    /// `−y`) are left out: a ceiling that would hide a room. `None` keeps
    /// everything.
    pub max_height: Option<f64>,
    /// Leave out the triangles seen from behind: those whose vertex
    /// normals (a TSDF mesh's point towards the side its surface was seen
    /// from) point away from the view on average. A street's near facade
    /// and a room's ceiling, seen from above, are their backs and no longer
    /// hide the rest. Ignored for a mesh without normals (every triangle is
    /// then drawn, lit from both sides).
    pub cull_back_faces: bool,
}

impl Default for MeshView {
    /// 800 × 500, the azimuth chosen from the mesh, 50° down, 2 × 2
    /// samples per pixel, backs culled, nothing left out by height.
    fn default() -> Self {
        Self {
            width: 800,
            height: 500,
            azimuth: None,
            elevation: 50f64.to_radians(),
            supersample: 2,
            max_height: None,
            cull_back_faces: true,
        }
    }
}

/// A rendered preview: `width × height` RGB pixels, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshImage {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `3 · width · height` bytes.
    pub rgb: Vec<u8>,
    /// Triangles drawn (finite, not left out by `max_height`).
    pub triangles: usize,
    /// The azimuth the view looked towards, radians (as in
    /// [`MeshView::azimuth`]).
    pub azimuth: f64,
}

/// How far the chosen azimuth turns from looking square onto the mesh's
/// principal axis, radians (30°).
pub const AUTO_TWIST: f64 = std::f64::consts::PI / 6.0;

/// The azimuth that lays the principal axis of the points' `(x, z)`
/// footprint (in [`render_mesh`]: the mesh's vertices, each weighing the
/// same) across the image, turned by [`AUTO_TWIST`]. The axis at
/// azimuth `θ` (direction `(sin θ, cos θ)` in `(x, z)`) maximises the
/// variance `sxx sin²θ + 2 sxz sinθ cosθ + szz cos²θ`, at
/// `tan 2θ = 2 sxz / (szz − sxx)`; the image's right `(cos a, −sin a)` is
/// along it for `a = θ − π/2`.
pub fn auto_azimuth<'a>(points: impl IntoIterator<Item = &'a [f32; 3]>) -> f64 {
    let (mut n, mut mx, mut mz, mut sxx, mut sxz, mut szz) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for p in points {
        // Welford's update of the means and co-moments.
        let (x, z) = (f64::from(p[0]), f64::from(p[2]));
        n += 1.0;
        let (dx, dz) = (x - mx, z - mz);
        mx += dx / n;
        mz += dz / n;
        sxx += dx * (x - mx);
        sxz += dx * (z - mz);
        szz += dz * (z - mz);
    }
    let theta = 0.5 * (2.0 * sxz).atan2(szz - sxx);
    theta - std::f64::consts::FRAC_PI_2 + AUTO_TWIST
}

/// The orthographic camera: world → `(column, row, depth)` in the
/// supersampled raster.
struct Projection {
    /// Rows of the rotation world → view: right, down, forward.
    axes: [[f64; 3]; 3],
    /// Raster pixels per metre.
    scale: f64,
    /// View `(right, down)` at the raster's centre, metres.
    centre: [f64; 2],
    /// Raster size.
    size: [f64; 2],
}

impl Projection {
    fn view(&self, p: [f32; 3]) -> [f64; 3] {
        let p = p.map(f64::from);
        self.axes.map(|a| a[0] * p[0] + a[1] * p[1] + a[2] * p[2])
    }

    fn raster(&self, v: [f64; 3]) -> [f32; 3] {
        [
            (0.5 * self.size[0] + (v[0] - self.centre[0]) * self.scale) as f32,
            (0.5 * self.size[1] + (v[1] - self.centre[1]) * self.scale) as f32,
            v[2] as f32,
        ]
    }
}

/// The view's axes as rows (world frame): right (horizontal), down,
/// forward (the direction looked in).
fn view_axes(azimuth: f64, elevation: f64) -> [[f64; 3]; 3] {
    let (sa, ca) = azimuth.sin_cos();
    let (se, ce) = elevation.sin_cos();
    // World up is −y: looking down is towards +y.
    let forward = [ce * sa, se, ce * ca];
    let right = [ca, 0.0, -sa];
    let down = cross(forward, right);
    [right, down, forward]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn normalise(a: [f64; 3]) -> [f64; 3] {
    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    if n > 0.0 {
        a.map(|c| c / n)
    } else {
        a
    }
}

/// The `q`-quantile of `values` (sorted here; `values` not empty).
fn quantile(values: &mut [f32], q: f64) -> f32 {
    let k = ((values.len() - 1) as f64 * q).round() as usize;
    let (_, v, _) = values.select_nth_unstable_by(k, f32::total_cmp);
    *v
}

/// The colour of the trajectory drawn over the mesh.
pub const PATH_COLOUR: [u8; 3] = [20, 20, 20];
/// How far behind the surface a point of the path may be and still be
/// drawn, metres (the path runs at the sensor's height over the ground it
/// mapped; a wall in front of it hides it).
pub const PATH_DEPTH_TOLERANCE_M: f32 = 0.25;

/// Renders `mesh` as `view` says, without a path: see
/// [`render_mesh_with_path`].
pub fn render_mesh(mesh: &Mesh, view: &MeshView) -> Option<MeshImage> {
    render_mesh_with_path(mesh, view, &[])
}

/// Renders `mesh` as `view` says (see the module doc), with `path` (world
/// points, metres: the trajectory) drawn over it as a 2-pixel line where
/// no surface hides it (non-finite points break the line); `None` when it has
/// no triangle to draw (empty, every vertex non-finite, all left out by
/// `max_height` or as backs, or a zero-sized image). The colour ramp spans the 2nd to
/// 98th percentile of the drawn vertices' heights (at least 0.1 m), so a
/// stray fragment does not wash it out.
pub fn render_mesh_with_path(mesh: &Mesh, view: &MeshView, path: &[[f64; 3]]) -> Option<MeshImage> {
    let ss = view.supersample.max(1);
    let (w, h) = (view.width * ss, view.height * ss);
    if w == 0 || h == 0 {
        return None;
    }
    let finite = |v: &[f32; 3]| v.iter().all(|c| c.is_finite());
    let vertex = |i: u32| mesh.vertices.get(i as usize).filter(|v| finite(v));
    let azimuth = view.azimuth.unwrap_or_else(|| {
        let step = mesh.vertices.len() / 100_000 + 1;
        auto_azimuth(mesh.vertices.iter().step_by(step).filter(|v| finite(v)))
    });
    let axes = view_axes(azimuth, view.elevation);
    let forward = axes[2];
    let normals = (view.cull_back_faces && mesh.normals.len() == mesh.vertices.len())
        .then_some(&mesh.normals);
    let faces_away = |t: &[u32; 3]| {
        normals.is_some_and(|n| {
            let along: f64 = t
                .iter()
                .map(|&i| {
                    let n = n[i as usize].map(f64::from);
                    n[0] * forward[0] + n[1] * forward[1] + n[2] * forward[2]
                })
                .sum();
            along > 0.0
        })
    };
    let kept: Vec<[u32; 3]> = mesh
        .triangles
        .iter()
        .filter(|t| {
            let (Some(a), Some(b), Some(c)) = (vertex(t[0]), vertex(t[1]), vertex(t[2])) else {
                return false;
            };
            let above = |m: f64| [a, b, c].iter().all(|p| -f64::from(p[1]) > m);
            !view.max_height.is_some_and(above) && !faces_away(t)
        })
        .copied()
        .collect();
    if kept.is_empty() {
        return None;
    }
    let mut used = vec![false; mesh.vertices.len()];
    for t in &kept {
        for &i in t {
            used[i as usize] = true;
        }
    }

    // Fit the view to the drawn vertices' bounds; each vertex is projected
    // once.
    let mut proj = Projection {
        axes,
        scale: 1.0,
        centre: [0.0; 2],
        size: [w as f64, h as f64],
    };
    let viewed: Vec<[f64; 3]> = mesh.vertices.iter().map(|&p| proj.view(p)).collect();
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for (q, _) in viewed.iter().zip(&used).filter(|(_, &u)| u) {
        for a in 0..2 {
            lo[a] = lo[a].min(q[a]);
            hi[a] = hi[a].max(q[a]);
        }
    }
    proj.centre = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
    let span = [(hi[0] - lo[0]).max(1e-6), (hi[1] - lo[1]).max(1e-6)];
    proj.scale = 0.92 * (w as f64 / span[0]).min(h as f64 / span[1]);
    let raster: Vec<[f32; 3]> = viewed.iter().map(|&q| proj.raster(q)).collect();
    // A sample of the drawn vertices' heights is enough for the
    // percentiles.
    let step = mesh.vertices.len() / 100_000 + 1;
    let mut heights: Vec<f32> = mesh
        .vertices
        .iter()
        .zip(&used)
        .step_by(step)
        .filter(|(_, &u)| u)
        .map(|(p, _)| -p[1])
        .collect();
    if heights.is_empty() {
        heights.push(-mesh.vertices[kept[0][0] as usize][1]);
    }
    let (h_lo, h_hi) = {
        let (a, b) = (quantile(&mut heights, 0.02), quantile(&mut heights, 0.98));
        let mid = 0.5 * (f64::from(a) + f64::from(b));
        let half = 0.5 * f64::from(b - a).max(0.1);
        (mid - half, mid + half)
    };

    // Rasterise: nearest triangle per raster pixel.
    let mut depth = vec![f32::INFINITY; w * h];
    let mut owner = vec![u32::MAX; w * h];
    for (id, v) in kept.iter().enumerate() {
        let [a, b, c] = v.map(|i| raster[i as usize]);
        let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        if !(area.abs() > 1e-12) {
            continue;
        }
        let inv = 1.0 / area;
        let x0 = a[0].min(b[0]).min(c[0]).floor().max(0.0) as usize;
        let y0 = a[1].min(b[1]).min(c[1]).floor().max(0.0) as usize;
        let x1 = (a[0].max(b[0]).max(c[0]).ceil() as usize).min(w);
        let y1 = (a[1].max(b[1]).max(c[1]).ceil() as usize).min(h);
        for y in y0..y1 {
            let py = y as f32 + 0.5;
            for x in x0..x1 {
                let px = x as f32 + 0.5;
                // Barycentric weights of a, b, c (signed areas / area).
                let wa = ((b[0] - px) * (c[1] - py) - (b[1] - py) * (c[0] - px)) * inv;
                let wb = ((c[0] - px) * (a[1] - py) - (c[1] - py) * (a[0] - px)) * inv;
                let wc = 1.0 - wa - wb;
                if wa < 0.0 || wb < 0.0 || wc < 0.0 {
                    continue;
                }
                let z = wa * a[2] + wb * b[2] + wc * c[2];
                let i = y * w + x;
                if z < depth[i] {
                    depth[i] = z;
                    owner[i] = id as u32;
                }
            }
        }
    }

    // Shade each seen triangle once: Lambert (two-sided) under a light
    // from over the viewer's left shoulder. Each sample takes the colour
    // of its own height (from its raster position and depth), so a large
    // triangle shows its slope.
    let up = [0.0, -1.0, 0.0];
    let [right, down, forward] = axes;
    let light = normalise([0, 1, 2].map(|k| -0.8 * forward[k] - 0.35 * right[k] + 0.45 * up[k]));
    let mut lambert_of: Vec<Option<f32>> = vec![None; kept.len()];
    let mut lambert = |id: u32| -> f32 {
        *lambert_of[id as usize].get_or_insert_with(|| {
            let v = kept[id as usize].map(|i| mesh.vertices[i as usize].map(f64::from));
            let e1 = [0, 1, 2].map(|k| v[1][k] - v[0][k]);
            let e2 = [0, 1, 2].map(|k| v[2][k] - v[0][k]);
            let n = normalise(cross(e1, e2));
            let cos = (n[0] * light[0] + n[1] * light[1] + n[2] * light[2]).abs();
            (0.3 + 0.7 * cos) as f32
        })
    };
    // Height −y of a raster sample: the view's inverse (its axes are
    // orthonormal rows) applied to (right, down, depth).
    let height_at = |x: usize, y: usize, z: f32| -> f64 {
        let r = proj.centre[0] + (x as f64 + 0.5 - 0.5 * proj.size[0]) / proj.scale;
        let d = proj.centre[1] + (y as f64 + 0.5 - 0.5 * proj.size[1]) / proj.scale;
        -(r * right[1] + d * down[1] + f64::from(z) * forward[1])
    };

    // The path, depth-tested against the surface, stamped as a square of
    // 2 output pixels per point along each segment.
    let mut on_path = vec![false; w * h];
    let to_raster = |p: &[f64; 3]| {
        p.iter()
            .all(|c| c.is_finite())
            .then(|| proj.raster(proj.view(p.map(|c| c as f32))))
    };
    for pair in path.windows(2) {
        let (Some(a), Some(b)) = (to_raster(&pair[0]), to_raster(&pair[1])) else {
            continue;
        };
        let steps = (b[0] - a[0]).abs().max((b[1] - a[1]).abs()).min(1e5).ceil() as usize + 1;
        let r = ss as isize;
        for k in 0..=steps {
            let f = k as f32 / steps as f32;
            let q = [0, 1, 2].map(|i| a[i] + f * (b[i] - a[i]));
            // The 2r × 2r samples whose centres lie nearest the point.
            let x0 = (q[0] - r as f32).round() as isize;
            let y0 = (q[1] - r as f32).round() as isize;
            for y in y0.max(0)..(y0 + 2 * r).min(h as isize) {
                for x in x0.max(0)..(x0 + 2 * r).min(w as isize) {
                    let i = y as usize * w + x as usize;
                    if q[2] <= depth[i] + PATH_DEPTH_TOLERANCE_M {
                        on_path[i] = true;
                    }
                }
            }
        }
    }

    // Average the supersamples down.
    let mut rgb = Vec::with_capacity(view.width * view.height * 3);
    let n = (ss * ss) as f32;
    for oy in 0..view.height {
        for ox in 0..view.width {
            let mut sum = [0f32; 3];
            for sy in 0..ss {
                for sx in 0..ss {
                    let (x, y) = (ox * ss + sx, oy * ss + sy);
                    let id = owner[y * w + x];
                    let c = if on_path[y * w + x] {
                        PATH_COLOUR.map(f32::from)
                    } else if id == u32::MAX {
                        BACKGROUND.map(f32::from)
                    } else {
                        let t = (height_at(x, y, depth[y * w + x]) - h_lo) / (h_hi - h_lo);
                        let k = lambert(id);
                        height_colour(t).map(|c| f32::from(c) * k)
                    };
                    for k in 0..3 {
                        sum[k] += c[k];
                    }
                }
            }
            rgb.extend(sum.map(|s| (s / n).round().clamp(0.0, 255.0) as u8));
        }
    }
    Some(MeshImage {
        width: view.width,
        height: view.height,
        rgb,
        triangles: kept.len(),
        azimuth,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A horizontal quad `x ∈ [x0, x1]`, `z ∈ [z0, z1]` at height `−y`.
    fn quad(mesh: &mut Mesh, [x0, x1]: [f32; 2], [z0, z1]: [f32; 2], height: f32) {
        let base = mesh.vertices.len() as u32;
        let y = -height;
        mesh.vertices
            .extend([[x0, y, z0], [x1, y, z0], [x1, y, z1], [x0, y, z1]]);
        mesh.triangles
            .extend([[base, base + 1, base + 2], [base, base + 2, base + 3]]);
    }

    fn top_down(width: usize, height: usize) -> MeshView {
        MeshView {
            width,
            height,
            azimuth: Some(0.0),
            elevation: std::f64::consts::FRAC_PI_2,
            supersample: 1,
            max_height: None,
            cull_back_faces: true,
        }
    }

    fn pixel(img: &MeshImage, col: usize, row: usize) -> [u8; 3] {
        let i = 3 * (row * img.width + col);
        [img.rgb[i], img.rgb[i + 1], img.rgb[i + 2]]
    }

    #[test]
    fn a_quad_seen_from_above_lights_its_rectangle() {
        // 2 m × 1 m onto 200 × 100: fitted at 0.92 of the image, 184 × 92
        // pixels centred, cols 8..192, rows 4..96.
        let mut mesh = Mesh::default();
        quad(&mut mesh, [0.0, 2.0], [0.0, 1.0], 0.0);
        let img = render_mesh(&mesh, &top_down(200, 100)).unwrap();
        assert_eq!(img.triangles, 2);
        let lit = |c, r| pixel(&img, c, r) != BACKGROUND;
        let count = (0..100)
            .flat_map(|r| (0..200).map(move |c| (c, r)))
            .filter(|&(c, r)| lit(c, r))
            .count();
        assert_eq!(count, 184 * 92);
        for (c, r) in [(8, 4), (191, 4), (8, 95), (191, 95), (100, 50)] {
            assert!(lit(c, r), "({c}, {r}) is inside");
        }
        for (c, r) in [(7, 50), (192, 50), (100, 3), (100, 96), (0, 0)] {
            assert!(!lit(c, r), "({c}, {r}) is outside");
        }
    }

    #[test]
    fn the_nearer_surface_hides_the_farther() {
        // A 4 m floor and, 1 m above its middle, a 1 m table top: from
        // above the table hides the floor; it is higher, so redder.
        let mut mesh = Mesh::default();
        quad(&mut mesh, [0.0, 4.0], [0.0, 4.0], 0.0);
        quad(&mut mesh, [1.5, 2.5], [1.5, 2.5], 1.0);
        let img = render_mesh(&mesh, &top_down(100, 100)).unwrap();
        let table = pixel(&img, 50, 50);
        let floor = pixel(&img, 20, 20);
        assert!(table[0] > table[2], "table is high, red: {table:?}");
        assert!(floor[2] > floor[0], "floor is low, blue: {floor:?}");
        // The table drawn first: the z-buffer still shows it.
        mesh.triangles.rotate_left(2);
        let again = render_mesh(&mesh, &top_down(100, 100)).unwrap();
        assert_eq!(again.rgb, img.rgb);
        // Left out above 0.5 m: the floor shows through.
        let no_table = MeshView {
            max_height: Some(0.5),
            ..top_down(100, 100)
        };
        let img = render_mesh(&mesh, &no_table).unwrap();
        assert_eq!(img.triangles, 2);
        // (the ramp now spans the floor alone, so compare with the floor
        // elsewhere in this image).
        assert_eq!(pixel(&img, 50, 50), pixel(&img, 20, 20));
    }

    #[test]
    fn the_oblique_view_sees_a_wall_facing_it() {
        // A wall in the plane z = 0 seen from −z: the default view looks
        // towards +z, 50° down, so it covers the middle of the image.
        let mesh = Mesh {
            vertices: vec![
                [-1.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [1.0, -2.0, 0.0],
                [-1.0, -2.0, 0.0],
            ],
            normals: vec![],
            triangles: vec![[0, 1, 2], [0, 2, 3]],
        };
        let img = render_mesh(&mesh, &MeshView::default()).unwrap();
        assert_eq!(
            (img.width, img.height, img.rgb.len()),
            (800, 500, 800 * 500 * 3)
        );
        assert_ne!(pixel(&img, 400, 250), BACKGROUND);
        assert_eq!(pixel(&img, 0, 0), BACKGROUND);
    }

    #[test]
    fn nothing_to_draw_is_none() {
        assert!(render_mesh(&Mesh::default(), &MeshView::default()).is_none());
        let bad = Mesh {
            vertices: vec![[f32::NAN, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
            normals: vec![],
            triangles: vec![[0, 1, 2], [0, 1, 7]],
        };
        assert!(render_mesh(&bad, &MeshView::default()).is_none());
        let mut mesh = Mesh::default();
        quad(&mut mesh, [0.0, 1.0], [0.0, 1.0], 0.0);
        let empty = MeshView {
            width: 0,
            ..MeshView::default()
        };
        assert!(render_mesh(&mesh, &empty).is_none());
        // A degenerate (zero-area) mesh still renders, as background.
        let line = Mesh {
            vertices: vec![[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]],
            normals: vec![],
            triangles: vec![[0, 1, 2]],
        };
        let img = render_mesh(&line, &MeshView::default()).unwrap();
        assert!(img.rgb.chunks(3).all(|c| c == BACKGROUND));
    }

    /// The columns and rows the lit pixels of `img` span.
    fn lit_span(img: &MeshImage) -> (usize, usize) {
        let lit: Vec<(usize, usize)> = (0..img.height)
            .flat_map(|r| (0..img.width).map(move |c| (c, r)))
            .filter(|&(c, r)| pixel(img, c, r) != BACKGROUND)
            .collect();
        let span = |f: fn(&(usize, usize)) -> usize| {
            lit.iter().map(f).max().unwrap() - lit.iter().map(f).min().unwrap() + 1
        };
        (span(|p| p.0), span(|p| p.1))
    }

    #[test]
    fn the_chosen_azimuth_lays_a_long_mesh_across_the_image() {
        // A 20 m × 1 m strip along x, along z, and along the diagonal:
        // each time its length runs across the image (its ends touch the
        // fitted width, 0.92 of 800 columns), not down it.
        use std::f32::consts::FRAC_1_SQRT_2;
        for (axis, degrees) in [
            ([1.0f32, 0.0], 90.0),
            ([0.0, 1.0], 0.0),
            ([FRAC_1_SQRT_2, FRAC_1_SQRT_2], 45.0),
        ] {
            let (along, across) = (axis, [-axis[1], axis[0]]);
            let corner = |a: f32, b: f32| {
                [
                    10.0 * a * along[0] + 0.5 * b * across[0],
                    0.0,
                    10.0 * a * along[1] + 0.5 * b * across[1],
                ]
            };
            let mesh = Mesh {
                vertices: vec![
                    corner(-1.0, -1.0),
                    corner(1.0, -1.0),
                    corner(1.0, 1.0),
                    corner(-1.0, 1.0),
                ],
                normals: vec![],
                triangles: vec![[0, 1, 2], [0, 2, 3]],
            };
            let expected = (degrees - 90.0f64).to_radians() + AUTO_TWIST;
            // The axis has no sign: equal modulo π.
            let same_axis = |a: f64| {
                let d = (a - expected).rem_euclid(std::f64::consts::PI);
                !(1e-3..=std::f64::consts::PI - 1e-3).contains(&d)
            };
            let azimuth = auto_azimuth(&mesh.vertices);
            assert!(same_axis(azimuth), "{axis:?}: {azimuth} vs {expected}");
            let img = render_mesh(&mesh, &MeshView::default()).unwrap();
            assert!(
                same_axis(img.azimuth),
                "{axis:?}: {} vs {expected}",
                img.azimuth
            );
            let (cols, rows) = lit_span(&img);
            assert!(cols >= 730 && rows < cols / 2, "{axis:?}: {cols} × {rows}");
        }
    }

    #[test]
    fn backs_are_culled_where_normals_say_so() {
        // A floor whose normals point up (seen from above: its front) and a
        // ceiling 2 m above it whose normals point down (its back).
        let mut mesh = Mesh::default();
        quad(&mut mesh, [0.0, 4.0], [0.0, 4.0], 0.0);
        quad(&mut mesh, [0.0, 4.0], [0.0, 4.0], 2.0);
        let (up, down) = ([0.0, -1.0, 0.0], [0.0, 1.0, 0.0]);
        mesh.normals = vec![up, up, up, up, down, down, down, down];
        let culled = render_mesh(&mesh, &top_down(50, 50)).unwrap();
        assert_eq!(culled.triangles, 2);
        // The floor is all there is: its own ramp, mid-colour.
        let mut floor = mesh.clone();
        floor.vertices.truncate(4);
        floor.normals.truncate(4);
        floor.triangles.truncate(2);
        assert_eq!(
            culled.rgb,
            render_mesh(&floor, &top_down(50, 50)).unwrap().rgb
        );
        // Without culling, or without normals, the ceiling hides it.
        let both = MeshView {
            cull_back_faces: false,
            ..top_down(50, 50)
        };
        assert_eq!(render_mesh(&mesh, &both).unwrap().triangles, 4);
        mesh.normals.clear();
        let img = render_mesh(&mesh, &top_down(50, 50)).unwrap();
        assert_eq!(img.triangles, 4);
        let ceiling = pixel(&img, 25, 25);
        assert!(
            ceiling[0] > ceiling[2],
            "the high ceiling is red: {ceiling:?}"
        );
        // Only backs: nothing to draw.
        floor.normals = vec![down; 4];
        assert!(render_mesh(&floor, &top_down(50, 50)).is_none());
    }

    #[test]
    fn the_path_shows_where_nothing_hides_it() {
        // A 4 m floor seen from above, a path 1.5 m over it along x at
        // z = 2 and one 1 m under it along z at x = 1.
        let mut mesh = Mesh::default();
        quad(&mut mesh, [0.0, 4.0], [0.0, 4.0], 0.0);
        let over = [[0.5, -1.5, 2.0], [3.5, -1.5, 2.0]];
        let under = [[1.0, 1.0, 0.5], [1.0, 1.0, 3.5]];
        let view = top_down(100, 100);
        let plain = render_mesh(&mesh, &view).unwrap();
        let img = render_mesh_with_path(&mesh, &view, &over).unwrap();
        // z = 2 is the middle row; x from 0.5 to 3.5 m is columns 15…84.
        assert_eq!(pixel(&img, 50, 50), PATH_COLOUR);
        assert_eq!(pixel(&img, 20, 49), PATH_COLOUR);
        assert_eq!(pixel(&img, 50, 30), pixel(&plain, 50, 30));
        assert_eq!(pixel(&img, 90, 50), pixel(&plain, 90, 50));
        let dark = img.rgb.chunks(3).filter(|c| *c == PATH_COLOUR).count();
        assert!((2 * 68..=2 * 74).contains(&dark), "{dark} path pixels");
        // Under the floor: hidden.
        let hidden = render_mesh_with_path(&mesh, &view, &under).unwrap();
        assert_eq!(hidden.rgb, plain.rgb);
        // A non-finite point breaks the line instead of drawing it.
        let broken = [over[0], [f64::NAN, 0.0, 0.0], over[1]];
        assert_eq!(
            render_mesh_with_path(&mesh, &view, &broken).unwrap().rgb,
            plain.rgb
        );
    }
}

//! The top view of the trajectory (the paper's Fig. 1) as an inline SVG:
//! the estimate as a polyline coloured by height, the ground truth beside
//! it as a thin grey line, keyframes as dots, start and end marked, lost
//! frame sets as red crosses, on a metre grid with a scale bar and a
//! colour bar; after loop closing, the closed trajectory as a thin blue
//! line and every accepted loop as a dashed magenta link between its two
//! frame sets.
//!
//! The view looks down the world's `+y` (the rig frame is y-down, so this
//! is from above): world `x` is to the right, world `z` up the page, one
//! scale for both axes (a square stays a square).

use super::data::{ReportPose, TrackingState};
use crate::depth::colour::turbo;
use std::fmt::Write;

/// Width of the whole figure, pixels.
pub const FIGURE_WIDTH: f64 = 800.0;
/// The smallest extent of the plotted area, metres: a single pose or
/// identical poses are shown on a 1 m field, not divided by zero.
pub const MIN_SPAN_M: f64 = 1.0;
/// The smallest height interval the colour ramp spans, metres: a flat
/// trajectory (a car's) is one colour, not its centimetre noise stretched
/// over the whole ramp.
pub const MIN_HEIGHT_SPAN_M: f64 = 0.1;
/// Distinct colours of the estimate's polyline (segments of one level are
/// one `<polyline>`, which keeps thousands of poses small).
const LEVELS: usize = 32;
/// Margins around the plot area: left, right (colour bar), top, bottom
/// (scale bar and two legend rows), pixels.
const MARGIN: [f64; 4] = [56.0, 104.0, 16.0, 82.0];
/// Points closer than this to the last drawn one are left out, pixels.
const MIN_STEP_PX: f64 = 0.5;

/// The colour of the height ramp at `t ∈ [0, 1]` (0 low = blue, 1 high =
/// red; turbo without its dark ends). NaN is the middle.
pub fn height_colour(t: f64) -> [u8; 3] {
    let t = if t.is_nan() { 0.5 } else { t.clamp(0.0, 1.0) };
    turbo((0.1 + 0.8 * t) as f32)
}

/// `#rrggbb` of `rgb`.
fn hex(rgb: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", rgb[0], rgb[1], rgb[2])
}

/// The height interval the colour ramp spans: the heights' range, widened
/// about its middle to [`MIN_HEIGHT_SPAN_M`]; `(−0.05, 0.05)` with no
/// finite height.
pub fn height_range(heights: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = heights
        .into_iter()
        .filter(|h| h.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), h| {
            (lo.min(h), hi.max(h))
        });
    if lo > hi {
        return (-MIN_HEIGHT_SPAN_M / 2.0, MIN_HEIGHT_SPAN_M / 2.0);
    }
    let mid = 0.5 * (lo + hi);
    let half = 0.5 * (hi - lo).max(MIN_HEIGHT_SPAN_M);
    (mid - half, mid + half)
}

/// The smallest of 1, 2, 5 × 10^k at least `raw` (a grid step, metres).
pub fn nice_step(raw: f64) -> f64 {
    if !(raw > 0.0 && raw.is_finite()) {
        return 1.0;
    }
    let base = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * base)
        .find(|&s| s >= raw * (1.0 - 1e-9))
        .unwrap_or(10.0 * base)
}

/// `v` with as many decimals as the step `step` needs.
fn label(v: f64, step: f64) -> String {
    let decimals = (-step.log10().floor()).clamp(0.0, 6.0) as usize;
    let v = if v.abs() < step * 1e-6 { 0.0 } else { v };
    format!("{v:.decimals$}")
}

/// The mapping of world points onto the figure: one scale for `x` and
/// `z`, fitted to the points' bounds (at least [`MIN_SPAN_M`] each way,
/// 5 % margin), centred.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TopView {
    /// Pixels per metre.
    pub scale: f64,
    /// World `(x, z)` at the plot area's centre, metres.
    pub centre: [f64; 2],
    /// The plot area `[left, top, width, height]`, pixels.
    pub plot: [f64; 4],
}

impl TopView {
    /// The view of `points` (world, metres; non-finite ones ignored): the
    /// plot area is [`FIGURE_WIDTH`] less the margins wide, and as high as
    /// the points' aspect asks, between 240 and 640 pixels.
    pub fn fit(points: impl IntoIterator<Item = [f64; 3]>) -> Self {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for p in points
            .into_iter()
            .filter(|p| p.iter().all(|c| c.is_finite()))
        {
            for (k, c) in [p[0], p[2]].into_iter().enumerate() {
                lo[k] = lo[k].min(c);
                hi[k] = hi[k].max(c);
            }
        }
        if lo[0] > hi[0] {
            (lo, hi) = ([0.0; 2], [0.0; 2]);
        }
        let centre = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
        let span = [0, 1].map(|k| (hi[k] - lo[k]).max(MIN_SPAN_M) * 1.1);
        let width = FIGURE_WIDTH - MARGIN[0] - MARGIN[1];
        let height = (width * span[1] / span[0]).clamp(240.0, 640.0);
        let scale = (width / span[0]).min(height / span[1]);
        Self {
            scale,
            centre,
            plot: [MARGIN[0], MARGIN[2], width, height],
        }
    }

    /// The figure coordinates `(column, row)` of world point `p`, pixels.
    pub fn to_svg(&self, p: [f64; 3]) -> (f64, f64) {
        let [left, top, w, h] = self.plot;
        (
            left + 0.5 * w + (p[0] - self.centre[0]) * self.scale,
            top + 0.5 * h - (p[2] - self.centre[1]) * self.scale,
        )
    }

    /// The world `(x, z)` ranges the plot area shows, metres.
    fn world_ranges(&self) -> [[f64; 2]; 2] {
        let [_, _, w, h] = self.plot;
        let (hx, hz) = (0.5 * w / self.scale, 0.5 * h / self.scale);
        [
            [self.centre[0] - hx, self.centre[0] + hx],
            [self.centre[1] - hz, self.centre[1] + hz],
        ]
    }

    /// The figure's total height, pixels.
    pub fn figure_height(&self) -> f64 {
        self.plot[3] + MARGIN[2] + MARGIN[3]
    }
}

/// Appends `points` (figure pixels) as the `points` attribute's text,
/// leaving out points within [`MIN_STEP_PX`] of the last one kept (the
/// last point is always kept).
fn push_points(out: &mut String, points: &[(f64, f64)]) {
    let mut last: Option<(f64, f64)> = None;
    for (i, &(x, y)) in points.iter().enumerate() {
        let is_last = i + 1 == points.len();
        if let Some((lx, ly)) = last {
            if !is_last && (x - lx).hypot(y - ly) < MIN_STEP_PX {
                continue;
            }
        }
        if last.is_some() {
            out.push(' ');
        }
        let _ = write!(out, "{x:.1},{y:.1}");
        last = Some((x, y));
    }
}

/// The SVG (a complete `<svg>` element) of the top view of `trajectory`
/// with `ground_truth` beside it (see the module doc). Non-finite
/// positions are left out; with no finite pose the figure says so.
pub fn trajectory_svg(trajectory: &[ReportPose], ground_truth: Option<&[[f64; 3]]>) -> String {
    trajectory_svg_with_loops(trajectory, ground_truth, &LoopOverlay::default())
}

/// What loop closing adds to the top view.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoopOverlay {
    /// Rig positions after loop closing (world, metres), one per frame set
    /// like the trajectory; `None` when loop closing did not run.
    pub closed: Option<Vec<[f64; 3]>>,
    /// Accepted loops as pairs of frame-set indices into the trajectory
    /// (query, candidate).
    pub loops: Vec<[usize; 2]>,
}

/// [`trajectory_svg`] with the closed trajectory and the loops of
/// `overlay` drawn over it (loops link the closed positions where there
/// are any, else the estimate's; a loop naming a frame set outside the
/// trajectory is left out).
pub fn trajectory_svg_with_loops(
    trajectory: &[ReportPose],
    ground_truth: Option<&[[f64; 3]]>,
    overlay: &LoopOverlay,
) -> String {
    let finite = |p: &[f64; 3]| p.iter().all(|c| c.is_finite());
    let est: Vec<&ReportPose> = trajectory.iter().filter(|p| finite(&p.position)).collect();
    let gt: Vec<[f64; 3]> = ground_truth
        .unwrap_or(&[])
        .iter()
        .copied()
        .filter(finite)
        .collect();
    let closed: Vec<[f64; 3]> = overlay
        .closed
        .as_deref()
        .unwrap_or(&[])
        .iter()
        .copied()
        .filter(finite)
        .collect();
    let view = TopView::fit(
        est.iter()
            .map(|p| p.position)
            .chain(gt.iter().copied())
            .chain(closed.iter().copied()),
    );
    let (lo, hi) = height_range(est.iter().map(|p| -p.position[1]));
    let [left, top, pw, ph] = view.plot;
    let fh = view.figure_height();
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" class="trajectory" width="{FIGURE_WIDTH}" height="{fh:.0}" viewBox="0 0 {FIGURE_WIDTH} {fh:.0}" font-family="sans-serif" font-size="11">"#
    );
    s.push_str("<title>Top view of the trajectory</title>");
    let _ = write!(
        s,
        r##"<rect x="{left}" y="{top}" width="{pw}" height="{ph:.1}" fill="#fafafa" stroke="#999"/>"##
    );

    // Metre grid with labels on the left and bottom edges.
    let [xr, zr] = view.world_ranges();
    let step = nice_step((xr[1] - xr[0]).max(zr[1] - zr[0]) / 8.0);
    s.push_str(r##"<g stroke="#ddd" stroke-width="1">"##);
    let mut labels = String::new();
    let mut k = (xr[0] / step).ceil();
    while k * step <= xr[1] {
        let (x, _) = view.to_svg([k * step, 0.0, 0.0]);
        let _ = write!(
            s,
            r#"<line x1="{x:.1}" y1="{top}" x2="{x:.1}" y2="{:.1}"/>"#,
            top + ph
        );
        let _ = write!(
            labels,
            r#"<text x="{x:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
            top + ph + 13.0,
            label(k * step, step)
        );
        k += 1.0;
    }
    let mut k = (zr[0] / step).ceil();
    while k * step <= zr[1] {
        let (_, y) = view.to_svg([0.0, 0.0, k * step]);
        let _ = write!(
            s,
            r#"<line x1="{left}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}"/>"#,
            left + pw
        );
        let _ = write!(
            labels,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"#,
            left - 4.0,
            y + 4.0,
            label(k * step, step)
        );
        k += 1.0;
    }
    s.push_str("</g><g fill=\"#555\">");
    s.push_str(&labels);
    let _ = write!(
        s,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">x (m)</text><text x="12" y="{:.1}" text-anchor="middle" transform="rotate(-90 12 {:.1})">z (m)</text></g>"#,
        left + 0.5 * pw,
        top + ph + 27.0,
        top + 0.5 * ph,
        top + 0.5 * ph
    );

    if est.is_empty() && gt.is_empty() {
        let _ = write!(
            s,
            r##"<text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="14" fill="#a00">no poses</text>"##,
            left + 0.5 * pw,
            top + 0.5 * ph
        );
    }

    // Ground truth: one thin grey polyline.
    if gt.len() > 1 {
        s.push_str(r##"<polyline class="ground-truth" fill="none" stroke="#666" stroke-width="1.2" points=""##);
        let pts: Vec<(f64, f64)> = gt.iter().map(|&p| view.to_svg(p)).collect();
        push_points(&mut s, &pts);
        s.push_str("\"/>");
    }

    // The estimate: one polyline per run of segments of one colour level
    // (a segment takes the level of its mean height).
    let level =
        |h: f64| (((h - lo) / (hi - lo)).clamp(0.0, 1.0) * (LEVELS - 1) as f64).round() as usize;
    let pts: Vec<(f64, f64)> = est.iter().map(|p| view.to_svg(p.position)).collect();
    let seg_level: Vec<usize> = est
        .windows(2)
        .map(|w| level(-0.5 * (w[0].position[1] + w[1].position[1])))
        .collect();
    s.push_str(r#"<g class="estimate" fill="none" stroke-width="2.2" stroke-linejoin="round" stroke-linecap="round">"#);
    let mut start = 0;
    while start < seg_level.len() {
        let mut end = start;
        while end + 1 < seg_level.len() && seg_level[end + 1] == seg_level[start] {
            end += 1;
        }
        let colour = hex(height_colour(seg_level[start] as f64 / (LEVELS - 1) as f64));
        let _ = write!(s, r#"<polyline stroke="{colour}" points=""#);
        push_points(&mut s, &pts[start..=end + 1]);
        s.push_str("\"/>");
        start = end + 1;
    }
    s.push_str("</g>");

    // After loop closing: the closed trajectory and the loops.
    if closed.len() > 1 {
        s.push_str(r##"<polyline class="closed" fill="none" stroke="#1f5fbf" stroke-width="1.4" points=""##);
        let pts: Vec<(f64, f64)> = closed.iter().map(|&p| view.to_svg(p)).collect();
        push_points(&mut s, &pts);
        s.push_str("\"/>");
    }
    let at = |i: usize| -> Option<[f64; 3]> {
        match overlay.closed.as_deref() {
            Some(c) => c.get(i).copied(),
            None => trajectory.get(i).map(|p| p.position),
        }
        .filter(finite)
    };
    s.push_str(r##"<g class="loops" stroke="#c0c" stroke-width="1.6" fill="#c0c">"##);
    for &[q, c] in &overlay.loops {
        let (Some(a), Some(b)) = (at(q), at(c)) else {
            continue;
        };
        let ((xa, ya), (xb, yb)) = (view.to_svg(a), view.to_svg(b));
        let _ = write!(
            s,
            r#"<g class="loop"><title>loop: frame set {q} → {c}</title><line x1="{xa:.1}" y1="{ya:.1}" x2="{xb:.1}" y2="{yb:.1}" stroke-dasharray="4 3"/><circle cx="{xa:.1}" cy="{ya:.1}" r="2.6"/><circle cx="{xb:.1}" cy="{yb:.1}" r="2.6"/></g>"#
        );
    }
    s.push_str("</g>");

    // Keyframes, lost frame sets, start and end.
    s.push_str(r##"<g class="keyframes" fill="#fff" stroke="#222" stroke-width="0.8">"##);
    for (p, &(x, y)) in est.iter().zip(&pts) {
        if p.keyframe {
            let _ = write!(s, r#"<circle cx="{x:.1}" cy="{y:.1}" r="2.2"/>"#);
        }
    }
    s.push_str(r##"</g><g class="lost" stroke="#d00" stroke-width="1.4">"##);
    for (p, &(x, y)) in est.iter().zip(&pts) {
        if p.state == TrackingState::Lost {
            let _ = write!(
                s,
                r#"<path d="M{:.1},{:.1}l6,6m0,-6l-6,6"/>"#,
                x - 3.0,
                y - 3.0
            );
        }
    }
    s.push_str("</g>");
    if let (Some(&(x0, y0)), Some(&(x1, y1))) = (pts.first(), pts.last()) {
        let _ = write!(
            s,
            r##"<circle class="start" cx="{x0:.1}" cy="{y0:.1}" r="5" fill="#2a2" stroke="#fff" stroke-width="1.5"><title>start</title></circle><rect class="end" x="{:.1}" y="{:.1}" width="9" height="9" fill="#c22" stroke="#fff" stroke-width="1.5"><title>end</title></rect>"##,
            x1 - 4.5,
            y1 - 4.5
        );
    }

    // Scale bar and legend under the plot.
    let bar = step * view.scale;
    let by = top + ph + 44.0;
    let _ = write!(
        s,
        r##"<g class="scale-bar"><path d="M{left},{by}h{bar:.1}" stroke="#000" stroke-width="3"/><text x="{:.1}" y="{:.1}">{} m</text></g>"##,
        left + bar + 6.0,
        by + 4.0,
        label(step, step)
    );
    let lx = left + bar + 70.0;
    let _ = write!(
        s,
        r##"<g class="legend" fill="#333"><path d="M{lx:.1},{by}h24" stroke="{}" stroke-width="2.2"/><text x="{:.1}" y="{:.1}">estimate</text><path d="M{:.1},{by}h24" stroke="#666" stroke-width="1.2"/><text x="{:.1}" y="{:.1}">ground truth{}</text><circle cx="{:.1}" cy="{by}" r="2.2" fill="#fff" stroke="#222" stroke-width="0.8"/><text x="{:.1}" y="{:.1}">keyframe</text><circle cx="{:.1}" cy="{by}" r="5" fill="#2a2"/><text x="{:.1}" y="{:.1}">start</text><rect x="{:.1}" y="{:.1}" width="9" height="9" fill="#c22"/><text x="{:.1}" y="{:.1}">end</text></g>"##,
        hex(height_colour(0.5)),
        lx + 28.0,
        by + 4.0,
        lx + 90.0,
        lx + 118.0,
        by + 4.0,
        if gt.is_empty() { " (none)" } else { "" },
        lx + 235.0,
        lx + 242.0,
        by + 4.0,
        lx + 310.0,
        lx + 318.0,
        by + 4.0,
        lx + 355.0,
        by - 4.5,
        lx + 368.0,
        by + 4.0,
    );
    if overlay.closed.is_some() {
        // A second legend row, under the first.
        let (x, y) = (lx, by + 18.0);
        let _ = write!(
            s,
            r##"<g class="legend-loops" fill="#333"><path d="M{x:.1},{y:.1}h24" stroke="#1f5fbf" stroke-width="1.4"/><text x="{:.1}" y="{:.1}">after loop closing</text><path d="M{:.1},{y:.1}h24" stroke="#c0c" stroke-width="1.6" stroke-dasharray="4 3"/><text x="{:.1}" y="{:.1}">loop ({})</text></g>"##,
            x + 28.0,
            y + 4.0,
            x + 150.0,
            x + 178.0,
            y + 4.0,
            overlay.loops.len()
        );
    }

    // Colour bar: height, low at the bottom.
    let cx = left + pw + 22.0;
    let (cy, ch) = (top + 14.0, (ph - 28.0).min(260.0));
    s.push_str(r#"<defs><linearGradient id="height-ramp" x1="0" y1="1" x2="0" y2="0">"#);
    for i in 0..=10 {
        let t = i as f64 / 10.0;
        let _ = write!(
            s,
            r#"<stop offset="{t:.1}" stop-color="{}"/>"#,
            hex(height_colour(t))
        );
    }
    let tick = nice_step((hi - lo) / 5.0);
    let _ = write!(
        s,
        r##"</linearGradient></defs><g class="colour-bar"><text x="{cx:.1}" y="{:.1}" fill="#333">height (m)</text><rect x="{cx:.1}" y="{cy:.1}" width="14" height="{ch:.1}" fill="url(#height-ramp)" stroke="#999"/>"##,
        cy - 4.0
    );
    let mut k = (lo / tick).ceil();
    while k * tick <= hi + 1e-9 * tick {
        let y = cy + ch * (1.0 - (k * tick - lo) / (hi - lo));
        let _ = write!(
            s,
            r##"<path d="M{:.1},{y:.1}h4" stroke="#333"/><text x="{:.1}" y="{:.1}" fill="#333">{}</text>"##,
            cx + 14.0,
            cx + 21.0,
            y + 4.0,
            label(k * tick, tick)
        );
        k += 1.0;
    }
    s.push_str("</g></svg>");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(x: f64, y: f64, z: f64) -> ReportPose {
        ReportPose {
            t: 0.0,
            position: [x, y, z],
            keyframe: false,
            state: TrackingState::Tracking,
        }
    }

    #[test]
    fn a_square_maps_to_a_square_seen_from_above() {
        let square = [
            [0.0, 0.0, 0.0],
            [4.0, 0.0, 0.0],
            [4.0, 0.0, 4.0],
            [0.0, 0.0, 4.0],
        ];
        let view = TopView::fit(square);
        let px: Vec<(f64, f64)> = square.iter().map(|&p| view.to_svg(p)).collect();
        let side = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).hypot(a.1 - b.1);
        let s = side(px[0], px[1]);
        for i in 0..4 {
            approx::assert_relative_eq!(side(px[i], px[(i + 1) % 4]), s, max_relative = 1e-12);
        }
        approx::assert_relative_eq!(side(px[0], px[2]), s * 2f64.sqrt(), max_relative = 1e-12);
        // Same scale both ways: 4 m is 4·scale pixels; +x right, +z up.
        approx::assert_relative_eq!(s, 4.0 * view.scale, max_relative = 1e-12);
        assert!(px[1].0 > px[0].0 && (px[1].1 - px[0].1).abs() < 1e-9);
        assert!(px[3].1 < px[0].1 && (px[3].0 - px[0].0).abs() < 1e-9);
        // Inside the plot area, centred.
        let [l, t, w, h] = view.plot;
        for &(x, y) in &px {
            assert!(x > l && x < l + w && y > t && y < t + h, "({x}, {y})");
        }
        let (cx, cy) = view.to_svg([2.0, 0.0, 2.0]);
        approx::assert_relative_eq!(cx, l + w / 2.0);
        approx::assert_relative_eq!(cy, t + h / 2.0);
        // The height (y) plays no part.
        assert_eq!(view.to_svg([4.0, -9.0, 4.0]), px[2]);
    }

    #[test]
    fn a_long_path_keeps_one_scale() {
        // 100 m along x, 10 m along z: the scale fits x; z takes 10·scale.
        let view = TopView::fit([[0.0, 0.0, 0.0], [100.0, 0.0, 10.0]]);
        let (a, b) = (
            view.to_svg([0.0, 0.0, 0.0]),
            view.to_svg([100.0, 0.0, 10.0]),
        );
        approx::assert_relative_eq!(b.0 - a.0, 100.0 * view.scale, max_relative = 1e-12);
        approx::assert_relative_eq!(a.1 - b.1, 10.0 * view.scale, max_relative = 1e-12);
        approx::assert_relative_eq!(100.0 * 1.1 * view.scale, view.plot[2], max_relative = 1e-12);
    }

    #[test]
    fn degenerate_trajectories_render_finite_figures() {
        let one = [pose(3.0, -1.0, 2.0)];
        let same = vec![pose(1.0, 1.0, 1.0); 50];
        type Case<'a> = (&'a [ReportPose], Option<&'a [[f64; 3]]>);
        let cases: [Case; 4] = [
            (&[], None),
            (&one, None),
            (&same, Some(&[[1.0, 1.0, 1.0]])),
            (
                &[pose(f64::NAN, 0.0, 0.0), pose(0.0, 0.0, f64::INFINITY)],
                None,
            ),
        ];
        for (trajectory, gt) in cases {
            let svg = trajectory_svg(trajectory, gt);
            assert!(svg.starts_with("<svg") && svg.ends_with("</svg>"));
            assert!(!svg.contains("NaN") && !svg.contains("inf"), "{svg}");
        }
        // A single pose: a 1 m field around it.
        let view = TopView::fit([[3.0, -1.0, 2.0]]);
        approx::assert_relative_eq!(view.scale, view.plot[2] / 1.1);
        assert!(trajectory_svg(&[], None).contains("no poses"));
        assert!(trajectory_svg(&one, None).contains("class=\"start\""));
    }

    #[test]
    fn loops_link_the_closed_positions_of_their_frame_sets() {
        // A 10 m square driven once, closed 1 m to the left of the estimate.
        let poses: Vec<ReportPose> = (0..40)
            .map(|i| {
                let t = i as f64 / 10.0;
                let (x, z) = match i / 10 {
                    0 => (t * 10.0, 0.0),
                    1 => (10.0, (t - 1.0) * 10.0),
                    2 => ((3.0 - t) * 10.0, 10.0),
                    _ => (0.0, (4.0 - t) * 10.0),
                };
                pose(x, 0.0, z)
            })
            .collect();
        let closed: Vec<[f64; 3]> = poses
            .iter()
            .map(|p| [p.position[0] - 1.0, 0.0, p.position[2]])
            .collect();
        let overlay = LoopOverlay {
            closed: Some(closed.clone()),
            loops: vec![[39, 0], [38, 1], [40, 0]],
        };
        let svg = trajectory_svg_with_loops(&poses, None, &overlay);
        let view = TopView::fit(
            poses
                .iter()
                .map(|p| p.position)
                .chain(closed.iter().copied()),
        );
        let (x, y) = view.to_svg(closed[39]);
        assert!(
            svg.contains(&format!("x1=\"{x:.1}\" y1=\"{y:.1}\"")),
            "{svg}"
        );
        assert_eq!(
            svg.matches("class=\"loop\"").count(),
            2,
            "frame set 40 is not in the trajectory"
        );
        assert!(svg.contains("class=\"closed\""));
        assert!(svg.contains("loop (3)"));
        // Without loop closing, none of it.
        let plain = trajectory_svg(&poses, None);
        assert!(!plain.contains("class=\"closed\"") && !plain.contains("class=\"loop\""));
    }

    #[test]
    fn thousands_of_poses_stay_small() {
        // A 10 000-pose helix: ~20 m circle climbing 2 m.
        let poses: Vec<ReportPose> = (0..10_000)
            .map(|i| {
                let a = i as f64 * 1e-3;
                pose(10.0 * a.cos(), -0.2 * a, 10.0 * a.sin())
            })
            .collect();
        let gt: Vec<[f64; 3]> = poses.iter().map(|p| p.position).collect();
        let svg = trajectory_svg(&poses, Some(&gt));
        assert!(svg.len() < 400_000, "{} bytes", svg.len());
        assert!(svg.matches("<polyline").count() <= LEVELS + 1);
    }

    #[test]
    fn height_colours_run_blue_to_red() {
        let low = height_colour(0.0);
        let high = height_colour(1.0);
        assert!(low[2] > low[0] && low[2] > low[1], "low is blue: {low:?}");
        assert!(
            high[0] > high[1] && high[0] > high[2],
            "high is red: {high:?}"
        );
        assert_eq!(height_colour(-1.0), low);
        assert_eq!(height_colour(2.0), high);
        assert_eq!(height_colour(f64::NAN), height_colour(0.5));
        // Heights: −y.
        assert_eq!(height_range([1.0, 3.0]), (1.0, 3.0));
        let (lo, hi) = height_range([2.0, 2.0]);
        approx::assert_relative_eq!(lo, 1.95);
        approx::assert_relative_eq!(hi, 2.05);
        assert_eq!(height_range([]), (-0.05, 0.05));
    }

    #[test]
    fn grid_steps_are_one_two_five() {
        assert_eq!(nice_step(0.7), 1.0);
        assert_eq!(nice_step(1.0), 1.0);
        assert_eq!(nice_step(1.3), 2.0);
        assert_eq!(nice_step(3.0), 5.0);
        assert_eq!(nice_step(6.0), 10.0);
        assert_eq!(nice_step(0.013), 0.02);
        assert_eq!(nice_step(0.0), 1.0);
        assert_eq!(label(0.2, 0.1), "0.2");
        assert_eq!(label(20.0, 10.0), "20");
    }
}

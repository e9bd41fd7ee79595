//! The ORB extractor of one camera image: scale pyramid, FAST-9 with the
//! per-cell threshold retry, Harris ranking, grid bucketing, orientation and
//! rotated BRIEF, all in a caller-lent scratch buffer.

use super::blur::{gaussian_blur_7x7, BLUR_RADIUS};
use super::brief::{steered_brief, BRIEF_MARGIN};
use super::descriptor::Descriptor;
use super::fast::{fast_score_map, for_each_local_maximum, subpixel_peak, RADIUS};
use super::grid::{
    cell_store_len, level_budgets, CellGrid, CellStore, CELL_FEATURES, MAX_LEVELS, SLOTS,
};
use super::mask::chessboard_distance;
use super::orientation::{intensity_centroid_angle, HALF_PATCH};
use super::score::{harris_response, HARRIS_MARGIN};
use crate::image::{level_size, ImageView, Pyramid, PyramidError};
use heapless::Vec;

/// Distance (level pixels) a feature keeps from its level's border: its
/// patch, gradients and FAST circle all fit inside, with one pixel of
/// non-maximum suppression besides.
pub const EDGE: usize = {
    let mut e = HALF_PATCH;
    if BRIEF_MARGIN > e {
        e = BRIEF_MARGIN;
    }
    if HARRIS_MARGIN > e {
        e = HARRIS_MARGIN;
    }
    if RADIUS + 1 > e {
        e = RADIUS + 1;
    }
    e + 1
};

/// Smallest level side (pixels) that can hold a feature; levels below it
/// are not built, and a level-0 image below it is an error.
pub const MIN_LEVEL_SIDE: usize = 2 * EDGE + 1;

/// Settings of the extractor (ORB-SLAM's defaults; the budget is the
/// paper's outdoor one).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct OrbParams {
    /// Features per camera image (the budget, spread over levels and
    /// cells): 600 outdoor, 400 indoor in ROVO.
    pub features: usize,
    /// Pyramid levels (at most [`MAX_LEVELS`]; levels smaller than
    /// [`MIN_LEVEL_SIDE`] are dropped and their budget spread over the
    /// others).
    pub levels: usize,
    /// Factor between consecutive levels (> 1).
    pub scale: f32,
    /// FAST threshold (grey levels) tried first in every cell
    /// (ORB-SLAM's `iniThFAST`).
    pub ini_threshold: u8,
    /// Lower FAST threshold used in cells where `ini_threshold` found
    /// nothing (ORB-SLAM's `minThFAST`); at most `ini_threshold`.
    pub min_threshold: u8,
}

impl OrbParams {
    /// Outdoor: 600 features, 8 levels of 1.2, FAST 20 / 7.
    pub const OUTDOOR: Self = Self {
        features: 600,
        levels: 8,
        scale: 1.2,
        ini_threshold: 20,
        min_threshold: 7,
    };

    /// Indoor: as [`Self::OUTDOOR`] with 400 features.
    pub const INDOOR: Self = Self {
        features: 400,
        ..Self::OUTDOOR
    };
}

impl Default for OrbParams {
    fn default() -> Self {
        Self::OUTDOOR
    }
}

/// Why features could not be extracted.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum OrbError {
    /// The feature budget is zero.
    ZeroBudget,
    /// The scale factor is not a finite number above 1.
    BadScale,
    /// Zero levels, or more than [`MAX_LEVELS`].
    BadLevelCount {
        /// Levels asked for.
        levels: usize,
    },
    /// `min_threshold > ini_threshold`.
    BadThresholds {
        /// The first threshold.
        ini: u8,
        /// The retry threshold.
        min: u8,
    },
    /// The image is smaller than [`MIN_LEVEL_SIDE`] on a side.
    ImageTooSmall {
        /// Image width.
        width: usize,
        /// Image height.
        height: usize,
    },
    /// A side is over 65 535 pixels (positions are stored as `u16`).
    ImageTooLarge {
        /// Image width.
        width: usize,
        /// Image height.
        height: usize,
    },
    /// The mask does not hold `width · height` bytes.
    MaskSize {
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        got: usize,
    },
    /// The scratch buffer is shorter than [`scratch_len`].
    ScratchTooSmall {
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        got: usize,
    },
    /// The output's capacity is below the budget.
    OutputTooSmall {
        /// The budget.
        budget: usize,
        /// The output's capacity.
        capacity: usize,
    },
    /// The pyramid could not be built (cannot happen for checked sizes).
    Pyramid(PyramidError),
}

/// An ORB feature of one camera image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Keypoint {
    /// Column in level-0 pixels (pixel centres on integers).
    pub x: f32,
    /// Row in level-0 pixels.
    pub y: f32,
    /// Pyramid level it was found on (0 = full resolution); its patch spans
    /// `31 · scale^level` level-0 pixels.
    pub level: u8,
    /// Orientation (radians, from +x towards +y, in `(−π, π]`).
    pub angle: f32,
    /// Harris response on its level (the ranking score; larger is better).
    pub score: f32,
    /// Rotated-BRIEF descriptor.
    pub descriptor: Descriptor,
}

impl AsRef<Descriptor> for Keypoint {
    fn as_ref(&self) -> &Descriptor {
        &self.descriptor
    }
}

/// The levels that are built for a `width × height` image: `params.levels`
/// or fewer where levels would be smaller than [`MIN_LEVEL_SIDE`].
fn levels_used(width: usize, height: usize, params: &OrbParams) -> usize {
    (0..params.levels)
        .take_while(|&k| {
            let (w, h) = level_size(width, height, params.scale, k);
            w >= MIN_LEVEL_SIDE && h >= MIN_LEVEL_SIDE
        })
        .count()
}

fn validate(width: usize, height: usize, params: &OrbParams) -> Result<usize, OrbError> {
    if params.features == 0 {
        return Err(OrbError::ZeroBudget);
    }
    if !(params.scale > 1.0) || !params.scale.is_finite() {
        return Err(OrbError::BadScale);
    }
    if params.levels == 0 || params.levels > MAX_LEVELS {
        return Err(OrbError::BadLevelCount {
            levels: params.levels,
        });
    }
    if params.min_threshold > params.ini_threshold {
        return Err(OrbError::BadThresholds {
            ini: params.ini_threshold,
            min: params.min_threshold,
        });
    }
    if width < MIN_LEVEL_SIDE || height < MIN_LEVEL_SIDE {
        return Err(OrbError::ImageTooSmall { width, height });
    }
    if width > usize::from(u16::MAX) || height > usize::from(u16::MAX) {
        return Err(OrbError::ImageTooLarge { width, height });
    }
    Ok(levels_used(width, height, params))
}

/// The cell grid of a `w × h` level for its nominal budget: one cell per
/// [`CELL_FEATURES`] features.
fn grid_of(w: usize, h: usize, budget: usize) -> CellGrid {
    CellGrid::new(
        EDGE,
        EDGE,
        w - 2 * EDGE,
        h - 2 * EDGE,
        budget / CELL_FEATURES,
    )
}

/// Byte sizes of the scratch parts, in order: pyramid levels 1…, FAST score
/// map (reused as the blur's temporary), smoothed level, mask distance,
/// cell store.
fn scratch_parts(width: usize, height: usize, params: &OrbParams, levels: usize) -> [usize; 5] {
    let n = width * height;
    let budgets = level_budgets(params.features, levels, params.scale);
    let cells = (0..levels)
        .map(|k| {
            let (w, h) = level_size(width, height, params.scale, k);
            grid_of(w, h, budgets[k]).cells()
        })
        .max()
        .unwrap_or(0);
    [
        Pyramid::<MAX_LEVELS>::storage_len(width, height, params.scale, levels),
        n,
        n,
        n,
        cell_store_len(cells),
    ]
}

/// Bytes of scratch [`OrbExtractor::extract`] needs for a `width × height`
/// image: the pyramid's levels above 0 (≈ 2.1·W·H for factor 1.2 and 8
/// levels), three `W·H` planes (FAST scores and blur temporary, the
/// smoothed level, the mask's distance map) and `8 ·` [`SLOTS`] bytes a
/// cell for the candidates: ≈ 5.1·W·H (3 132 644 bytes for 800 × 768 and
/// the default settings).
pub fn scratch_len(width: usize, height: usize, params: &OrbParams) -> Result<usize, OrbError> {
    let levels = validate(width, height, params)?;
    Ok(scratch_parts(width, height, params, levels).iter().sum())
}

/// ORB feature extraction with fixed settings. Stateless apart from the
/// settings: one extractor serves every camera.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct OrbExtractor {
    params: OrbParams,
}

/// Reads the mask distance at the level-0 pixel nearest to level pixel
/// `(x, y)` and says whether a patch of `radius` level-0 pixels is clear.
struct MaskTest<'m> {
    dist: &'m [u8],
    width: usize,
    height: usize,
    rx: f32,
    ry: f32,
    radius: u8,
}

impl MaskTest<'_> {
    #[inline]
    fn clear(&self, x: usize, y: usize) -> bool {
        let x0 = ((x as f32 + 0.5) * self.rx) as usize;
        let y0 = ((y as f32 + 0.5) * self.ry) as usize;
        let (x0, y0) = (x0.min(self.width - 1), y0.min(self.height - 1));
        self.dist
            .get(y0 * self.width + x0)
            .is_some_and(|&d| d > self.radius)
    }
}

impl OrbExtractor {
    /// An extractor with `params` (checked when extracting).
    pub const fn new(params: OrbParams) -> Self {
        Self { params }
    }

    /// The settings.
    pub fn params(&self) -> &OrbParams {
        &self.params
    }

    /// Extracts up to `params.features` features of `image` into `out`
    /// (cleared first; its capacity `N` must be at least the budget).
    ///
    /// `mask` (optional, packed `width · height` bytes, 0 = no data) drops
    /// every feature whose support (the 31 × 31 patch, widened by the
    /// blur's 3 pixels and the pyramid's resampling, in level-0 pixels)
    /// touches a 0. `scratch` is at least [`scratch_len`] bytes; its
    /// contents on return are unspecified.
    ///
    /// Fewer features than the budget come back when the image has too few
    /// corners (a black or flat image gives none); the budget a level cannot
    /// fill passes to the next level. The result is deterministic: features
    /// come level by level, each level round by round over its cells.
    pub fn extract<const N: usize>(
        &self,
        image: &ImageView<'_>,
        mask: Option<&[u8]>,
        scratch: &mut [u8],
        out: &mut Vec<Keypoint, N>,
    ) -> Result<(), OrbError> {
        self.extract_where(image, mask, |_, _| true, scratch, out)
    }

    /// As [`Self::extract`], offering only the corners whose level-0
    /// position `(x, y)` (pixels, before the sub-pixel refinement) passes
    /// `accept`: for the tracker's refill, `accept` says "no tracked feature
    /// near here", and the budget (`params.features`) is the number of
    /// features wanted. Rejected corners take no cell slot, so the budget
    /// goes to the corners that pass.
    pub fn extract_where<const N: usize>(
        &self,
        image: &ImageView<'_>,
        mask: Option<&[u8]>,
        accept: impl Fn(f32, f32) -> bool,
        scratch: &mut [u8],
        out: &mut Vec<Keypoint, N>,
    ) -> Result<(), OrbError> {
        let p = &self.params;
        let (width, height) = (image.width(), image.height());
        let levels = validate(width, height, p)?;
        out.clear();
        if N < p.features {
            return Err(OrbError::OutputTooSmall {
                budget: p.features,
                capacity: N,
            });
        }
        let n = width * height;
        if let Some(m) = mask {
            if m.len() != n {
                return Err(OrbError::MaskSize {
                    needed: n,
                    got: m.len(),
                });
            }
        }
        let parts = scratch_parts(width, height, p, levels);
        let needed: usize = parts.iter().sum();
        if scratch.len() < needed {
            return Err(OrbError::ScratchTooSmall {
                needed,
                got: scratch.len(),
            });
        }
        let (pyr_buf, rest) = scratch.split_at_mut(parts[0]);
        let (map, rest) = rest.split_at_mut(parts[1]);
        let (smooth_buf, rest) = rest.split_at_mut(parts[2]);
        let (dist, rest) = rest.split_at_mut(parts[3]);
        let cell_buf = &mut rest[..parts[4]];

        if let Some(m) = mask {
            chessboard_distance(m, width, height, dist);
        }
        let pyramid = Pyramid::<MAX_LEVELS>::build(*image, p.scale, levels, pyr_buf)
            .map_err(OrbError::Pyramid)?;
        let budgets = level_budgets(p.features, levels, p.scale);
        let mut carry = 0usize;
        for (k, level) in pyramid.levels().iter().enumerate() {
            let (w, h) = (level.width(), level.height());
            let want = budgets[k] + carry;
            let grid = grid_of(w, h, budgets[k]);
            let rx = width as f32 / w as f32;
            let ry = height as f32 / h as f32;
            let mask_test = mask.map(|_| MaskTest {
                dist: &*dist,
                width,
                height,
                rx,
                ry,
                radius: support_radius(rx.max(ry), p.scale),
            });
            let bufs = LevelBuffers {
                map: &mut *map,
                smooth: &mut *smooth_buf,
                cells: &mut *cell_buf,
            };
            let info = LevelInfo {
                k,
                grid,
                want,
                rx,
                ry,
            };
            let got = self.extract_level(level, &info, mask_test, &accept, bufs, out);
            carry = want - got;
        }
        Ok(())
    }

    /// Detects, ranks and selects up to `info.want` features of one level
    /// and appends them to `out`; returns how many.
    fn extract_level<const N: usize>(
        &self,
        level: &ImageView<'_>,
        info: &LevelInfo,
        mask: Option<MaskTest<'_>>,
        accept: &impl Fn(f32, f32) -> bool,
        bufs: LevelBuffers<'_>,
        out: &mut Vec<Keypoint, N>,
    ) -> usize {
        let p = &self.params;
        let (w, h) = (level.width(), level.height());
        let grid = &info.grid;
        let want = info.want.min(N - out.len());
        if want == 0 || grid.cells() == 0 {
            return 0;
        }
        let Some(map) = bufs.map.get_mut(..w * h) else {
            return 0;
        };
        let Some(mut store) = CellStore::new(bufs.cells, grid.cells()) else {
            return 0;
        };
        // FAST at the first threshold over the region and its one-pixel
        // frame (the frame only feeds the non-maximum suppression), then at
        // the retry threshold in the cells that found nothing. The map holds
        // each pixel's exact score where it is a corner, so suppression
        // among corners of either threshold is what a single pass at that
        // threshold would give.
        map.fill(0);
        let (x0, x1) = (EDGE - 1, w - EDGE + 1);
        let (y0, y1) = (EDGE - 1, h - EDGE + 1);
        fast_score_map(level, p.ini_threshold, x0..x1, y0..y1, map);
        let offer = |store: &mut CellStore<'_>, x: usize, y: usize, s: u8| {
            if let Some(m) = &mask {
                if !m.clear(x, y) {
                    return;
                }
            }
            let (x0, y0) = (
                (x as f32 + 0.5) * info.rx - 0.5,
                (y as f32 + 0.5) * info.ry - 0.5,
            );
            if !accept(x0, y0) {
                return;
            }
            if let Some(cell) = grid.cell_of(x, y) {
                store.offer(cell, x as u16, y as u16, s);
            }
        };
        for_each_local_maximum(map, w, h, EDGE..w - EDGE, EDGE..h - EDGE, |x, y, s| {
            offer(&mut store, x, y, s)
        });
        if p.min_threshold < p.ini_threshold {
            for cell in 0..grid.cells() {
                if !store.is_empty(cell) {
                    continue;
                }
                let Some((xs, ys)) = grid.cell_rect(cell) else {
                    continue;
                };
                let (fx, fy) = (xs.start - 1..xs.end + 1, ys.start - 1..ys.end + 1);
                for r in fy.clone() {
                    if let Some(row) = map.get_mut(r * w + fx.start..r * w + fx.end) {
                        row.fill(0);
                    }
                }
                fast_score_map(level, p.min_threshold, fx, fy, map);
                for_each_local_maximum(map, w, h, xs, ys, |x, y, s| offer(&mut store, x, y, s));
            }
        }
        store.rank_by(p.ini_threshold, |x, y| {
            harris_response(level, usize::from(x), usize::from(y))
        });
        // Smoothed level for the descriptors (the score map is free now and
        // serves as the blur's temporary).
        let Some(smooth) = bufs.smooth.get_mut(..w * h) else {
            return 0;
        };
        if !gaussian_blur_7x7(level, map, smooth) {
            return 0;
        }
        let Ok(smooth) = ImageView::packed(smooth, w, h) else {
            return 0;
        };
        let (rx, ry, k) = (info.rx, info.ry, info.k as u8);
        select_round_robin(&mut store, want, |x, y, score| {
            let (xu, yu) = (usize::from(x), usize::from(y));
            // Orientation on the smoothed level (OpenCV takes the raw one):
            // less noise in the angle, 1 point more matched at 30°.
            let Some(angle) = intensity_centroid_angle(&smooth, xu, yu) else {
                return false;
            };
            let Some(descriptor) = steered_brief(&smooth, xu, yu, angle) else {
                return false;
            };
            let (ox, oy) = subpixel_peak(level, xu, yu);
            out.push(Keypoint {
                x: (f32::from(x) + ox + 0.5) * rx - 0.5,
                y: (f32::from(y) + oy + 0.5) * ry - 0.5,
                level: k,
                angle,
                score,
                descriptor,
            })
            .is_ok()
        })
    }
}

/// The per-level inputs of [`OrbExtractor::extract_level`].
struct LevelInfo {
    k: usize,
    grid: CellGrid,
    want: usize,
    /// Level-0 pixels per level pixel, across and down.
    rx: f32,
    ry: f32,
}

/// The scratch planes one level works in.
struct LevelBuffers<'b> {
    map: &'b mut [u8],
    smooth: &'b mut [u8],
    cells: &'b mut [u8],
}

/// Level-0 radius (pixels) a feature's support covers on a level `s`
/// level-0 pixels a pixel, for pyramid factor `scale`: the patch and the
/// blur (`15 + 3` level pixels), the spread of the repeated bilinear
/// resampling (≤ one pixel of every finer level: `(s − 1)/(scale − 1)`), and
/// one pixel for rounding.
fn support_radius(s: f32, scale: f32) -> u8 {
    let spread = if scale > 1.0 {
        (s - 1.0) / (scale - 1.0)
    } else {
        0.0
    };
    let r = libm::ceilf((HALF_PATCH + BLUR_RADIUS) as f32 * s + spread) + 1.0;
    r.clamp(0.0, 254.0) as u8
}

/// Takes up to `want` candidates of `store` round by round: every cell's
/// best, then every cell's second, …; a round with more candidates than
/// budget left gives it to its best responses. `emit(x, y, response)` says
/// whether it kept the candidate. Returns how many it kept.
fn select_round_robin(
    store: &mut CellStore<'_>,
    want: usize,
    mut emit: impl FnMut(u16, u16, f32) -> bool,
) -> usize {
    let cells = store.cells();
    let mut got = 0;
    for rank in 0..SLOTS {
        if got >= want {
            break;
        }
        let in_round = (0..cells)
            .filter(|&c| store.ranked(c, rank).is_some())
            .count();
        if in_round == 0 {
            break;
        }
        if in_round <= want - got {
            for c in 0..cells {
                if let Some((x, y, s)) = store.ranked(c, rank) {
                    if emit(x, y, s) {
                        got += 1;
                    }
                }
            }
            continue;
        }
        while got < want {
            let mut best: Option<(usize, u16, u16, f32)> = None;
            for c in 0..cells {
                if let Some((x, y, s)) = store.ranked(c, rank) {
                    if best.is_none_or(|b| s > b.3) {
                        best = Some((c, x, y, s));
                    }
                }
            }
            let Some((c, x, y, s)) = best else {
                break;
            };
            store.remove(c, rank);
            if emit(x, y, s) {
                got += 1;
            }
        }
    }
    got
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    extern crate std;
    use super::super::descriptor::match_brute_force_distinct;
    use super::super::test_images::{rotate, rotate_point, texture};
    use super::*;
    use std::vec;

    type Features = Vec<Keypoint, 1024>;

    fn extract(
        img: &[u8],
        w: usize,
        h: usize,
        params: OrbParams,
        mask: Option<&[u8]>,
        out: &mut Features,
    ) -> Result<(), OrbError> {
        let view = ImageView::packed(img, w, h).unwrap();
        let mut scratch = vec![0u8; scratch_len(w, h, &params)?];
        OrbExtractor::new(params).extract(&view, mask, &mut scratch, out)
    }

    #[test]
    fn black_image_gives_no_features() {
        let (w, h) = (200, 150);
        let img = vec![0u8; w * h];
        let mut out = Features::new();
        extract(&img, w, h, OrbParams::default(), None, &mut out).unwrap();
        assert!(out.is_empty());
    }

    #[test]
    fn bad_inputs_are_typed_errors() {
        let p = OrbParams::default();
        let img = vec![0u8; 200 * 150];
        let view = ImageView::packed(&img, 200, 150).unwrap();
        let ex = OrbExtractor::new(p);
        let mut out = Features::new();
        let need = scratch_len(200, 150, &p).unwrap();
        let mut scratch = vec![0u8; need];
        assert_eq!(
            ex.extract(&view, None, &mut scratch[..need - 1], &mut out),
            Err(OrbError::ScratchTooSmall {
                needed: need,
                got: need - 1
            })
        );
        let tiny = ImageView::packed(&img, 32, 200).unwrap();
        assert_eq!(
            ex.extract(&tiny, None, &mut scratch, &mut out),
            Err(OrbError::ImageTooSmall {
                width: 32,
                height: 200
            })
        );
        assert_eq!(
            scratch_len(200, 20, &p),
            Err(OrbError::ImageTooSmall {
                width: 200,
                height: 20
            })
        );
        let bad = |q: OrbParams| {
            let mut out = Features::new();
            OrbExtractor::new(q).extract(&view, None, &mut scratch.clone(), &mut out)
        };
        assert_eq!(
            bad(OrbParams { features: 0, ..p }),
            Err(OrbError::ZeroBudget)
        );
        assert_eq!(bad(OrbParams { scale: 1.0, ..p }), Err(OrbError::BadScale));
        assert_eq!(
            bad(OrbParams {
                scale: f32::INFINITY,
                ..p
            }),
            Err(OrbError::BadScale)
        );
        assert_eq!(
            bad(OrbParams { levels: 0, ..p }),
            Err(OrbError::BadLevelCount { levels: 0 })
        );
        assert_eq!(
            bad(OrbParams { levels: 17, ..p }),
            Err(OrbError::BadLevelCount { levels: 17 })
        );
        assert_eq!(
            bad(OrbParams {
                min_threshold: 30,
                ..p
            }),
            Err(OrbError::BadThresholds { ini: 20, min: 30 })
        );
        let mut small: Vec<Keypoint, 10> = Vec::new();
        assert_eq!(
            ex.extract(&view, None, &mut scratch, &mut small),
            Err(OrbError::OutputTooSmall {
                budget: 600,
                capacity: 10
            })
        );
        let mask = vec![1u8; 100];
        assert_eq!(
            ex.extract(&view, Some(&mask), &mut scratch, &mut out),
            Err(OrbError::MaskSize {
                needed: 30000,
                got: 100
            })
        );
        // A small image builds only the levels that hold a patch.
        let img = texture(60, 60, 3);
        let mut out = Features::new();
        extract(&img, 60, 60, p, None, &mut out).unwrap();
        assert!(out.iter().all(|k| k.level <= 3));
    }

    #[test]
    fn bucketing_fills_every_cell_of_every_level() {
        let (w, h) = (640, 480);
        let img = texture(w, h, 11);
        let p = OrbParams::default();
        let mut out = Features::new();
        extract(&img, w, h, p, None, &mut out).unwrap();
        assert!(out.len() >= 590, "{} features", out.len());
        let levels = levels_used(w, h, &p);
        assert_eq!(levels, 8);
        let budgets = level_budgets(p.features, levels, p.scale);
        for k in 0..levels {
            let (lw, lh) = level_size(w, h, p.scale, k);
            let grid = grid_of(lw, lh, budgets[k]);
            let (rx, ry) = (w as f32 / lw as f32, h as f32 / lh as f32);
            let mut hit = [false; 1024];
            let mut n = 0;
            for kp in out.iter().filter(|kp| usize::from(kp.level) == k) {
                let x = libm::roundf((kp.x + 0.5) / rx - 0.5) as usize;
                let y = libm::roundf((kp.y + 0.5) / ry - 0.5) as usize;
                // The sub-pixel offset may round onto the region's rim.
                let x = x.clamp(grid.x0, grid.x0 + grid.width - 1);
                let y = y.clamp(grid.y0, grid.y0 + grid.height - 1);
                hit[grid.cell_of(x, y).unwrap()] = true;
                n += 1;
            }
            let empty = (0..grid.cells()).filter(|&c| !hit[c]).count();
            assert_eq!(
                empty,
                0,
                "level {k}: {empty} of {} cells empty",
                grid.cells()
            );
            assert!(n >= budgets[k] * 9 / 10, "level {k}: {n} of {}", budgets[k]);
        }
        // And the image as a whole: each block of a 5 × 5 grid holds a
        // feature.
        let (bw, bh) = (w / 5, h / 5);
        for by in 0..5 {
            for bx in 0..5 {
                assert!(out
                    .iter()
                    .any(|k| { (k.x as usize) / bw == bx && (k.y as usize) / bh == by }));
            }
        }
    }

    #[test]
    fn cells_without_strong_corners_retry_at_the_lower_threshold() {
        // Left half at 1/4 of the contrast: FAST scores there stay below
        // the first threshold (20), so only the retry at 7 finds corners.
        let (w, h) = (480, 320);
        let mut img = texture(w, h, 21);
        for r in 0..h {
            for c in 0..w / 2 {
                let v = &mut img[r * w + c];
                *v = 120 + *v / 4;
            }
        }
        let left = |f: &Features| f.iter().filter(|k| k.x < (w / 2) as f32).count();
        let p = OrbParams::default();
        let mut with_retry = Features::new();
        extract(&img, w, h, p, None, &mut with_retry).unwrap();
        let mut without = Features::new();
        let no_retry = OrbParams {
            min_threshold: p.ini_threshold,
            ..p
        };
        extract(&img, w, h, no_retry, None, &mut without).unwrap();
        assert_eq!(left(&without), 0);
        assert!(
            left(&with_retry) * 4 >= with_retry.len(),
            "{} of {} on the faint half",
            left(&with_retry),
            with_retry.len()
        );
        // Weak corners never displace strong ones within a cell: the
        // strong half keeps features too.
        assert!(with_retry.len() - left(&with_retry) > 200);
    }

    #[test]
    fn masked_pixels_keep_features_away() {
        let (w, h) = (400, 300);
        let img = texture(w, h, 5);
        let mut mask = vec![1u8; w * h];
        for r in 0..h {
            for c in 0..w / 2 {
                mask[r * w + c] = 0;
            }
        }
        let p = OrbParams::default();
        let mut out = Features::new();
        extract(&img, w, h, p, Some(&mask), &mut out).unwrap();
        assert!(out.len() > 300, "{}", out.len());
        for k in out.iter() {
            let s = libm::powf(p.scale, f32::from(k.level));
            // The 31 × 31 patch (radius 15 at its level) stays right of the hole.
            assert!(k.x - 15.0 * s > (w / 2) as f32, "{k:?}");
        }
        // Without the mask the left half has features.
        extract(&img, w, h, p, None, &mut out).unwrap();
        assert!(out.iter().any(|k| k.x < (w / 2) as f32 - 20.0));
    }

    #[test]
    fn accept_keeps_the_budget_for_the_corners_it_passes() {
        let (w, h) = (400, 300);
        let img = texture(w, h, 8);
        let p = OrbParams {
            features: 150,
            ..OrbParams::default()
        };
        let view = ImageView::packed(&img, w, h).unwrap();
        let mut scratch = vec![0u8; scratch_len(w, h, &p).unwrap()];
        let mut out = Features::new();
        // Refill only the right half, as if the left were tracked.
        OrbExtractor::new(p)
            .extract_where(&view, None, |x, _| x > 200.0, &mut scratch, &mut out)
            .unwrap();
        assert!(out.len() >= 140, "{}", out.len());
        // Sub-pixel refinement moves a feature by at most half a level pixel.
        assert!(out
            .iter()
            .all(|k| k.x > 200.0 - 0.5 * libm::powf(1.2, f32::from(k.level))));
    }

    #[test]
    fn strided_views_give_the_same_features() {
        let (w, h) = (300, 200);
        let img = texture(w, h, 4);
        let stride = w + 13;
        let mut padded = vec![255u8; stride * h];
        for r in 0..h {
            padded[r * stride..r * stride + w].copy_from_slice(&img[r * w..(r + 1) * w]);
        }
        let p = OrbParams::INDOOR;
        let mut a = Features::new();
        extract(&img, w, h, p, None, &mut a).unwrap();
        let view = ImageView::new(&padded, w, h, stride).unwrap();
        let mut scratch = vec![0u8; scratch_len(w, h, &p).unwrap()];
        let mut b = Features::new();
        OrbExtractor::new(p)
            .extract(&view, None, &mut scratch, &mut b)
            .unwrap();
        assert!(!a.is_empty());
        assert_eq!(a, b);
        assert_eq!(
            scratch_len(70_000, 40, &p),
            Err(OrbError::ImageTooLarge {
                width: 70_000,
                height: 40
            })
        );
    }

    #[test]
    fn extraction_is_deterministic() {
        let (w, h) = (320, 240);
        let img = texture(w, h, 9);
        let mut a = Features::new();
        let mut b = Features::new();
        extract(&img, w, h, OrbParams::INDOOR, None, &mut a).unwrap();
        extract(&img, w, h, OrbParams::INDOOR, None, &mut b).unwrap();
        assert_eq!(a, b);
        assert!(a.len() <= 400 && a.len() > 350);
    }

    /// Share of the features of a 640 × 480 synthetic texture that ORB
    /// matches correctly in its copy rotated by 30° about the centre
    /// (bilinear); both images carry a disc mask of radius 220 px (the part
    /// both see). 600 features each; brute-force Hamming matching with
    /// ratio 0.8, the second nearest taken on the best one's level (as
    /// ORB-SLAM: a corner found on two levels is not ambiguous); a match is
    /// correct when the first feature, carried by the known rotation, lands
    /// within 2.5 px of the second. Returns (features, matches, correct).
    fn thirty_degree_rotation() -> (usize, usize, usize) {
        let (w, h) = (640, 480);
        let theta = 30f32.to_radians();
        let a = texture(w, h, 17);
        let b = rotate(&a, w, h, theta);
        let (cx, cy) = ((w as f32 - 1.0) / 2.0, (h as f32 - 1.0) / 2.0);
        let mask: std::vec::Vec<u8> = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32 - cx, (i / w) as f32 - cy);
                u8::from(x * x + y * y <= 220.0 * 220.0)
            })
            .collect();
        let p = OrbParams::default();
        let mut fa = Features::new();
        let mut fb = Features::new();
        extract(&a, w, h, p, Some(&mask), &mut fa).unwrap();
        extract(&b, w, h, p, Some(&mask), &mut fb).unwrap();
        let mut matches: Vec<_, 1024> = Vec::new();
        match_brute_force_distinct(
            &fa,
            &fb,
            0.8,
            256,
            |i, j| fb[i].level == fb[j].level,
            &mut matches,
        )
        .unwrap();
        let correct = matches
            .iter()
            .filter(|m| {
                let (ka, kb) = (&fa[m.query], &fb[m.train]);
                let (x, y) = rotate_point(ka.x, ka.y, w, h, theta);
                let (dx, dy) = (x - kb.x, y - kb.y);
                dx * dx + dy * dy <= 2.5 * 2.5
            })
            .count();
        std::println!(
            "30° rotation: features {} / {}, matches {}, correct {} = {:.1} % of the features, {:.1} % of the matches",
            fa.len(),
            fb.len(),
            matches.len(),
            correct,
            100.0 * correct as f32 / fa.len() as f32,
            100.0 * correct as f32 / matches.len() as f32
        );
        (fa.len(), matches.len(), correct)
    }

    /// MUST HOLD (issue 17): ORB matches ≥ 70 % of its features on an image
    /// rotated by 30° (measurement: [`thirty_degree_rotation`]; 76.5 %
    /// measured, see `docs/vo-orb.md`), and ≥ 85 % of its matches are
    /// correct.
    #[test]
    fn matches_most_features_under_a_thirty_degree_rotation() {
        let (features, matches, correct) = thirty_degree_rotation();
        assert!(features > 500);
        assert!(correct * 100 >= 70 * features, "{correct} of {features}");
        assert!(correct * 100 >= 85 * matches, "{correct} of {matches}");
    }

    /// CPU time of this thread (ns), from `/proc/thread-self/schedstat`:
    /// on a shared machine wall time counts the other tenants.
    fn cpu_ns() -> u64 {
        std::fs::read_to_string("/proc/thread-self/schedstat")
            .ok()
            .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse().ok()))
            .unwrap_or(0)
    }

    /// Times `f` over `runs` runs: (wall ms, CPU ms) per run.
    fn time(runs: usize, mut f: impl FnMut()) -> (f64, f64) {
        let (t, c) = (std::time::Instant::now(), cpu_ns());
        for _ in 0..runs {
            f();
        }
        let wall = t.elapsed().as_secs_f64() * 1e3 / runs as f64;
        (wall, (cpu_ns() - c) as f64 * 1e-6 / runs as f64)
    }

    /// Not a check: prints the extraction time of an 800 × 768 textured
    /// image, wall and CPU, and of its stages (`cargo test --release -p
    /// omnislam-core --lib vo::orb::extractor::tests::time_800x768 --
    /// --ignored --nocapture`).
    #[test]
    #[ignore]
    fn time_800x768() {
        let (w, h) = (800, 768);
        let img = texture(w, h, 1);
        let p = OrbParams::default();
        let view = ImageView::packed(&img, w, h).unwrap();
        let mut scratch = vec![0u8; scratch_len(w, h, &p).unwrap()];
        let mut out = std::boxed::Box::new(Vec::<Keypoint, 600>::new());
        let ex = OrbExtractor::new(p);
        let runs = 20;
        let all = time(runs, || {
            ex.extract(&view, None, &mut scratch, &mut out).unwrap()
        });
        let mut storage = vec![0u8; Pyramid::<8>::storage_len(w, h, 1.2, 8)];
        let pyr = time(runs, || {
            let _ = Pyramid::<8>::build(view, 1.2, 8, &mut storage).unwrap();
        });
        let mut map = vec![0u8; w * h];
        let fast = time(runs, || {
            fast_score_map(&view, 7, 15..w - 15, 15..h - 15, &mut map)
        });
        let mut nms = 0;
        let nms_t = time(runs, || {
            for_each_local_maximum(&map, w, h, 16..w - 16, 16..h - 16, |_, _, _| nms += 1)
        });
        let mut sm = vec![0u8; w * h];
        let blur = time(runs, || {
            gaussian_blur_7x7(&view, &mut map, &mut sm);
        });
        std::println!(
            "{} features; ms per 800x768 image (wall / CPU): all {:.2} / {:.2}; pyramid (8 levels) {:.2} / {:.2}; level 0 only: FAST {:.2} / {:.2}, NMS {:.2} / {:.2} ({} maxima), blur {:.2} / {:.2}",
            out.len(), all.0, all.1, pyr.0, pyr.1, fast.0, fast.1, nms_t.0, nms_t.1, nms / runs, blur.0, blur.1
        );
    }
}

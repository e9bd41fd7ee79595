//! The rig's cameras as the odometry sees them: hybrid projections, their
//! lookup tables and masks (built once), and two frame sets of hybrid
//! images with their KLT pyramids (the current and the previous one).

use super::setup::{CAMS, LEVELS};
use crate::calib::RigConfig;
use crate::dataset::GreyImage;
use anyhow::bail;
use omnislam_core::camera::{Camera, CameraModel};
use omnislam_core::image::{ImageView, Pyramid};
use omnislam_core::vo::hybrid::{HybridLut, HybridParams, HybridProjection, LutEntry};
use omnislam_core::vo::klt::KltMask;
use omnislam_core::vo::odometry::CameraFrame;

/// Darkest image that still counts as an image: a frame whose every pixel
/// is at most this is black (a covered lens, a dead sensor) and the camera
/// is missing from the frame set.
const BLACK_LEVEL: u8 = 8;

/// The hybrid image for `camera`: the default layout scaled to the lens's
/// angular resolution at its centre, so a 1600-pixel fisheye gets a hybrid
/// image of twice the default's size.
pub fn hybrid_for(camera: &Camera) -> anyhow::Result<HybridProjection> {
    let d = HybridParams::default();
    let a = 2f64.to_radians();
    let centre = camera.project(&nalgebra::Vector3::z());
    let off = camera.project(&nalgebra::Vector3::new(a.sin(), 0.0, a.cos()));
    let px_per_rad = match (centre, off) {
        (Some(c), Some(o)) => (o - c).norm() / a,
        _ => bail!("the camera does not see along its optical axis"),
    };
    let scale = px_per_rad / d.focal;
    let w = (f64::from(d.width) * scale).round() as u32;
    let h = (f64::from(d.height) * scale).round() as u32;
    HybridProjection::new(HybridParams::centred(w, h, d.focal * scale, d.seam))
        .map_err(|e| anyhow::anyhow!("hybrid projection: {e:?}"))
}

/// What never changes for a rig: per camera its hybrid projection, and
/// the storage of its lookup table, validity mask and the mask's KLT
/// summary ([`RigTables::views`] fills them).
pub struct RigTables {
    /// Hybrid projection of each camera.
    pub hybrid: [HybridProjection; CAMS],
    models: Vec<Camera>,
    tables: Vec<Vec<LutEntry>>,
    masks: Vec<Vec<u8>>,
    summaries: Vec<Vec<u32>>,
}

impl RigTables {
    /// The hybrid projections of the rig's cameras and room for their tables.
    pub fn new(rig: &RigConfig) -> anyhow::Result<Self> {
        if rig.cameras.len() != CAMS {
            bail!(
                "the odometry needs a rig of {CAMS} cameras, this one has {}",
                rig.cameras.len()
            );
        }
        let hybrid: Vec<HybridProjection> = rig
            .cameras
            .iter()
            .map(|cam| hybrid_for(&cam.model))
            .collect::<anyhow::Result<_>>()?;
        let tables = hybrid
            .iter()
            .map(|h| vec![LutEntry::INVALID; h.pixel_count()])
            .collect();
        let masks = hybrid.iter().map(|h| vec![0u8; h.pixel_count()]).collect();
        let summaries = hybrid
            .iter()
            .map(|h| {
                let size = h.image_size();
                vec![0u32; KltMask::storage_len(size.width as usize, size.height as usize)]
            })
            .collect();
        let hybrid = hybrid
            .try_into()
            .map_err(|_| anyhow::anyhow!("rig of {CAMS} cameras"))?;
        Ok(Self {
            hybrid,
            models: rig.cameras.iter().map(|c| c.model.clone()).collect(),
            tables,
            masks,
            summaries,
        })
    }

    /// Builds the tables (about half a second per camera) and views them for
    /// a run.
    pub fn views(&mut self) -> anyhow::Result<RigViews<'_>> {
        let Self {
            hybrid,
            models,
            tables,
            masks,
            summaries,
        } = self;
        let mut luts = Vec::with_capacity(CAMS);
        for (c, (table, mask)) in tables.iter_mut().zip(masks.iter_mut()).enumerate() {
            let lut = HybridLut::build(&hybrid[c], &models[c], None, table)
                .map_err(|e| anyhow::anyhow!("hybrid table of camera {}: {e:?}", c + 1))?;
            lut.write_mask(mask)
                .map_err(|e| anyhow::anyhow!("hybrid mask of camera {}: {e:?}", c + 1))?;
            luts.push(lut);
        }
        let mut klt_masks = Vec::with_capacity(CAMS);
        let mut sizes = Vec::with_capacity(CAMS);
        for (c, (mask, summary)) in masks.iter().zip(summaries.iter_mut()).enumerate() {
            let size = hybrid[c].image_size();
            let (w, h) = (size.width as usize, size.height as usize);
            let view = ImageView::packed(mask, w, h).map_err(|e| anyhow::anyhow!("{e:?}"))?;
            klt_masks.push(KltMask::build(view, summary).map_err(|e| anyhow::anyhow!("{e:?}"))?);
            sizes.push((w, h));
        }
        Ok(RigViews {
            luts,
            klt_masks,
            sizes,
        })
    }
}

/// Borrowed views of [`RigTables`] for one run.
pub struct RigViews<'t> {
    luts: Vec<HybridLut<'t>>,
    klt_masks: Vec<KltMask<'t>>,
    sizes: Vec<(usize, usize)>,
}

/// Two frame sets of hybrid images and their pyramids.
pub struct HybridFrames {
    images: Vec<[Vec<u8>; 2]>,
    pyramids: Vec<[Vec<u8>; 2]>,
    scratch_mask: Vec<u8>,
    present: Vec<[bool; 2]>,
    sizes: Vec<(usize, usize)>,
}

impl HybridFrames {
    /// Buffers for the cameras of `views`.
    pub fn new(views: &RigViews<'_>) -> Self {
        let mut images = Vec::new();
        let mut pyramids = Vec::new();
        for &(w, h) in &views.sizes {
            let plen = Pyramid::<LEVELS>::storage_len(w, h, 2.0, LEVELS);
            images.push([vec![0; w * h], vec![0; w * h]]);
            pyramids.push([vec![0; plen], vec![0; plen]]);
        }
        let largest = views.sizes.iter().map(|(w, h)| w * h).max().unwrap_or(0);
        Self {
            images,
            pyramids,
            scratch_mask: vec![0; largest],
            present: vec![[false; 2]; views.sizes.len()],
            sizes: views.sizes.clone(),
        }
    }

    /// Warps frame set `slot` (0 or 1, alternating) from the fisheye
    /// `images` and builds its pyramids. A camera whose image does not fit
    /// its table, or is black, is missing from the frame set.
    pub fn load(&mut self, views: &RigViews<'_>, slot: usize, images: &[GreyImage]) {
        for (c, lut) in views.luts.iter().enumerate() {
            let present = images.get(c).is_some_and(|img| {
                img.data.iter().any(|&v| v > BLACK_LEVEL)
                    && lut
                        .warp(
                            &img.view(),
                            &mut self.images[c][slot],
                            &mut self.scratch_mask,
                        )
                        .is_ok()
            });
            self.present[c][slot] = present;
            if present {
                let (w, h) = self.sizes[c];
                let [a, b] = &mut self.pyramids[c];
                let [ia, ib] = &self.images[c];
                let (store, img) = if slot == 0 { (a, ia) } else { (b, ib) };
                let built = ImageView::packed(img, w, h)
                    .ok()
                    .and_then(|base| Pyramid::<LEVELS>::build(base, 2.0, LEVELS, store).ok());
                self.present[c][slot] = built.is_some();
            }
        }
    }

    /// The frames of slot `slot` and of the other slot, as
    /// `(previous, current)`.
    pub fn frames<'s>(
        &'s self,
        views: &'s RigViews<'_>,
        slot: usize,
    ) -> (
        [Option<CameraFrame<'s, LEVELS>>; CAMS],
        [Option<CameraFrame<'s, LEVELS>>; CAMS],
    ) {
        let view = |c: usize, s: usize| -> Option<CameraFrame<'s, LEVELS>> {
            if !self.present.get(c)?[s] {
                return None;
            }
            let (w, h) = self.sizes[c];
            let base = ImageView::packed(&self.images[c][s], w, h).ok()?;
            let pyramid = Pyramid::from_storage(base, 2.0, LEVELS, &self.pyramids[c][s]).ok()?;
            Some(CameraFrame {
                pyramid,
                mask: views.klt_masks.get(c),
            })
        };
        let other = 1 - slot;
        (
            core::array::from_fn(|c| view(c, other)),
            core::array::from_fn(|c| view(c, slot)),
        )
    }
}

//! The ORB descriptors of a dataset's frame sets as the odometry sees them:
//! each fisheye image warped into its hybrid image, ORB extracted there
//! with the odometry's settings and the hybrid validity mask, the four
//! cameras' descriptors stacked into one list per frame set (the rig-level
//! document of training, and the rig-level query of loop closing).

use crate::dataset::Dataset;
use crate::progress::Progress;
use crate::vo::{orb_scratch_bytes, HybridFrames, RigTables};
use anyhow::Context;
use omnislam_core::vo::odometry::OdometryParams;
use omnislam_core::vo::orb::{Descriptor, Keypoint, OrbExtractor, OrbParams};
use std::path::Path;

/// Most ORB features per camera image that [`RigDescriptors`] extracts.
pub const MAX_FEATURES: usize = 2048;

/// Extracts the rig-level descriptor lists of one dataset's frame sets.
pub struct RigDescriptors {
    data: Dataset,
    tables: RigTables,
    orb: OrbExtractor,
}

impl RigDescriptors {
    /// Opens the dataset at `dir` for `features` ORB features per camera
    /// (1 … [`MAX_FEATURES`]; the odometry's other ORB settings).
    pub fn open(dir: &Path, features: usize) -> anyhow::Result<Self> {
        if features == 0 || features > MAX_FEATURES {
            anyhow::bail!("features per camera must be 1 … {MAX_FEATURES}, got {features}");
        }
        let data = Dataset::open(dir).with_context(|| format!("opening {}", dir.display()))?;
        let tables = RigTables::new(&data.config)?;
        let orb = OrbExtractor::new(OrbParams {
            features,
            ..OdometryParams::default().orb
        });
        Ok(Self { data, tables, orb })
    }

    /// Frame sets in the dataset.
    pub fn len(&self) -> usize {
        self.data.len()
    }

    /// Whether the dataset has no frame sets.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// The descriptors of the frame sets at `indices` (positions in the
    /// dataset), one list per frame set with the cameras in rig order;
    /// reports each frame set to `progress` as `done_before + i + 1`.
    pub fn extract(
        &mut self,
        indices: &[usize],
        progress: &dyn Progress,
        done_before: usize,
    ) -> anyhow::Result<Vec<Vec<Descriptor>>> {
        let hybrid = self.tables.hybrid;
        let mut scratch = vec![0u8; orb_scratch_bytes(&hybrid, self.orb.params())?];
        // The extractor's fixed-capacity output, its type named by the
        // turbofish below (this crate does not name `heapless` itself).
        let mut keypoints = Default::default();
        let views = self.tables.views()?;
        let mut frames = HybridFrames::new(&views);
        let mut out = Vec::with_capacity(indices.len());
        for (i, &index) in indices.iter().enumerate() {
            let images = self.data.load_frame_set(index)?;
            frames.load(&views, 0, &images);
            let (_, current) = frames.frames(&views, 0);
            let mut set = Vec::new();
            for frame in current.iter().flatten() {
                let Some(image) = frame.pyramid.level(0) else {
                    continue;
                };
                let mask = frame.mask.map(|m| m.view().data());
                self.orb
                    .extract::<MAX_FEATURES>(image, mask, &mut scratch, &mut keypoints)
                    .map_err(|e| anyhow::anyhow!("ORB of frame set {index}: {e:?}"))?;
                set.extend(keypoints.iter().map(|k: &Keypoint| k.descriptor));
            }
            out.push(set);
            progress.advance(done_before + i + 1, "");
        }
        Ok(out)
    }
}

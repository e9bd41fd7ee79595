//! Parameters of TSDF integration.

use super::error::TsdfError;

/// How much a single ray update weighs before the drop-off (the ρ of the paper).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Weighting {
    /// ρ = 1 for every ray.
    Constant,
    /// ρ = 1/|P−O|² (|P−O| the ray length in metres): far, less certain
    /// points weigh less.
    InverseSquare,
}

impl Weighting {
    /// The weight ρ of a ray to a point `range` metres from the rig.
    #[inline]
    pub fn rho(self, range: f32) -> f32 {
        match self {
            Weighting::Constant => 1.0,
            Weighting::InverseSquare => 1.0 / (range * range),
        }
    }
}

/// What the integrator does when a ray needs a block the full store cannot give.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum FullPolicy {
    /// Skip the voxels of blocks that cannot be allocated, keep integrating
    /// the rest of the frame, and count them in
    /// [`IntegrationStats::voxels_dropped`](super::IntegrationStats::voxels_dropped) and
    /// [`IntegrationStats::rays_hit_full`](super::IntegrationStats::rays_hit_full).
    /// Existing blocks keep being updated.
    SkipAndCount,
    /// Stop at the first voxel that cannot be stored and return
    /// [`TsdfError::StoreFull`]. The rays integrated before it stay in the map.
    Error,
}

/// Parameters of the integrators (every length in metres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IntegratorConfig {
    /// Edge length `v` of a voxel.
    pub voxel_size: f32,
    /// Truncation distance `δ` (> 0): voxels within `δ` of the surface get
    /// the signed distance, those further in front get `+δ`, none behind
    /// `−δ` is touched.
    pub truncation: f32,
    /// Cap on a voxel's accumulated weight.
    pub max_weight: f32,
    /// The per-ray weight ρ.
    pub weighting: Weighting,
    /// Rays shorter than this (|P−O|) are skipped.
    pub min_ray_length: f32,
    /// Rays longer than this (and points at infinity) are not surface
    /// observations; see [`IntegratorConfig::clear_beyond_max`].
    pub max_ray_length: f32,
    /// Carve free space along each ray from the rig position up to the
    /// truncation band (voxel carving). Without it only the band `±δ`
    /// around the surface is updated.
    pub carve: bool,
    /// Rays beyond `max_ray_length` (or with inverse depth 0) carve free
    /// space up to `max_ray_length` (needs `carve`); otherwise they are skipped.
    pub clear_beyond_max: bool,
    /// Rays whose confidence (when a confidence map is given) is below this are skipped.
    pub min_confidence: f32,
    /// Fast carving (Voxblox's "fast" idea, deterministic here): rays are
    /// cast from the surface towards the rig; in the carving region a voxel
    /// in the ray's cone that was already updated in this frame (it carries
    /// the frame's stamp) is not updated again, and after this many such
    /// voxels in a row the ray stops (voxels the ray crosses outside its
    /// cone neither count nor break the run). Near the rig, where rays
    /// crowd, they stop soon; voxels between a stopped ray and the rig that
    /// no other ray updates miss this frame's carving. The truncation band
    /// is never skipped. 0 disables it (every ray carves all the way); the
    /// fast strategy ([`FastIntegrator`](super::FastIntegrator)) then uses
    /// [`FAST_STOP_AFTER`](super::FAST_STOP_AFTER).
    pub carving_stop_after: u16,
    /// Tangent-plane distance: each pixel's surface normal `n` is estimated
    /// from its neighbouring pixels, and voxels near `P` get the signed
    /// distance to the tangent plane there, `d = n·(X−P)` (n facing the
    /// rig), instead of the paper's along-ray `d = |P−O| − r·(X−O)` (`r` the
    /// unit ray). Both agree for a surface seen head-on; at incidence θ the
    /// along-ray value is `1/cos θ` times the distance and, off the ray, off
    /// by `(n·l)/cos θ` for a voxel centre at lateral offset `l`: views at
    /// different angles then disagree near the surface and their average
    /// shifts the zero crossing (into convex objects, by up to ~v/2). The
    /// plane is used up to `min(δ/cos θ, 4δ) + v` in front of `P` along the
    /// ray; further out, and for rays without a usable normal (depth
    /// discontinuity, incidence beyond [`MIN_INCIDENCE_COS`]), the paper's
    /// formula applies. Off: the paper's formula everywhere.
    pub normal_correction: bool,
    /// What to do when the block store is full.
    pub full_policy: FullPolicy,
}

/// Smallest `|cos|` of the angle between a ray and the surface normal for
/// the normal to be used (about 84°).
pub const MIN_INCIDENCE_COS: f32 = 0.1;

impl IntegratorConfig {
    /// Defaults for voxel size `v` metres: `δ = 3v`, weight cap 10⁴, ρ = 1,
    /// rays 0.1…30 m, carving and clearing on, no confidence threshold, fast
    /// carving off, tangent-plane distance on, skip-and-count when full.
    pub fn new(voxel_size: f32) -> Self {
        Self {
            voxel_size,
            truncation: 3.0 * voxel_size,
            max_weight: 1.0e4,
            weighting: Weighting::Constant,
            min_ray_length: 0.1,
            max_ray_length: 30.0,
            carve: true,
            clear_beyond_max: true,
            min_confidence: f32::NEG_INFINITY,
            carving_stop_after: 0,
            normal_correction: true,
            full_policy: FullPolicy::SkipAndCount,
        }
    }

    /// Checks that every value is in range.
    pub fn validate(&self) -> Result<(), TsdfError> {
        if !(self.voxel_size > 0.0 && self.voxel_size.is_finite()) {
            return Err(TsdfError::BadConfig("voxel_size"));
        }
        if !(self.truncation > 0.0 && self.truncation.is_finite()) {
            return Err(TsdfError::BadConfig("truncation"));
        }
        if !(self.max_weight > 0.0) {
            return Err(TsdfError::BadConfig("max_weight"));
        }
        if !(self.min_ray_length >= 0.0 && self.max_ray_length > self.min_ray_length)
            || !self.max_ray_length.is_finite()
        {
            return Err(TsdfError::BadConfig("min_ray_length/max_ray_length"));
        }
        Ok(())
    }
}

//! A simulated sequence: a scene rendered through a rig along its route and
//! written with ground truth in the OmniMVS layout
//! ([`crate::sim::sequence`]). `omnislam sim` is this job with its options
//! parsed.

use super::render::RenderOptions;
use super::scenes::{SceneKind, SceneParams};
use super::sequence::{generate, remove_written_entries, Jolt, SequenceSpec};
use crate::calib::load_rig;
use crate::progress::Progress;
use anyhow::{bail, Context};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Most frame sets one run renders.
pub const MAX_FRAMES: usize = 100_000;

/// What [`simulate`] renders. [`SimParams::new`] gives the documented
/// defaults for a scene and a frame count.
#[derive(Clone, Debug, PartialEq)]
pub struct SimParams {
    /// The scene.
    pub scene: SceneKind,
    /// Number of frame sets (1 … [`MAX_FRAMES`]).
    pub frames: usize,
    /// Seed of every random choice (scene, camera gains, noise); default 1.
    pub seed: u64,
    /// Rig file (any format [`crate::calib::read_rig_file`] reads); default
    /// `None`: the built-in 800×768 rig.
    pub rig_file: Option<PathBuf>,
    /// Distance between frames along the route, metres; default `None`:
    /// the scene's (urban 1, indoor 0.25, things 0.1).
    pub step: Option<f64>,
    /// Length of the route's loop, metres; default `None`: the scene's
    /// (urban 320, indoor 40, things π).
    pub loop_length: Option<f64>,
    /// After one loop, U-turn and revisit the route in the opposite
    /// direction; default off.
    pub revisit: bool,
    /// A sudden turn of the rig from one frame set on; default none.
    pub jolt: Option<Jolt>,
    /// Sub-samples per pixel side (1 … 8); default 2.
    pub supersample: usize,
    /// Render without camera effects (gain spread, vignetting, noise);
    /// default off.
    pub ideal: bool,
    /// Look the texture noise up for every sub-sample; default off (once
    /// per pixel where its sub-samples meet one surface).
    pub full_shading: bool,
    /// Walk the acceleration grid for every pixel (the reference path: the
    /// same images, slower); default off.
    pub grid_walk: bool,
    /// Write the ground-truth surface sample `scene_gt.ply`; default on.
    pub write_ply: bool,
    /// Write into an existing, non-empty folder, first removing the entries
    /// sim writes itself ([`remove_written_entries`]); default off.
    pub force: bool,
}

impl SimParams {
    /// `frames` frame sets of `scene` with every other parameter at its
    /// default.
    pub fn new(scene: SceneKind, frames: usize) -> Self {
        Self {
            scene,
            frames,
            seed: 1,
            rig_file: None,
            step: None,
            loop_length: None,
            revisit: false,
            jolt: None,
            supersample: 2,
            ideal: false,
            full_shading: false,
            grid_walk: false,
            write_ply: true,
            force: false,
        }
    }

    /// The sequence these parameters describe, after checking them.
    pub fn spec(&self) -> anyhow::Result<SequenceSpec> {
        if self.frames == 0 || self.frames > MAX_FRAMES {
            bail!("--frames must be 1 … {MAX_FRAMES}, got {}", self.frames);
        }
        if let Some(step) = self.step {
            if !(step > 0.0 && step <= 100.0) {
                bail!("--step must be a distance in (0, 100] metres, got {step}");
            }
        }
        if let Some(len) = self.loop_length {
            if !(len > 0.0 && len <= 1.0e5) {
                bail!("--loop-length must be in (0, 100000] metres, got {len}");
            }
        }
        if !(1..=8).contains(&self.supersample) {
            bail!("--supersample must be 1 … 8, got {}", self.supersample);
        }
        let mut scene = SceneParams::new(self.scene, self.seed);
        scene.loop_length = self.loop_length;
        let mut spec = SequenceSpec::new(scene, self.frames);
        spec.step = self.step;
        spec.revisit = self.revisit;
        if let Some(jolt) = self.jolt {
            if jolt.frame >= self.frames || !(jolt.degrees.abs() <= 180.0) {
                bail!(
                    "--jolt must name a frame set below {} and a turn of at most 180°, got {}:{}",
                    self.frames,
                    jolt.frame,
                    jolt.degrees
                );
            }
        }
        spec.jolt = self.jolt;
        spec.write_ply = self.write_ply;
        spec.render = if self.ideal {
            RenderOptions {
                seed: self.seed,
                ..RenderOptions::default()
            }
        } else {
            RenderOptions::realistic(self.seed)
        };
        spec.render.supersample = self.supersample;
        spec.render.shared_noise = !self.full_shading;
        spec.render.candidates = !self.grid_walk;
        Ok(spec)
    }
}

/// What [`simulate`] did.
#[derive(Clone, Debug, PartialEq)]
pub struct SimReport {
    /// The folder written.
    pub out: PathBuf,
    /// Frame sets written.
    pub frames: usize,
    /// The rig's name.
    pub rig: String,
    /// Entries of a former run removed first (with [`SimParams::force`]).
    pub removed: Vec<PathBuf>,
    /// Wall-clock seconds of the rendering and writing.
    pub seconds: f64,
}

/// Checks the output folder: absent, an empty folder, or `force`.
fn check_out(out: &Path, force: bool) -> anyhow::Result<()> {
    if !out.exists() {
        return Ok(());
    }
    if !out.is_dir() {
        bail!("--out {} exists and is not a folder", out.display());
    }
    let mut entries =
        std::fs::read_dir(out).with_context(|| format!("reading {}", out.display()))?;
    if entries.next().is_some() && !force {
        bail!(
            "--out {} is not empty (pass --force to write into it)",
            out.display()
        );
    }
    Ok(())
}

/// Renders the sequence `params` describe into `out` (absent, empty, or
/// with [`SimParams::force`] a former run's folder), reporting each frame
/// set written.
pub fn simulate(
    params: &SimParams,
    out: &Path,
    progress: &dyn Progress,
) -> anyhow::Result<SimReport> {
    let spec = params.spec()?;
    check_out(out, params.force)?;
    let rig = load_rig(params.rig_file.as_deref())?;
    // Fail on a rig that does not make four cameras before writing anything.
    rig.rig().with_context(|| format!("rig {}", rig.name()))?;
    let removed = if params.force && out.is_dir() {
        remove_written_entries(out, &rig).with_context(|| format!("clearing {}", out.display()))?
    } else {
        Vec::new()
    };
    if !removed.is_empty() {
        log::info!(
            "--force: removed {} entries of a former run from {}",
            removed.len(),
            out.display()
        );
    }
    progress.start(spec.frames);
    let start = Instant::now();
    generate(&spec, &rig, out, &|done| progress.advance(done, ""))
        .with_context(|| format!("writing {}", out.display()))?;
    progress.finish();
    Ok(SimReport {
        out: out.to_path_buf(),
        frames: spec.frames,
        rig: rig.name(),
        removed,
        seconds: start.elapsed().as_secs_f64(),
    })
}

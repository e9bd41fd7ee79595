//! The frame loop of a depth job over a dataset, whatever estimates the
//! maps: each selected frame set loaded, its map estimated, written in the
//! depth-output format ([`crate::io::depth_output`]) and recorded in
//! `depth.json`, its stage times summed and the progress advanced. The
//! sweep ([`super::job::run_dataset`]) and the networks
//! ([`super::net_job::run_dataset_network`]) both run it, with their own
//! estimator and stage times.

use super::job::write_frame;
use super::net_cpu::NetStageTimes;
use super::{frame_of, DepthMap, Frame, StageTimes};
use crate::dataset::Dataset;
use crate::io::depth_output::DepthMeta;
use crate::progress::Progress;
use anyhow::Context;
use std::path::Path;

/// Per-stage wall-clock seconds of one frame that the loop sums over the
/// frames of a run (the stages differ between estimators).
pub trait FrameStageTimes: Default {
    /// Adds the seconds of `frame` to `self`, stage by stage.
    fn add(&mut self, frame: &Self);
    /// Sum of all stages, seconds.
    fn total(&self) -> f64;
}

impl FrameStageTimes for StageTimes {
    fn add(&mut self, frame: &Self) {
        self.normalize += frame.normalize;
        self.warp += frame.warp;
        self.cost += frame.cost;
        self.sgm += frame.sgm;
        self.regression += frame.regression;
    }

    fn total(&self) -> f64 {
        StageTimes::total(self)
    }
}

impl FrameStageTimes for NetStageTimes {
    fn add(&mut self, frame: &Self) {
        self.features += frame.features;
        self.sweep += frame.sweep;
        self.encoder += frame.encoder;
        self.decoder += frame.decoder;
        self.regression += frame.regression;
    }

    fn total(&self) -> f64 {
        NetStageTimes::total(self)
    }
}

/// What [`estimate_frames`] computed.
#[derive(Clone, Debug, PartialEq)]
pub struct FramesDone<T> {
    /// Numbers of the frames computed, in order.
    pub frames: Vec<u64>,
    /// Seconds per stage, summed over those frames.
    pub times: T,
}

/// Runs `estimate` on the frame sets `selected` (indices into `ds.frames`)
/// of `ds`, in order, and writes each map into `out` (index TIFF, colour
/// and confidence PNGs over `meta.ndepth` hypotheses), recording it in
/// `meta` and `out/depth.json` as it is written. `progress` is started with
/// the count, advanced after each frame with its seconds per frame and
/// finished after the last; an error stops the loop, naming the frame, with
/// the frames before it written and listed.
pub fn estimate_frames<T, E>(
    ds: &Dataset,
    selected: &[usize],
    out: &Path,
    meta: &mut DepthMeta,
    progress: &dyn Progress,
    mut estimate: impl FnMut(&Frame<'_>) -> Result<(DepthMap, T), E>,
) -> anyhow::Result<FramesDone<T>>
where
    T: FrameStageTimes,
    E: std::error::Error + Send + Sync + 'static,
{
    progress.start(selected.len());
    let mut done = FramesDone {
        frames: Vec::with_capacity(selected.len()),
        times: T::default(),
    };
    for &i in selected {
        let number = ds.frames[i];
        let images = ds
            .load_frame_set(i)
            .with_context(|| format!("loading frame {number}"))?;
        let frame = frame_of(&images)?;
        let (map, t) = estimate(&frame).with_context(|| format!("depth of frame {number}"))?;
        write_frame(out, number, &map, meta.ndepth)?;
        meta.add_frame(out, number)?;
        done.times.add(&t);
        done.frames.push(number);
        progress.advance(done.frames.len(), &format!("{:.2} s/frame", t.total()));
    }
    progress.finish();
    Ok(done)
}

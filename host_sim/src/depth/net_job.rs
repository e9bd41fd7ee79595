//! Depth over a dataset by a learned network: [`super::job::run_dataset`]'s
//! job with [`super::net_depth::NetworkDepth`] in place of the sweep, the
//! same output (`NNNNN.tiff` index maps, colour and confidence PNGs,
//! `depth.json`), `depth.json`'s `params` naming the method, the weights
//! and their parameter count, so that a folder of one network's maps is
//! never continued with another's.

use super::frame_loop::estimate_frames;
use super::job::load_invalid_masks;
use super::net_cpu::NetStageTimes;
use super::net_depth::{DepthMethod, NetworkDepth, WeightsSource};
use super::{Backend, SweepSettings};
use crate::dataset::{select_frames, Dataset, FrameSelection};
use crate::io::depth_output::DepthMeta;
use crate::progress::Progress;
use anyhow::Context;
use std::path::{Path, PathBuf};

/// What [`run_dataset_network`] computes.
#[derive(Clone, Debug, PartialEq)]
pub struct NetJobParams {
    /// Frames to process; `None`: all.
    pub frames: Option<FrameSelection>,
    /// The network (not [`DepthMethod::Classical`]).
    pub method: DepthMethod,
    /// Its weights.
    pub weights: WeightsSource,
    /// Grid and hypotheses (the classical parameters are not used).
    pub sweep: SweepSettings,
    /// Vulkan (falling back to the CPU with a warning) or the CPU.
    pub backend: Backend,
}

/// What [`run_dataset_network`] did.
#[derive(Clone, Debug, PartialEq)]
pub struct NetJobReport {
    /// The folder written.
    pub out: PathBuf,
    /// Numbers of the frames computed, in order.
    pub frames: Vec<u64>,
    /// Seconds per stage, summed over those frames.
    pub times: NetStageTimes,
}

/// `depth.json`'s `params` of a network run.
pub fn network_params_json(
    method: DepthMethod,
    weights: &WeightsSource,
    ch: usize,
    parameters: usize,
) -> serde_json::Value {
    serde_json::json!({
        "method": method.name(),
        "weights": weights.describe(),
        "channels": ch,
        "parameters": parameters,
    })
}

/// Estimates the depth of the selected frame sets of `data` into `out` with
/// the network of `params`.
pub fn run_dataset_network(
    data: &Path,
    out: &Path,
    params: &NetJobParams,
    progress: &dyn Progress,
) -> anyhow::Result<NetJobReport> {
    let size = params.method.network().ok_or_else(|| {
        anyhow::anyhow!("the classical sweep is `omnislam depth --method classical`")
    })?;
    let weights = params
        .weights
        .load(size)
        .with_context(|| format!("loading the weights {}", params.weights.describe()))?;
    let ds =
        Dataset::open(data).with_context(|| format!("opening the dataset {}", data.display()))?;
    let rig = ds.config.rig()?;
    let selected = select_frames(params.frames.as_ref(), &ds.frames)?;
    let geometry = params.sweep.geometry(ds.config.min_depth)?;
    let mut meta = DepthMeta::new(&geometry, &params.sweep.params, String::new(), data);
    meta.params = network_params_json(
        params.method,
        &params.weights,
        weights.channels,
        weights.parameters,
    );
    meta.continue_in(out)?;
    progress.message(&format!(
        "preparing {} ({} parameters) at {}x{}x{} for {}",
        params.method.name(),
        weights.parameters,
        geometry.grid.width,
        geometry.grid.height,
        geometry.hypotheses.count,
        ds.config.name()
    ));
    let invalid = load_invalid_masks(&ds, progress)?;
    let net = NetworkDepth::on(&rig, geometry, weights, &invalid, params.backend)?;
    meta.backend = net.backend_name();
    progress.message(&format!("backend: {}", meta.backend));
    let done = estimate_frames(&ds, &selected, out, &mut meta, progress, |frame| {
        net.estimate(frame)
    })?;
    Ok(NetJobReport {
        out: out.to_path_buf(),
        frames: done.frames,
        times: done.times,
    })
}

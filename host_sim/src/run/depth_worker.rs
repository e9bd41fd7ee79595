//! The pipeline's depth estimator on the host: the sweep (Vulkan or the
//! CPU reference) on a thread of its own, so that a frame set's depth is
//! computed beside its odometry; every map is written to `OUT/depth/` in
//! the depth-output format as it arrives.

use crate::dataset::GreyImage;
use crate::depth::job::write_frame;
use crate::depth::{frame_of, Backend, DepthEstimator as Sweep, DepthMap};
use crate::io::depth_output::DepthMeta;
use anyhow::Context;
use omnislam_core::camera::Rig;
use omnislam_core::image::ImageView;
use omnislam_core::pipeline::{DepthEstimator, DepthMapRef};
use omnislam_core::sweep::{SweepGeometry, SweepParams};
use omnislam_core::tsdf::DepthEncoding;
use std::path::PathBuf;
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Instant;

/// What the sweep needs to start: the rig, the sweep's shape and
/// parameters, the backend and the cameras' invalid masks.
pub struct SweepSetup {
    /// The rig (camera models and poses).
    pub rig: Rig<{ crate::depth::CAMERAS }>,
    /// The sweep's shape.
    pub geometry: SweepGeometry,
    /// Its parameters.
    pub params: SweepParams,
    /// Vulkan or the CPU.
    pub backend: Backend,
    /// One invalid mask per camera (`None`: none).
    pub invalid: Vec<Option<GreyImage>>,
}

/// A frame set to estimate.
struct Job {
    frame: u32,
    number: u64,
    images: Vec<GreyImage>,
}

/// An estimate, written.
struct Done {
    frame: u32,
    map: DepthMap,
    estimate_s: f64,
    write_s: f64,
}

/// Time the depth thread spent, seconds, over a run.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct DepthWork {
    /// Maps computed.
    pub maps: usize,
    /// Estimating them (the sweep).
    pub estimate_s: f64,
    /// Writing them (TIFF, PNGs, `depth.json`).
    pub write_s: f64,
}

/// The sweep on its thread, implementing the core's
/// [`DepthEstimator`]: `request` hands the frame set over and returns,
/// `receive` waits for its map. With `serial`, `request` waits too (the
/// depth then runs in front of the odometry: the benchmark's baseline).
pub struct DepthWorker {
    jobs: Option<mpsc::SyncSender<Job>>,
    results: mpsc::Receiver<anyhow::Result<Done>>,
    thread: Option<JoinHandle<()>>,
    numbers: Vec<u64>,
    encoding: DepthEncoding,
    geometry: SweepGeometry,
    backend: String,
    serial: bool,
    ready: Option<Done>,
    current: Option<Done>,
    work: DepthWork,
}

impl DepthWorker {
    /// Starts the sweep of `setup` on its thread, writing the maps of the
    /// dataset `data` (frame numbers `numbers`, by frame set index) into
    /// `dir`. Returns once the sweep is ready (its tables built), or with
    /// the reason it could not start.
    pub fn start(
        setup: SweepSetup,
        data: &std::path::Path,
        numbers: Vec<u64>,
        dir: PathBuf,
        serial: bool,
    ) -> anyhow::Result<Self> {
        let mut meta = DepthMeta::new(&setup.geometry, &setup.params, String::new(), data);
        meta.continue_in(&dir)?;
        let (job_tx, job_rx) = mpsc::sync_channel::<Job>(1);
        let (done_tx, done_rx) = mpsc::channel::<anyhow::Result<Done>>();
        let (ready_tx, ready_rx) = mpsc::channel::<anyhow::Result<String>>();
        let geometry = setup.geometry;
        let ndepth = geometry.hypotheses.count;
        let thread = std::thread::Builder::new()
            .name("depth".into())
            .spawn(move || {
                // The sweep is made on its own thread: a Vulkan device is
                // then used by one thread only.
                let made = Sweep::with_invalid_masks(
                    &setup.rig,
                    setup.geometry,
                    setup.params,
                    setup.backend,
                    &setup.invalid,
                );
                let mut sweep = match made {
                    Ok(s) => s,
                    Err(e) => {
                        let _ = ready_tx.send(Err(anyhow::Error::new(e)));
                        return;
                    }
                };
                meta.backend = sweep.backend_name();
                let _ = ready_tx.send(Ok(meta.backend.clone()));
                for job in job_rx {
                    let done = estimate(&mut sweep, &mut meta, &dir, ndepth, job);
                    if done_tx.send(done).is_err() {
                        return;
                    }
                }
            })
            .context("starting the depth thread")?;
        let backend = ready_rx
            .recv()
            .context("the depth thread stopped while preparing the sweep")??;
        Ok(Self {
            jobs: Some(job_tx),
            results: done_rx,
            thread: Some(thread),
            numbers,
            encoding: DepthEncoding::InverseDepthIndex(geometry.hypotheses),
            geometry,
            backend,
            serial,
            ready: None,
            current: None,
            work: DepthWork::default(),
        })
    }

    /// The backend in use (`cpu` or `vulkan (<device>)`).
    pub fn backend(&self) -> &str {
        &self.backend
    }

    /// Time spent so far.
    pub fn work(&self) -> DepthWork {
        self.work
    }

    /// The map most recently received (its index and confidence), if any.
    pub fn current(&self) -> Option<&DepthMap> {
        self.current.as_ref().map(|d| &d.map)
    }

    /// Waits for the next result of the thread.
    fn wait(&mut self) -> anyhow::Result<Done> {
        let done = self
            .results
            .recv()
            .map_err(|_| anyhow::anyhow!("the depth thread stopped"))??;
        self.work.maps += 1;
        self.work.estimate_s += done.estimate_s;
        self.work.write_s += done.write_s;
        Ok(done)
    }

    /// Stops the thread (after the map in progress, if any: dropping the
    /// worker joins it) and returns the time spent.
    pub fn stop(self) -> DepthWork {
        self.work
    }
}

/// Estimates and writes one frame set.
fn estimate(
    sweep: &mut Sweep,
    meta: &mut DepthMeta,
    dir: &std::path::Path,
    ndepth: usize,
    job: Job,
) -> anyhow::Result<Done> {
    let number = job.number;
    let t = Instant::now();
    let frame = frame_of(&job.images)?;
    let (map, _) = sweep
        .estimate(&frame)
        .with_context(|| format!("depth of frame {number}"))?;
    let estimate_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    write_frame(dir, number, &map, ndepth)?;
    meta.add_frame(dir, number)?;
    Ok(Done {
        frame: job.frame,
        map,
        estimate_s,
        write_s: t.elapsed().as_secs_f64(),
    })
}

impl DepthEstimator<{ crate::depth::CAMERAS }> for DepthWorker {
    type Error = anyhow::Error;

    fn request(
        &mut self,
        frame: u32,
        images: &[ImageView<'_>; crate::depth::CAMERAS],
    ) -> anyhow::Result<()> {
        let number = *self
            .numbers
            .get(frame as usize)
            .with_context(|| format!("frame set {frame} is not in the dataset"))?;
        let images = images
            .iter()
            .map(|v| GreyImage {
                width: v.width(),
                height: v.height(),
                data: (0..v.height())
                    .flat_map(|r| v.row(r).unwrap_or_default().iter().copied())
                    .collect(),
            })
            .collect();
        let jobs = self.jobs.as_ref().context("the depth thread was stopped")?;
        jobs.send(Job {
            frame,
            number,
            images,
        })
        .map_err(|_| anyhow::anyhow!("the depth thread stopped"))?;
        if self.serial {
            self.ready = Some(self.wait()?);
        }
        Ok(())
    }

    fn receive(&mut self, frame: u32) -> anyhow::Result<DepthMapRef<'_>> {
        let done = match self.ready.take() {
            Some(d) => d,
            None => self.wait()?,
        };
        anyhow::ensure!(
            done.frame == frame,
            "the depth thread answered frame set {} for {frame}",
            done.frame
        );
        let done = self.current.insert(done);
        Ok(DepthMapRef {
            grid: self.geometry.grid,
            values: &done.map.index,
            encoding: self.encoding,
            confidence: Some(&done.map.confidence),
        })
    }
}

impl Drop for DepthWorker {
    fn drop(&mut self) {
        self.jobs = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

//! The pipeline's map on the host: a TSDF volume fused on a thread of its
//! own, so that a keyframe's integration runs beside the next frame sets'
//! odometry.

use crate::map::HostTsdf;
use omnislam_core::math::Se3;
use omnislam_core::pipeline::{DepthMapRef, MapIntegrator, MapStats};
use omnislam_core::tsdf::DepthEncoding;
use std::sync::{mpsc, Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Instant;

/// A map to fuse: the values copied out of the estimator's buffer.
struct Job {
    frame: u32,
    values: Vec<f32>,
    confidence: Option<Vec<f32>>,
    encoding: DepthEncoding,
    T_world_rig: Se3,
}

/// What the thread has done so far.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct MapWork {
    /// Maps fused.
    pub frames: usize,
    /// Time spent integrating them, seconds.
    pub integrate_s: f64,
    /// Rays cast.
    pub rays_cast: u64,
    /// Voxel updates.
    pub voxel_updates: u64,
    /// Voxel updates dropped because the block store was full.
    pub voxels_dropped: u64,
    /// Blocks allocated.
    pub blocks: usize,
}

/// The TSDF on its thread, implementing the core's [`MapIntegrator`]:
/// `integrate` queues a copy of the map (waiting only when two are queued
/// already) and returns.
pub struct MapWorker {
    jobs: Option<mpsc::SyncSender<Job>>,
    thread: Option<JoinHandle<anyhow::Result<HostTsdf>>>,
    work: Arc<Mutex<MapWork>>,
    capacity: usize,
}

impl MapWorker {
    /// Starts fusing into `map` on a thread.
    pub fn start(mut map: HostTsdf) -> anyhow::Result<Self> {
        let (tx, rx) = mpsc::sync_channel::<Job>(2);
        let work = Arc::new(Mutex::new(MapWork::default()));
        let capacity = map.block_capacity();
        let shared = Arc::clone(&work);
        let thread = std::thread::Builder::new()
            .name("tsdf".into())
            .spawn(move || {
                for job in rx {
                    let t = Instant::now();
                    let stats = map
                        .integrate(
                            &job.values,
                            job.encoding,
                            job.confidence.as_deref(),
                            &job.T_world_rig,
                        )
                        .map_err(|e| anyhow::anyhow!("fusing frame set {}: {e}", job.frame))?;
                    let mut w = shared.lock().map_err(|_| anyhow::anyhow!("poisoned"))?;
                    w.frames += 1;
                    w.integrate_s += t.elapsed().as_secs_f64();
                    w.rays_cast += stats.rays_cast as u64;
                    w.voxel_updates += stats.voxel_updates;
                    w.voxels_dropped += stats.voxels_dropped;
                    w.blocks = map.block_count();
                }
                Ok(map)
            })
            .map_err(|e| anyhow::anyhow!("starting the TSDF thread: {e}"))?;
        Ok(Self {
            jobs: Some(tx),
            thread: Some(thread),
            work,
            capacity,
        })
    }

    /// What the thread has done so far.
    pub fn work(&self) -> MapWork {
        self.work.lock().map(|w| *w).unwrap_or_default()
    }

    /// Waits for every queued map to be fused and returns the map, or the
    /// error that stopped the thread.
    pub fn finish(mut self) -> anyhow::Result<(HostTsdf, MapWork)> {
        self.jobs = None;
        let thread = self
            .thread
            .take()
            .ok_or_else(|| anyhow::anyhow!("the TSDF thread is gone"))?;
        let map = thread
            .join()
            .map_err(|_| anyhow::anyhow!("the TSDF thread panicked"))??;
        Ok((map, self.work()))
    }

    /// The error that stopped the thread (it stops only on one).
    fn stopped(&mut self) -> anyhow::Error {
        self.jobs = None;
        match self.thread.take().map(JoinHandle::join) {
            Some(Ok(Err(e))) => e,
            Some(Err(_)) => anyhow::anyhow!("the TSDF thread panicked"),
            _ => anyhow::anyhow!("the TSDF thread stopped"),
        }
    }
}

impl MapIntegrator for MapWorker {
    type Error = anyhow::Error;

    fn integrate(
        &mut self,
        frame: u32,
        depth: &DepthMapRef<'_>,
        T_world_rig: &Se3,
    ) -> anyhow::Result<()> {
        let job = Job {
            frame,
            values: depth.values.to_vec(),
            confidence: depth.confidence.map(<[f32]>::to_vec),
            encoding: depth.encoding,
            T_world_rig: *T_world_rig,
        };
        let sent = match &self.jobs {
            Some(tx) => tx.send(job).is_ok(),
            None => false,
        };
        if sent {
            Ok(())
        } else {
            Err(self.stopped())
        }
    }

    fn stats(&self) -> MapStats {
        let w = self.work();
        MapStats {
            frames: w.frames as u32,
            blocks: w.blocks as u32,
            block_capacity: self.capacity as u32,
            voxels_dropped: w.voxels_dropped,
        }
    }
}

impl Drop for MapWorker {
    fn drop(&mut self) {
        self.jobs = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

//! `omnislam calib`: rig summary, projection and unprojection, a perturbed
//! rig, and the extrinsics of two rigs compared.

use crate::calib::{self, quality, rig_diff, RigConfig};
use anyhow::{bail, Context};
use clap::{Args, Subcommand, ValueEnum};
use omnislam_core::camera::{CameraModel, Rig};
use omnislam_core::math::{Vector2, Vector3};
use std::io::{BufRead, Write};
use std::path::PathBuf;

/// Arguments of `omnislam calib`.
#[derive(Debug, Args)]
pub struct CalibArgs {
    /// Rig file: OmniMVS config.yaml, Kalibr camchain.yaml or an OCamCalib
    /// rig file (default: the built-in rig).
    #[arg(long, global = true)]
    config: Option<PathBuf>,
    /// Write the built-in default rig as an OmniMVS config.yaml to FILE.
    #[arg(long, value_name = "FILE")]
    write_default: Option<PathBuf>,
    #[command(subcommand)]
    action: Option<CalibAction>,
}

#[derive(Debug, Subcommand)]
enum CalibAction {
    /// Read `x y z` lines (metres) on stdin, write `col row` (or `nan nan`).
    Project(PointArgs),
    /// Read `col row` lines on stdin, write `ox oy oz dx dy dz` (or `nan …`).
    Unproject(PointArgs),
    /// Write the rig with one camera's extrinsics perturbed (the input of an
    /// extrinsics-refinement experiment).
    Perturb(PerturbArgs),
    /// Per camera, how far the extrinsics of `--other` are from the rig's.
    Compare(CompareArgs),
}

#[derive(Debug, Args)]
struct PerturbArgs {
    /// Camera id (1-based).
    #[arg(long)]
    cam: u32,
    /// Rotation about `--axis` in the camera's frame, degrees.
    #[arg(long, default_value_t = 1.0)]
    degrees: f64,
    /// Rotation axis `x,y,z` (camera frame; normalised).
    #[arg(long, default_value = "0.3,1,-0.5", value_parser = parse_vector)]
    axis: Vector3<f64>,
    /// Move of the camera centre along `--direction`, metres.
    #[arg(long, default_value_t = 0.02)]
    metres: f64,
    /// Direction `x,y,z` of the move (rig frame; normalised).
    #[arg(long, default_value = "1,-1,0.5", value_parser = parse_vector)]
    direction: Vector3<f64>,
    /// The perturbed rig's OmniMVS config.yaml.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Debug, Args)]
struct CompareArgs {
    /// The other rig file (e.g. a run's `rig_refined.yaml`).
    #[arg(long)]
    other: PathBuf,
}

/// `x,y,z` as a vector.
fn parse_vector(s: &str) -> Result<Vector3<f64>, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>().map_err(|e| format!("{x:?}: {e}")))
        .collect::<Result<_, _>>()?;
    match v.as_slice() {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok(Vector3::new(*x, *y, *z)),
        _ => Err(format!("expected three finite numbers x,y,z, got {s:?}")),
    }
}

#[derive(Debug, Args)]
struct PointArgs {
    /// Camera id as the config numbers it (1-based: cam1 … cam4).
    #[arg(long)]
    cam: u32,
    /// Frame of the points and rays.
    #[arg(long, value_enum, default_value_t = Frame::Rig)]
    frame: Frame,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Frame {
    /// The rig frame (y down, centred on the rig).
    Rig,
    /// The camera's own frame (x right, y down, z forward).
    Cam,
}

/// Runs `omnislam calib`.
pub fn run(args: &CalibArgs) -> anyhow::Result<()> {
    if let Some(out) = &args.write_default {
        if args.config.is_some() || args.action.is_some() {
            bail!("--write-default takes no --config and no subcommand");
        }
        calib::omnimvs::write_config(&calib::default_rig(), out)?;
        println!("wrote the built-in default rig to {}", out.display());
        return Ok(());
    }
    let config = calib::load_rig(args.config.as_deref())?;
    let rig = config.rig()?;
    match &args.action {
        None => summary(&config, &rig),
        Some(CalibAction::Project(p)) => project(&config, &rig, p),
        Some(CalibAction::Unproject(p)) => unproject(&config, &rig, p),
        Some(CalibAction::Perturb(p)) => perturb(&config, p),
        Some(CalibAction::Compare(c)) => compare(&config, c),
    }
}

fn perturb(config: &RigConfig, p: &PerturbArgs) -> anyhow::Result<()> {
    camera_index(config, p.cam)?;
    let out = rig_diff::perturbed(config, p.cam, p.degrees, &p.axis, p.metres, &p.direction)
        .context("--axis and --direction must not be zero")?;
    calib::omnimvs::write_config(&out, &p.out)?;
    println!(
        "wrote {} with cam{} rotated {}° and moved {} m",
        p.out.display(),
        p.cam,
        p.degrees,
        p.metres
    );
    Ok(())
}

fn compare(config: &RigConfig, c: &CompareArgs) -> anyhow::Result<()> {
    let other = calib::load_rig(Some(&c.other))?;
    for d in rig_diff::extrinsics_difference(config, &other)? {
        println!(
            "cam{}: {:.4} m, {:.3}°",
            d.cam_id, d.translation_m, d.rotation_deg
        );
    }
    Ok(())
}

fn camera_index(config: &RigConfig, cam: u32) -> anyhow::Result<usize> {
    config
        .cameras
        .iter()
        .position(|c| c.cam_id == cam)
        .with_context(|| {
            let ids: Vec<String> = config
                .cameras
                .iter()
                .map(|c| c.cam_id.to_string())
                .collect();
            format!(
                "no camera with id {cam} in {} (ids: {})",
                config.name(),
                ids.join(", ")
            )
        })
}

fn summary<const N: usize>(config: &RigConfig, rig: &Rig<N>) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "rig: {}", config.name())?;
    writeln!(
        out,
        "cameras: {}   sweep min depth: {} m   images: {}",
        config.cameras.len(),
        config.min_depth,
        config.img_fmt
    )?;
    for cam in &config.cameras {
        let m = &cam.model;
        let size = m.image_size();
        let t = cam.T_rig_cam.translation;
        let axis = cam.T_rig_cam.transform_vector(&Vector3::z());
        writeln!(
            out,
            "cam{} ({}): model {}, {}x{} px, FOV {:.1} deg, centre ({:.3}, {:.3}, {:.3}) m, optical axis ({:.3}, {:.3}, {:.3})",
            cam.cam_id,
            cam.img_dir,
            m.model_name(),
            size.width,
            size.height,
            m.max_fov().to_degrees(),
            t.x,
            t.y,
            t.z,
            axis.x,
            axis.y,
            axis.z
        )?;
        // A 2-pixel grid is exhaustive enough and takes well under a second.
        let rt = quality::round_trip(m, 2.0);
        writeln!(
            out,
            "  round trip unproject->project over {} valid of {} sampled pixels: max {:.2e} px, mean {:.2e} px, failures {}",
            rt.valid, rt.sampled, rt.max_px, rt.mean_px, rt.failures
        )?;
        if let Some(worst) = quality::inv_poly_inconsistency(m, 2.0) {
            writeln!(out, "  inv_poly vs exact inverse of poly: up to {worst:.3} px (projection uses the exact inverse)")?;
        }
    }
    writeln!(out, "baselines (m):")?;
    for i in 0..N {
        let row: Vec<String> = (0..N)
            .map(|j| format!("{:.3}", rig.baseline(i, j).unwrap_or(f64::NAN)))
            .collect();
        writeln!(out, "  cam{}: {}", config.cameras[i].cam_id, row.join("  "))?;
    }
    Ok(())
}

/// Parses `K` whitespace-separated numbers of input line `no`.
fn parse_line<const K: usize>(line: &str, no: usize) -> anyhow::Result<[f64; K]> {
    let values: Vec<f64> = line
        .split_whitespace()
        .map(str::parse)
        .collect::<Result<_, _>>()
        .with_context(|| format!("stdin line {no}: not numbers: {line:?}"))?;
    <[f64; K]>::try_from(values.as_slice()).map_err(|_| {
        anyhow::anyhow!(
            "stdin line {no}: expected {K} numbers, found {}",
            values.len()
        )
    })
}

/// Reads lines of `K` numbers on stdin (blank lines skipped) and writes what
/// `answer` makes of each to stdout; stops at the first bad line.
fn answer_lines<const K: usize>(
    mut answer: impl FnMut([f64; K], &mut dyn Write) -> std::io::Result<()>,
) -> anyhow::Result<()> {
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    for (i, line) in std::io::stdin().lock().lines().enumerate() {
        let line = line?;
        if line.trim().is_empty() {
            continue;
        }
        answer(parse_line::<K>(&line, i + 1)?, &mut out)?;
    }
    out.flush()?;
    Ok(())
}

fn project<const N: usize>(
    config: &RigConfig,
    rig: &Rig<N>,
    args: &PointArgs,
) -> anyhow::Result<()> {
    let k = camera_index(config, args.cam)?;
    let cam = &config.cameras[k];
    answer_lines(|[x, y, z], out| {
        let p = Vector3::new(x, y, z);
        let px = match args.frame {
            Frame::Rig => rig.project(k, &p),
            Frame::Cam => cam.model.project(&p),
        };
        match px {
            Some(px) => writeln!(out, "{:.6} {:.6}", px.x, px.y),
            None => writeln!(out, "nan nan"),
        }
    })
}

fn unproject<const N: usize>(
    config: &RigConfig,
    rig: &Rig<N>,
    args: &PointArgs,
) -> anyhow::Result<()> {
    let k = camera_index(config, args.cam)?;
    let cam = &config.cameras[k];
    answer_lines(|[col, row], out| {
        let px = Vector2::new(col, row);
        let ray = match args.frame {
            Frame::Rig => rig.unproject(k, &px),
            Frame::Cam => cam.model.unproject(&px).map(|d| (Vector3::zeros(), d)),
        };
        match ray {
            Some((o, d)) => writeln!(
                out,
                "{:.9} {:.9} {:.9} {:.9} {:.9} {:.9}",
                o.x, o.y, o.z, d.x, d.y, d.z
            ),
            None => writeln!(out, "nan nan nan nan nan nan"),
        }
    })
}

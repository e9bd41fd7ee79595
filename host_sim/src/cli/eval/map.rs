//! `omnislam eval map`: completeness and accuracy of a mesh against a
//! ground-truth mesh or point set, as the OmniSLAM paper defines them
//! (nearest-vertex distances, thresholds in metres); prints JSON.

use crate::map::evaluate_mesh_files;
use clap::Args;
use std::path::PathBuf;

/// Arguments of `omnislam eval map`.
#[derive(Debug, Args)]
pub struct EvalMapArgs {
    /// The estimated mesh (PLY, e.g. `OUT/mesh.ply`).
    #[arg(long)]
    pub pred: PathBuf,
    /// The ground-truth mesh or point cloud (PLY; only its vertices are used).
    #[arg(long)]
    pub gt: PathBuf,
    /// Comma-separated thresholds, metres.
    #[arg(long, value_delimiter = ',', default_value = "0.05,0.1,0.2")]
    pub thresholds: Vec<f64>,
}

/// Runs `omnislam eval map`: prints [`evaluate_mesh_files`]'s result as
/// JSON.
pub fn run(args: &EvalMapArgs) -> anyhow::Result<()> {
    let evaluation = evaluate_mesh_files(&args.pred, &args.gt, &args.thresholds)?;
    println!(
        "{}",
        serde_json::to_string_pretty(&serde_json::to_value(evaluation)?)?
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::{write_ply, Mesh};

    #[test]
    fn evaluates_ply_files_and_rejects_bad_input() {
        let dir = std::env::temp_dir().join(format!("omnislam-eval-map-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mesh = Mesh {
            vertices: (0..50).map(|i| [i as f32 * 0.1, 0.0, 0.0]).collect(),
            normals: Vec::new(),
            triangles: vec![[0, 1, 2]],
        };
        let p = dir.join("m.ply");
        write_ply(&p, &mesh).unwrap();
        let args = |t: Vec<f64>, gt: PathBuf| EvalMapArgs {
            pred: p.clone(),
            gt,
            thresholds: t,
        };
        run(&args(vec![0.05, 0.1], p.clone())).unwrap();
        assert!(run(&args(vec![-0.1], p.clone())).is_err());
        assert!(run(&args(vec![], p.clone())).is_err());
        assert!(run(&args(vec![0.1], dir.join("missing.ply"))).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}

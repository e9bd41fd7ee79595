//! `omnislam eval depth`: depth-map accuracy against ground truth (issue 4; not built yet).

use clap::Args;

/// Arguments of `omnislam eval depth`.
#[derive(Debug, Args)]
pub struct EvalDepthArgs {}

/// Runs `omnislam eval depth`.
pub fn run(_args: &EvalDepthArgs) -> anyhow::Result<()> {
    anyhow::bail!("`omnislam eval depth` is not built yet (issue 4)")
}

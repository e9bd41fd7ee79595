//! `omnislam sim`: render a synthetic rig sequence with ground truth (issue 3; not built yet).

use clap::Args;

/// Arguments of `omnislam sim`.
#[derive(Debug, Args)]
pub struct SimArgs {}

/// Runs `omnislam sim`.
pub fn run(_args: &SimArgs) -> anyhow::Result<()> {
    anyhow::bail!("`omnislam sim` is not built yet (issue 3)")
}

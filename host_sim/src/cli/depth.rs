//! `omnislam depth`: 360° depth by spherical sweeping (issue 4; not built yet).

use clap::Args;

/// Arguments of `omnislam depth`.
#[derive(Debug, Args)]
pub struct DepthArgs {}

/// Runs `omnislam depth`.
pub fn run(_args: &DepthArgs) -> anyhow::Result<()> {
    anyhow::bail!("`omnislam depth` is not built yet (issue 4)")
}

//! `omnislam map`: TSDF fusion of depth and poses into a mesh (issue 5; not built yet).

use clap::Args;

/// Arguments of `omnislam map`.
#[derive(Debug, Args)]
pub struct MapArgs {}

/// Runs `omnislam map`.
pub fn run(_args: &MapArgs) -> anyhow::Result<()> {
    anyhow::bail!("`omnislam map` is not built yet (issue 5)")
}

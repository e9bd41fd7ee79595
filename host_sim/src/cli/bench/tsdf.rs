//! `omnislam bench tsdf`: TSDF integration and meshing speed (issue 5; not built yet).

use clap::Args;

/// Arguments of `omnislam bench tsdf`.
#[derive(Debug, Args)]
pub struct BenchTsdfArgs {}

/// Runs `omnislam bench tsdf`.
pub fn run(_args: &BenchTsdfArgs) -> anyhow::Result<()> {
    anyhow::bail!("`omnislam bench tsdf` is not built yet (issue 5)")
}

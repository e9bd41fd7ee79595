//! `omnislam bench depth`: sweep stage timings, CPU and Vulkan (issue 4; not built yet).

use clap::Args;

/// Arguments of `omnislam bench depth`.
#[derive(Debug, Args)]
pub struct BenchDepthArgs {}

/// Runs `omnislam bench depth`.
pub fn run(_args: &BenchDepthArgs) -> anyhow::Result<()> {
    anyhow::bail!("`omnislam bench depth` is not built yet (issue 4)")
}

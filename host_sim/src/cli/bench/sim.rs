//! `omnislam bench sim`: simulator rendering speed (issue 3; not built yet).

use clap::Args;

/// Arguments of `omnislam bench sim`.
#[derive(Debug, Args)]
pub struct BenchSimArgs {}

/// Runs `omnislam bench sim`.
pub fn run(_args: &BenchSimArgs) -> anyhow::Result<()> {
    anyhow::bail!("`omnislam bench sim` is not built yet (issue 3)")
}

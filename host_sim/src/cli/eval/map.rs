//! `omnislam eval map`: mesh completeness and accuracy (issue 5; not built yet).

use clap::Args;

/// Arguments of `omnislam eval map`.
#[derive(Debug, Args)]
pub struct EvalMapArgs {}

/// Runs `omnislam eval map`.
pub fn run(_args: &EvalMapArgs) -> anyhow::Result<()> {
    anyhow::bail!("`omnislam eval map` is not built yet (issue 5)")
}

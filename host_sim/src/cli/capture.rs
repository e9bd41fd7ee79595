//! `omnislam capture`: synchronized four-camera V4L2 capture (issue 6; not built yet).

use clap::Args;

/// Arguments of `omnislam capture`.
#[derive(Debug, Args)]
pub struct CaptureArgs {}

/// Runs `omnislam capture`.
pub fn run(_args: &CaptureArgs) -> anyhow::Result<()> {
    anyhow::bail!("`omnislam capture` is not built yet (issue 6)")
}

//! The `omnislam` command line.

/// Parses the process arguments and runs the chosen command.
pub fn run() -> Result<(), Box<dyn std::error::Error>> {
    Ok(())
}

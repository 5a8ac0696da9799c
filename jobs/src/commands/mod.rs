//! One module per subcommand.

pub mod generate;
pub mod ingest;
pub mod pdm;
pub mod pdm_bench;
pub mod pool;
pub mod prompt;
pub mod realism;
pub mod regions;
pub mod render;

use anyhow::{Context, Result};
use cluster::{Location, Output};

/// Opens an output location named on the command line.
pub fn open_output(text: &str) -> Result<Output> {
    let location = Location::parse(text)?;
    Output::open(&location).with_context(|| format!("opening output location {location}"))
}

/// Prints the first few errors of a stage to stderr, pointing at the table for the rest.
pub fn warn_errors(errors: &[schemas::ErrorRow], shown: usize) {
    for error in errors.iter().take(shown) {
        eprintln!("warning: {error}");
    }
    if errors.len() > shown {
        eprintln!("warning: … and {} more; all are in the `errors` table", errors.len() - shown);
    }
}

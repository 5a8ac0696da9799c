//! One module per subcommand.

pub mod bench;
pub mod cluster_run;
pub mod fit;
pub mod generate;
pub mod ingest;
pub mod inspect;
pub mod pdm;
pub mod pdm_bench;
pub mod pool;
pub mod prompt;
pub mod realism;
pub mod regions;
pub mod render;
pub mod run;
pub mod vocab;

use anyhow::{Context, Result};
use schemas::{Location, Output};

/// Opens an output location named on the command line.
pub fn open_output(text: &str) -> Result<Output> {
    let location = Location::parse(text)?;
    Output::open(&location).with_context(|| format!("opening output location {location}"))
}

/// Lanes grouped by map id, in map id order.
pub fn lanes_by_map(lanes: Vec<schemas::LaneRow>) -> std::collections::BTreeMap<String, Vec<schemas::LaneRow>> {
    let mut by_map = std::collections::BTreeMap::<String, Vec<schemas::LaneRow>>::new();
    for lane in lanes {
        by_map.entry(lane.map_id.clone()).or_default().push(lane);
    }
    by_map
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

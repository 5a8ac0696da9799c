//! One module per subcommand.

pub mod bench;
pub mod cluster_run;
pub mod data;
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

/// Prints the first few errors of a stage to stderr, pointing at the table for the rest.
pub fn warn_errors(errors: &[schemas::ErrorRow], shown: usize) {
    for error in errors.iter().take(shown) {
        eprintln!("warning: {error}");
    }
    if errors.len() > shown {
        eprintln!("warning: … and {} more; all are in the `errors` table", errors.len() - shown);
    }
}

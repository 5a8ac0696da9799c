//! Where a job's output goes and how it gets there safely.
//!
//! * [`Location`] parses an output location: a local path, `file:///abs/path` or
//!   `s3://bucket/prefix` (credentials and endpoint from the usual `AWS_*` environment).
//! * [`Output`] writes table parts through `object_store`. Every part is committed atomically:
//!   the local backend stages the bytes in a temporary file and renames it into place, S3 makes
//!   an object visible only when its single PUT completes. A reader therefore never sees half a
//!   part, and a restarted job can trust every part it lists.
//! * The manifest (`manifest.json`) is written last, so its presence marks a finished run.
//!
//! * [`Topology`] says where a process sits in a run (processes, workers, hostfile) and builds
//!   timely's configuration from it; [`launch`] starts the processes of a local run and
//!   watches them; [`scripts`] writes SLURM and Kubernetes launch files.

pub mod launch;
mod location;
mod output;
pub mod scripts;
mod topology;

pub use location::{Location, LocationError};
pub use output::{Output, OutputError};
pub use topology::{Topology, TopologyError, loopback_addresses};

//! Where a collisiongen output lives and how its tables are read and written.
//!
//! * [`Location`] parses an output location: a local path, `file:///abs/path` or
//!   `s3://bucket/prefix` (credentials and endpoint from the usual `AWS_*` environment).
//! * [`Output`] writes and reads table parts through `object_store`; [`Output::commit_part`]
//!   is the one way a part is written, at the path [`part_path`] names. Every part is put
//!   atomically: the local backend stages the bytes in a temporary file and renames it into
//!   place, S3 makes an object visible only when its single PUT completes. A reader therefore
//!   never sees half a part, and a restarted job can trust every part it lists.
//! * The manifest (`manifest.json`) is written last, so its presence marks a finished run.
//!
//! Every crate that reads outputs (the jobs, `train/`) goes through here.

mod causes;
mod location;
mod output;
mod part;

pub use location::{Location, LocationError};
pub use output::{MANIFEST_FILE, Output, OutputError, PartState};
pub use part::{CommittedPart, IfPresent, part_key, part_path};

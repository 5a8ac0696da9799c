//! How a run is spread over processes, and how they are launched.
//!
//! * [`Topology`] says where a process sits in a run (processes, workers, hostfile) and builds
//!   timely's configuration from it; [`launch`] starts the processes of a local run and
//!   watches them; [`scripts`] writes SLURM and Kubernetes launch files.
//!
//! Output locations and their atomic part writes live in `schemas::store`, the one reader and
//! writer of outputs that both the jobs and `train/` use.

pub mod launch;
pub mod scripts;
mod topology;

pub use topology::{Topology, TopologyError, loopback_addresses};

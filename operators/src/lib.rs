//! Pure, deterministic per-record logic of collisiongen.
//!
//! Nothing here knows about workers, processes or output locations: every function maps
//! records to records, so the dataflow jobs can run them anywhere.
//!
//! * [`ingest`]: adapters from Argoverse 2, CommonRoad and Lanelet2 into the canonical tables.
//! * [`lane_index`]: an R-tree over lane segments answering nearest-lane queries.
//! * [`regions`]: the LCTGen map crops the generator shards over.
//! * [`render`]: PNG and SVG pictures of regions and scenes.
//! * [`geom`]: the plane geometry they share.

pub mod consistency;
pub mod contact;
pub mod decode;
pub mod fit;
pub mod geom;
pub mod ingest;
pub mod interpret;
pub mod lane_index;
pub mod pdm_scene;
pub mod prompts;
pub mod realism;
pub mod regions;
pub mod render;
pub mod retrieval;
pub mod score_totals;
pub mod scr;
pub mod step1;
pub mod vocab;
pub mod z;

//! NAVSIM's PDM simulator and scorer, IDM and PDM-Closed, in Rust: the same numbers as
//! NAVSIM's own code (`docs/spec/pdm.md`; the reference cases of `tests/pdm_cases/` are matched to 1e-9),
//! far faster.
//!
//! * [`state`]: the 11-float state layout, the Pacifica ego and its box.
//! * [`trajectory`]: ego-frame poses to the 41 tracker-input states; [`tracker_input`]: a
//!   vocabulary proposal made ready for the tracker in a scene.
//! * [`simulate`]: the LQR tracker and kinematic bicycle.
//! * [`observation`]: per-step occupancy maps (2 Hz logs interpolated to 10 Hz, or the
//!   constant-velocity forecast of PDM-Closed) and objects as first seen.
//! * [`map`]: drivable-area polygons by layer; [`reach`]: the objects a proposal can reach.
//! * [`scorer`]: NC, DAC, DDC, TTC, EP, comfort and the aggregation, configurable between
//!   NAVSIM v1.1 (default), v1.0 and the paper's formula.
//! * [`comfort`]: scipy's Savitzky–Golay filter and the six comfort checks.
//! * [`extended`]: NAVSIM v2's extended PDM score (EPDMS): traffic-light compliance, lane
//!   keeping, history comfort, two-frame extended comfort, and the inputs they read.
//! * [`idm`] and [`pdm_closed`]: the IDM policy and the PDM-Closed planner.
//! * [`carry`]: a vocabulary scored scene after scene, what the ego alone decided carried to
//!   the next scene with the same ego, map and route.
//! * [`scene`]: a scoring scene independent of any file format; [`case`] reads the reference
//!   case layout into one.
//! * [`vocab`]: planning vocabularies from `.npy`.

pub mod carry;
pub mod case;
pub mod cells;
pub mod check;
pub mod comfort;
pub mod extended;
pub mod geometry;
pub mod idm;
pub mod map;
pub mod observation;
pub mod pdm_closed;
pub mod reach;
pub mod scene;
pub mod scorer;
pub mod simulate;
pub mod state;
pub mod tracker_input;
pub mod trajectory;
pub mod trig;
pub mod vocab;

/// Errors of bad scoring input: each says what is wrong and where.
#[derive(Debug, thiserror::Error)]
pub enum PdmError {
    #[error("{0}")]
    Invalid(String),
    #[error("reading {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}: not a reference case: {source}")]
    Json { path: String, source: serde_json::Error },
    #[error("{path}: {message}")]
    Npy { path: String, message: String },
}

pub fn invalid(message: impl Into<String>) -> PdmError {
    PdmError::Invalid(message.into())
}

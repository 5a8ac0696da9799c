//! SafeFusion: a Hydra-style planner trained on collisiongen's score tensors, the baseline
//! planners, and the paper's evaluation tables (paper §III-B, §IV-D; `docs/spec/hydra.md`).
//!
//! The crate reads a collisiongen output's Parquet tables and nothing else: `datasets` for the
//! members of D_R and D_C and their split, `candidates` / `regular_samples` / `scenes` and the
//! map tables for the scenes, `pdm_scores` for the labels, `vocabulary` for the entries.
//!
//! * [`data`]: examples (tokens, labels, imitation targets), streamed from `pdm_scores`.
//! * [`model`]: the planner (burn; the `flex` CPU backend, `cuda` with the feature).
//! * [`loss`], [`mixing`], [`run`]: training with the paper's mixing strategies, checkpoints.
//! * [`planners`], [`eval`], [`report`]: the planners, NAVSIM-style evaluation, the tables.

pub mod batch;
pub mod config;
pub mod data;
pub mod eval;
pub mod experiment;
pub mod features;
pub mod generator;
pub mod loss;
pub mod mixing;
pub mod model;
pub mod planners;
pub mod report;
pub mod run;
pub mod scenes;

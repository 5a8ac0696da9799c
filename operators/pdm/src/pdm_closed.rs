//! PDM-Closed (spec pdm.md §6).

//! The IDM policy (spec pdm.md §5).

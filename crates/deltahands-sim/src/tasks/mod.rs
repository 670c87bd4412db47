//! Tasks: one module per task, each with its own default config.

pub mod cube;

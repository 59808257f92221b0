//! Benchmarks of the server as a whole (figures, never timed assertions in tests).

pub mod upload;

//! Benchmarks of the server (the sensing core's are in `tools` and the crates' `benches/`).

pub mod table;

//! Benchmarks of the server as a whole (figures, never timed assertions in tests); the sensing
//! core's are in `bioglove-tools` and the crates' `benches/`.

pub mod signin_flood;
pub mod table;
pub mod upload;

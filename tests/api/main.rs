//! REST API tests: real HTTP against the server on a random port, on SQLite and on PostgreSQL
//! (`BIOGLOVE_TEST_PG_URL`), plus a fault test that kills the real binary mid-upload.

#[path = "../common/mod.rs"]
mod common;

mod client;
mod dbs;
mod evaluations;
mod fault;
mod openapi;
mod preferences;
mod quality;
mod raw_logs;
mod sessions;
mod visibility;

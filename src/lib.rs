//! BioGlove: the web server, the serial bridge and what their commands run; the `bioglove`
//! binary (src/main.rs, src/cli.rs) adds the research tools of the `bioglove-tools` crate.
pub mod accounts;
pub mod api;
pub mod bench;
pub mod bridge;
pub mod config;
pub mod db;
pub mod demo;
pub mod domain;
pub mod http_client;
pub mod import;
pub mod password;
pub mod random;
pub mod records;
pub mod web;

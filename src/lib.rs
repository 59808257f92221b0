//! BioGlove: the web server, the serial bridge and the `bioglove` command line; the research
//! tools it runs live in the `bioglove-tools` crate.
pub mod accounts;
pub mod bench;
pub mod bridge;
pub mod cli;
pub mod config;
pub mod db;
pub mod demo;
pub mod http_client;
pub mod password;
pub mod random;
pub mod web;

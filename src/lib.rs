//! BioGlove: the web server and the `bioglove` command line; the research tools it runs live in
//! the `bioglove-tools` crate.
pub mod admin_cli;
pub mod bridge;
pub mod cli;
pub mod db;
pub mod demo;
pub mod web;

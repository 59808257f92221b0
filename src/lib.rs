//! BioGlove: the server, the serial bridge and the command-line tools in one binary.
pub mod admin_cli;
pub mod api;
pub mod bench;
pub mod cli;
pub mod db;
pub mod demo;
pub mod tools;
pub mod web;

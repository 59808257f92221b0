//! BioGlove: the web platform and the command-line tools in one binary.
pub mod accounts;
pub mod bench;
pub mod cli;
pub mod config;
pub mod db;
pub mod demo;
pub mod http_client;
pub mod password;
pub mod random;
pub mod tools;
pub mod web;

//! Web platform tests: real HTTP against the app on a random port, on SQLite and on PostgreSQL
//! (`BIOGLOVE_TEST_PG_URL`, see `scripts/pg-up.sh`), plus a headless-Chromium test.

#[path = "../common/mod.rs"]
mod common;

mod admin_pages;
mod auth;
mod authorization;
mod browser;
mod chrome;
mod cli;
mod csrf;
mod evaluation_figures;
mod evaluation_page;
mod input;
mod security;
mod throttling;
mod user_pages;

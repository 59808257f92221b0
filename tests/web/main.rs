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
mod display;
mod edge;
mod evaluation_bridge;
mod evaluation_dbs;
mod evaluation_figures;
mod evaluation_glove_check;
mod evaluation_mounting;
mod evaluation_outbox_owner;
mod evaluation_page;
mod evaluation_resume_calibration;
mod evaluation_serial;
mod evaluation_sign_in_again;
mod import_thesis;
mod input;
mod patient_history;
mod preferences_page;
mod quality_marks;
mod records_export;
mod reports;
mod research_export;
mod security;
mod throttling;
mod user_pages;

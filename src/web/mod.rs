//! The web platform (SPEC §7): accounts, institutions, evaluations, user and administrator pages,
//! server-rendered with askama and htmx. Errors are rendered by [`error::render_errors`]: pages
//! get HTML, the API (under `/api/`) problem documents.

pub mod assets;
pub mod auth;
pub mod client_ip;
pub mod context;
pub mod error;
pub mod flash;
pub mod forms;
pub mod htmx;
pub mod routes;
pub mod security_headers;
pub mod server;
pub mod startup;
pub mod state;
pub mod views;

pub use startup::Application;

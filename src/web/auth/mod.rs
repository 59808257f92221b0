//! Who is signed in: the session's keys and the layer that loads its user, the CSRF token and its
//! check, the extractors that require a user, the one sign-in check of the page and the API, and
//! throttling. Password hashing and rules are [`crate::password`] (the command line uses them
//! too).

pub mod csrf;
pub mod extractors;
pub mod session;
pub mod sign_in;
pub mod throttle;

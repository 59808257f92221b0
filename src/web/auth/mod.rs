//! Who is signed in: the session's keys and the layer that loads its user, the CSRF token and its
//! check, the extractors that require a user, and sign-in throttling. Password hashing is
//! [`crate::password`] (the command line uses it too).

pub mod csrf;
pub mod extractors;
pub mod session;
pub mod throttle;

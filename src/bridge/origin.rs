//! Which web pages may connect: an exact match of the page's `Origin` (`scheme://host[:port]`)
//! against the origins given with `--allow-origin`.

use axum::http::Uri;

/// An origin that cannot be allowed or matched.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{0}` is not an origin of the form http[s]://host[:port] (no path, query or user)")]
pub struct BadOrigin(pub String);

/// `scheme://host[:port]` in the form browsers send in `Origin`: scheme and host in lower case,
/// the scheme's default port left out. Only `http` and `https` pages are allowed (a browser
/// sends `null` for files and sandboxed frames, which is refused).
pub fn normalize_origin(text: &str) -> Result<String, BadOrigin> {
    let bad = || BadOrigin(text.to_owned());
    let uri: Uri = text.parse().map_err(|_| bad())?;
    let scheme = uri.scheme_str().ok_or_else(bad)?.to_ascii_lowercase();
    let default_port = match scheme.as_str() {
        "http" => 80,
        "https" => 443,
        _ => return Err(bad()),
    };
    let authority = uri.authority().ok_or_else(bad)?;
    let host = authority.host().to_ascii_lowercase();
    // A user part (`user@host`) never appears in an Origin; a path of "/" is tolerated in the
    // configuration because people paste URLs.
    if host.is_empty()
        || authority.as_str().contains('@')
        || !matches!(uri.path(), "" | "/")
        || uri.query().is_some()
        || text.contains(['?', '#'])
    {
        return Err(bad());
    }
    Ok(match authority.port_u16() {
        Some(port) if port != default_port => format!("{scheme}://{host}:{port}"),
        _ => format!("{scheme}://{host}"),
    })
}

/// The origins whose pages may connect.
#[derive(Debug, Clone)]
pub struct AllowedOrigins(Vec<String>);

impl AllowedOrigins {
    /// Parses the `--allow-origin` values (at least one).
    pub fn new<S: AsRef<str>>(origins: &[S]) -> Result<AllowedOrigins, BadOrigin> {
        if origins.is_empty() {
            return Err(BadOrigin(String::new()));
        }
        origins
            .iter()
            .map(|o| normalize_origin(o.as_ref()))
            .collect::<Result<_, _>>()
            .map(AllowedOrigins)
    }

    /// True when a request's `Origin` header value is one of the allowed origins. A request
    /// without one (`None`) is refused: every browser sends it on a WebSocket handshake, so its
    /// absence means a client that is not a browser page.
    pub fn allows(&self, origin: Option<&str>) -> bool {
        origin
            .and_then(|o| normalize_origin(o).ok())
            .is_some_and(|o| self.0.contains(&o))
    }

    /// The allowed origins, normalized.
    pub fn as_slice(&self) -> &[String] {
        &self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn origins_are_normalized_as_browsers_send_them() {
        for (given, normal) in [
            (
                "https://bioglove.example.org",
                "https://bioglove.example.org",
            ),
            (
                "https://BioGlove.Example.org/",
                "https://bioglove.example.org",
            ),
            (
                "HTTPS://bioglove.example.org:443",
                "https://bioglove.example.org",
            ),
            ("http://127.0.0.1:8080", "http://127.0.0.1:8080"),
            ("http://localhost:80", "http://localhost"),
            ("https://host:80", "https://host:80"),
            ("http://[::1]:8080", "http://[::1]:8080"),
        ] {
            assert_eq!(normalize_origin(given).as_deref(), Ok(normal), "{given}");
        }
    }

    #[test]
    fn what_is_not_an_origin_is_refused() {
        for bad in [
            "",
            "null",
            "bioglove.example.org",
            "ftp://host",
            "file:///home/a.html",
            "https://host/evaluations",
            "https://host?x=1",
            "https://host/#top",
            "https://user@host",
            "https://",
        ] {
            assert!(normalize_origin(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn only_the_configured_origins_are_allowed() {
        let allowed =
            AllowedOrigins::new(&["https://bioglove.example.org", "http://127.0.0.1:8080"])
                .unwrap();
        assert!(allowed.allows(Some("https://bioglove.example.org")));
        assert!(allowed.allows(Some("http://127.0.0.1:8080")));
        for foreign in [
            None,
            Some("null"),
            Some("http://bioglove.example.org"),
            Some("https://bioglove.example.org:8443"),
            Some("https://evil.example"),
            Some("https://bioglove.example.org.evil.example"),
            Some("http://127.0.0.1:8081"),
            Some("http://localhost:8080"),
        ] {
            assert!(!allowed.allows(foreign), "{foreign:?}");
        }
        assert!(AllowedOrigins::new::<&str>(&[]).is_err());
        assert!(AllowedOrigins::new(&["https://host/path"]).is_err());
    }
}

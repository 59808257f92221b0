//! The client's address, as sign-in throttling and the audit trail record it.

use super::state::AppState;
use axum::extract::{ConnectInfo, FromRequestParts};
use axum::http::request::Parts;
use std::net::SocketAddr;

/// Extractor: the client's address (from `X-Forwarded-For` only when configured to trust it).
#[derive(Clone, Debug)]
pub struct ClientIp(pub String);

impl FromRequestParts<AppState> for ClientIp {
    type Rejection = std::convert::Infallible;
    async fn from_request_parts(
        parts: &mut Parts,
        state: &AppState,
    ) -> Result<Self, Self::Rejection> {
        Ok(ClientIp(client_ip(parts, state.settings.trust_proxy)))
    }
}

/// The client address of a request. Behind a trusted proxy it is the last `X-Forwarded-For`
/// entry: the one the proxy appended. Earlier entries come from the client and can be anything,
/// so trusting the first would let anyone pick the address that throttling counts.
pub fn client_ip(parts: &Parts, trust_proxy: bool) -> String {
    if trust_proxy
        && let Some(last) = parts
            .headers
            .get_all("x-forwarded-for")
            .iter()
            .next_back()
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.rsplit(',').next())
    {
        let ip = last.trim();
        if let Ok(addr) = ip.parse::<std::net::IpAddr>() {
            return addr.to_string();
        }
    }
    parts
        .extensions
        .get::<ConnectInfo<SocketAddr>>()
        .map(|c| c.0.ip().to_string())
        .unwrap_or_else(|| "unknown".to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::Request;

    fn parts(xff: &[&str]) -> Parts {
        let mut b = Request::builder();
        for v in xff {
            b = b.header("x-forwarded-for", *v);
        }
        let (mut p, ()) = b.body(()).unwrap().into_parts();
        p.extensions
            .insert(ConnectInfo(SocketAddr::from(([10, 0, 0, 7], 4000))));
        p
    }

    #[test]
    fn forwarded_for_is_ignored_unless_trusted() {
        assert_eq!(client_ip(&parts(&["203.0.113.9"]), false), "10.0.0.7");
    }

    #[test]
    fn behind_a_proxy_the_entry_it_appended_counts() {
        // The client sent "1.2.3.4"; the proxy appended the real address.
        let p = parts(&["1.2.3.4, 203.0.113.9"]);
        assert_eq!(client_ip(&p, true), "203.0.113.9");
        let p = parts(&["1.2.3.4", "203.0.113.9"]);
        assert_eq!(client_ip(&p, true), "203.0.113.9");
        assert_eq!(client_ip(&parts(&["not an address"]), true), "10.0.0.7");
        assert_eq!(client_ip(&parts(&[" 2001:DB8::1 "]), true), "2001:db8::1");
    }
}

//! A small HTTP/1 client that uses the pages like a browser: it keeps the session cookie, the
//! signed CSRF cookie of anonymous forms and the latest CSRF token, and posts forms with it. The table benchmark and the web tests drive the
//! server with it.

use anyhow::Context as _;
use axum::http::HeaderMap;
use bytes::Bytes;
use http_body_util::{BodyExt as _, Full};
use hyper_util::client::legacy::Client as HyperClient;
use hyper_util::client::legacy::connect::HttpConnector;
use hyper_util::rt::TokioExecutor;

/// One response, its body read in full.
#[derive(Debug)]
pub struct Response {
    /// Status code.
    pub status: u16,
    /// Headers.
    pub headers: HeaderMap,
    /// The body as text (invalid UTF-8 replaced).
    pub body: String,
    /// The body as sent.
    pub bytes: Bytes,
}

impl Response {
    /// A header as text.
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers.get(name).and_then(|v| v.to_str().ok())
    }

    /// The `Location` header.
    pub fn location(&self) -> Option<&str> {
        self.header("location")
    }

    /// Number of occurrences of `needle` in the body.
    pub fn count(&self, needle: &str) -> usize {
        self.body.matches(needle).count()
    }
}

/// The CSRF token in a page (hidden form field or the htmx header attribute).
pub fn csrf_in(html: &str) -> Option<String> {
    let after = html
        .split("name=\"csrf\" value=\"")
        .nth(1)
        .or_else(|| html.split("\"X-CSRF-Token\": \"").nth(1))?;
    Some(after.split('"').next()?.to_owned())
}

/// A browser-like client of one server.
pub struct Client {
    base: String,
    http: HyperClient<HttpConnector, Full<Bytes>>,
    /// The session cookie (`name=value`), once the server set one.
    pub cookie: Option<String>,
    /// The CSRF cookie of forms shown without a session (`name=value`).
    pub csrf_cookie: Option<String>,
    /// The CSRF token of the latest page that had one.
    pub csrf: Option<String>,
}

impl Client {
    /// A client without cookies for the server at `base` (`http://127.0.0.1:PORT`).
    pub fn new(base: &str) -> Client {
        Client {
            base: base.to_owned(),
            http: HyperClient::builder(TokioExecutor::new()).build_http(),
            cookie: None,
            csrf_cookie: None,
            csrf: None,
        }
    }

    /// Sends a request with the cookie, `headers` and an optional `(body, content type)`.
    pub async fn request(
        &mut self,
        method: &str,
        path: &str,
        headers: &[(&str, &str)],
        body: Option<(String, &str)>,
    ) -> anyhow::Result<Response> {
        let mut b = axum::http::Request::builder()
            .method(method)
            .uri(format!("{}{path}", self.base));
        let cookies: Vec<&str> = [&self.cookie, &self.csrf_cookie]
            .into_iter()
            .filter_map(|c| c.as_deref())
            .collect();
        if !cookies.is_empty() {
            b = b.header("cookie", cookies.join("; "));
        }
        for (k, v) in headers {
            b = b.header(*k, *v);
        }
        let req = match body {
            Some((data, ctype)) => b
                .header("content-type", ctype)
                .body(Full::new(Bytes::from(data)))?,
            None => b.body(Full::new(Bytes::new()))?,
        };
        let resp = self
            .http
            .request(req)
            .await
            .with_context(|| format!("{method} {path}"))?;
        let status = resp.status().as_u16();
        let headers = resp.headers().clone();
        for sc in headers.get_all("set-cookie") {
            let sc = sc.to_str().unwrap_or_default();
            let pair = sc.split(';').next().unwrap_or_default();
            let jar = if pair.starts_with(crate::web::auth::csrf::CSRF_COOKIE) {
                &mut self.csrf_cookie
            } else {
                &mut self.cookie
            };
            // An expired or emptied cookie is the server ending the session.
            if sc.contains("Max-Age=0") || pair.ends_with('=') {
                *jar = None;
            } else {
                *jar = Some(pair.to_owned());
            }
        }
        let bytes = resp.into_body().collect().await?.to_bytes();
        let body = String::from_utf8_lossy(&bytes).into_owned();
        if let Some(t) = csrf_in(&body) {
            self.csrf = Some(t);
        }
        Ok(Response {
            status,
            headers,
            body,
            bytes,
        })
    }

    /// `GET path`.
    pub async fn get(&mut self, path: &str) -> anyhow::Result<Response> {
        self.request("GET", path, &[], None).await
    }

    /// `GET path` as htmx sends it.
    pub async fn get_htmx(&mut self, path: &str) -> anyhow::Result<Response> {
        self.request("GET", path, &[("hx-request", "true")], None)
            .await
    }

    /// Makes sure the client has a session with a CSRF token (as a browser that opened a page).
    pub async fn ensure_csrf(&mut self) -> anyhow::Result<String> {
        if self.csrf.is_none() {
            self.get("/sign-in").await?;
        }
        self.csrf
            .clone()
            .context("no CSRF token on the sign-in page")
    }

    /// Posts a form with the session's CSRF token added.
    pub async fn post(&mut self, path: &str, fields: &[(&str, &str)]) -> anyhow::Result<Response> {
        let token = self.ensure_csrf().await?;
        let mut all: Vec<(&str, &str)> = vec![("csrf", &token)];
        all.extend_from_slice(fields);
        self.post_raw(path, &all).await
    }

    /// Posts a form exactly as given (no CSRF token added).
    pub async fn post_raw(
        &mut self,
        path: &str,
        fields: &[(&str, &str)],
    ) -> anyhow::Result<Response> {
        let body = form_urlencoded::Serializer::new(String::new())
            .extend_pairs(fields)
            .finish();
        self.request(
            "POST",
            path,
            &[],
            Some((body, "application/x-www-form-urlencoded")),
        )
        .await
    }

    /// Posts like htmx does: token in the header, form fields in the body.
    pub async fn post_htmx(
        &mut self,
        path: &str,
        fields: &[(&str, &str)],
    ) -> anyhow::Result<Response> {
        let token = self.ensure_csrf().await?;
        let body = form_urlencoded::Serializer::new(String::new())
            .extend_pairs(fields)
            .finish();
        self.request(
            "POST",
            path,
            &[("hx-request", "true"), ("x-csrf-token", &token)],
            Some((body, "application/x-www-form-urlencoded")),
        )
        .await
    }

    /// Signs in and, like a browser, opens the page it leads to (the CSRF token rotates at
    /// sign-in); returns the answer to the sign-in form.
    pub async fn sign_in(&mut self, username: &str, password: &str) -> anyhow::Result<Response> {
        self.get("/sign-in").await?;
        let r = self
            .post(
                "/sign-in",
                &[("username", username), ("password", password)],
            )
            .await?;
        let mut next = r.location().map(str::to_owned);
        for _ in 0..3 {
            let Some(to) = next.take() else { break };
            let page = self.get(&to).await?;
            next = page.location().map(str::to_owned);
        }
        Ok(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_csrf_token_is_found_in_forms_and_htmx_headers() {
        let form = r#"<input type="hidden" name="csrf" value="ab12"><p>"#;
        assert_eq!(csrf_in(form).as_deref(), Some("ab12"));
        let body = r#"<body hx-headers='{"X-CSRF-Token": "cd34"}'>"#;
        assert_eq!(csrf_in(body).as_deref(), Some("cd34"));
        assert_eq!(csrf_in("<p>no token</p>"), None);
    }
}

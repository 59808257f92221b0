//! A small JSON/bytes client for the API, and fixtures.
#![allow(dead_code)]

use bioglove::bench::upload::LogLength;
use bytes::Bytes;
use http_body_util::{BodyExt, Full};
use hyper_util::client::legacy::Client as HyperClient;
use hyper_util::client::legacy::connect::HttpConnector;
use hyper_util::rt::TokioExecutor;
use serde_json::{Value, json};
use std::io::Write as _;

/// One answer.
#[derive(Debug, Clone)]
pub struct ApiResp {
    pub status: u16,
    pub headers: hyper::HeaderMap,
    pub bytes: Bytes,
}

impl ApiResp {
    pub fn json(&self) -> Value {
        serde_json::from_slice(&self.bytes).unwrap_or_else(|e| {
            panic!(
                "not JSON ({e}): {} {}",
                self.status,
                String::from_utf8_lossy(&self.bytes)
            )
        })
    }

    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers.get(name).and_then(|v| v.to_str().ok())
    }

    /// Asserts a problem document of `slug` with `status`; returns it.
    #[track_caller]
    pub fn problem(&self, status: u16, slug: &str) -> Value {
        assert_eq!(
            self.status,
            status,
            "{}",
            String::from_utf8_lossy(&self.bytes)
        );
        assert_eq!(
            self.header("content-type"),
            Some("application/problem+json"),
            "{}",
            String::from_utf8_lossy(&self.bytes)
        );
        let p = self.json();
        assert_eq!(p["type"], format!("urn:bioglove:problem:{slug}"), "{p}");
        assert_eq!(p["status"], status);
        assert!(
            p["detail"].as_str().is_some_and(|d| d.len() > 10),
            "a clear detail: {p}"
        );
        p
    }
}

/// A client with an optional bearer token.
#[derive(Clone)]
pub struct Api {
    base: String,
    http: HyperClient<HttpConnector, Full<Bytes>>,
    pub token: Option<String>,
}

impl Api {
    pub fn new(base: &str) -> Api {
        Api {
            base: base.to_owned(),
            http: HyperClient::builder(TokioExecutor::new()).build_http(),
            token: None,
        }
    }

    pub async fn send(
        &self,
        method: &str,
        path: &str,
        headers: &[(&str, &str)],
        body: Vec<u8>,
    ) -> ApiResp {
        let mut b = hyper::Request::builder()
            .method(method)
            .uri(format!("{}{path}", self.base));
        if let Some(t) = &self.token {
            b = b.header("authorization", format!("Bearer {t}"));
        }
        for (k, v) in headers {
            b = b.header(*k, *v);
        }
        let resp = self
            .http
            .request(b.body(Full::new(Bytes::from(body))).unwrap())
            .await
            .expect("HTTP request");
        let status = resp.status().as_u16();
        let headers = resp.headers().clone();
        let bytes = resp.into_body().collect().await.expect("body").to_bytes();
        ApiResp {
            status,
            headers,
            bytes,
        }
    }

    /// True when the server answers `path` with 200 (false when it is not up).
    pub async fn is_up(&self, path: &str) -> bool {
        let req = hyper::Request::get(format!("{}{path}", self.base))
            .body(Full::new(Bytes::new()))
            .unwrap();
        matches!(self.http.request(req).await, Ok(r) if r.status() == 200)
    }

    pub async fn get(&self, path: &str) -> ApiResp {
        self.send("GET", path, &[], Vec::new()).await
    }

    pub async fn json(&self, method: &str, path: &str, body: &Value) -> ApiResp {
        self.send(
            method,
            path,
            &[("content-type", "application/json")],
            serde_json::to_vec(body).unwrap(),
        )
        .await
    }

    /// Signs in; keeps and returns the token.
    pub async fn sign_in(&mut self, username: &str, password: &str) -> String {
        let r = self
            .json(
                "POST",
                "/api/v1/sessions",
                &json!({"username": username, "password": password}),
            )
            .await;
        assert_eq!(r.status, 201, "{}", String::from_utf8_lossy(&r.bytes));
        let t = r.json()["token"].as_str().unwrap().to_owned();
        self.token = Some(t.clone());
        t
    }

    pub async fn put_log(&self, uuid: &str, body: Vec<u8>, headers: &[(&str, &str)]) -> ApiResp {
        let mut h = vec![("content-type", "text/plain")];
        h.extend_from_slice(headers);
        self.send(
            "PUT",
            &format!("/api/v1/evaluations/{uuid}/raw-log"),
            &h,
            body,
        )
        .await
    }
}

/// A signed-in client for a fixture account.
pub async fn signed_in(base: &str, username: &str) -> Api {
    let mut a = Api::new(base);
    a.sign_in(username, crate::common::PW).await;
    a
}

/// A valid upload with a fresh uuid.
pub fn upload(patient: &str) -> Value {
    json!({
        "uuid": uuid::Uuid::new_v4().to_string(),
        "patient_id": patient,
        "date_time": "2026-12-16T10:20:30+01:00",
        "max_flexion": 61.5, "max_extension": 55.0, "max_pronation": 80.0,
        "max_supination": 82.25, "max_radial_deviation": 18.0, "max_ulnar_deviation": 29.0,
        "max_rigidity_improvement": 0.0,
        "limb": "left", "sensor_position": "palm", "methodology": "active",
        "notes": "first visit\nsecond line",
        "algorithm": "madgwick:0.106/anatomical", "client_version": "bioglove-test/1.0"
    })
}

/// A project raw log of `records` frames (the upload benchmark's generator).
pub fn raw_log(records: usize, seed: u64) -> Vec<u8> {
    bioglove::bench::upload::synthetic_raw_log("P-1", seed, LogLength::Records(records))
}

/// The thesis app's lines.
pub fn thesis_log(lines: usize) -> Vec<u8> {
    let mut s = String::new();
    for i in 0..lines {
        s.push_str(&format!(
            "{}0.0100;-0.0200;0.9800;1.50;0.00;-2.25;210.50;-35.00;410.25#{}.1000;-3.4000;95.0000#\n",
            if i % 2 == 0 { '*' } else { '+' },
            i % 90
        ));
    }
    s.into_bytes()
}

pub fn gzip(b: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(b).unwrap();
    e.finish().unwrap()
}

pub fn gunzip(b: &[u8]) -> Vec<u8> {
    use std::io::Read as _;
    let mut out = Vec::new();
    flate2::read::MultiGzDecoder::new(b)
        .read_to_end(&mut out)
        .unwrap();
    out
}

pub fn sha256_hex(b: &[u8]) -> String {
    bioglove::db::evaluations::sha256_hex(b)
}

pub fn content_digest(b: &[u8]) -> String {
    use base64::Engine as _;
    use sha2::Digest as _;
    format!(
        "sha-256=:{}:",
        base64::engine::general_purpose::STANDARD.encode(sha2::Sha256::digest(b))
    )
}

/// Rows of a table (the test's own view of the database).
pub async fn count(app: &crate::common::TestApp, sql: &str) -> i64 {
    let (n,): (i64,) = sqlx::query_as(sqlx::AssertSqlSafe(sql.to_owned()))
        .fetch_one(app.db.pool())
        .await
        .unwrap();
    n
}

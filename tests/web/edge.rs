//! The server's edge: slow and idle clients are closed within their timeouts without holding up
//! the others, the connection limit, and the security headers on the HTTP layer's own answers.
//! (No storage involved: SQLite only.)

use crate::common::*;
use std::time::Duration;
use tokio::io::{AsyncReadExt as _, AsyncWriteExt as _};
use tokio::net::TcpStream;

async fn connect(app: &TestApp) -> TcpStream {
    let addr = app.base.trim_start_matches("http://");
    TcpStream::connect(addr).await.expect("connect")
}

/// Reads until the server closes the connection (or `limit` passes: then `None`); what it sent.
async fn read_until_closed(s: &mut TcpStream, limit: Duration) -> Option<Vec<u8>> {
    let mut got = Vec::new();
    let mut buf = [0u8; 4096];
    tokio::time::timeout(limit, async {
        loop {
            match s.read(&mut buf).await {
                Ok(0) | Err(_) => return,
                Ok(n) => got.extend_from_slice(&buf[..n]),
            }
        }
    })
    .await
    .ok()
    .map(|()| got)
}

async fn spawn_with_edge(adjust: impl FnOnce(&mut bioglove::config::Settings)) -> TestApp {
    TestApp::spawn_with(Engine::Sqlite, adjust).await.unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_trickling_headers_is_closed_after_the_header_timeout() {
    let app = spawn_with_edge(|s| {
        s.header_read_timeout = Duration::from_secs(1);
        s.idle_timeout = Duration::from_secs(30);
    })
    .await;
    let mut slow = connect(&app).await;
    slow.write_all(b"GET /sign-in HTTP/1.1\r\nhost: x\r\n")
        .await
        .unwrap();
    // One header line every 300 ms, as the outside test's client did every 5 s.
    let trickle = tokio::spawn(async move {
        for i in 0..100 {
            if slow
                .write_all(format!("x-slow-{i}: 1\r\n").as_bytes())
                .await
                .is_err()
            {
                break;
            }
            tokio::time::sleep(Duration::from_millis(300)).await;
        }
        slow
    });
    // Meanwhile another client is served normally.
    assert_eq!(app.client().get("/sign-in").await.status, 200);
    let mut slow = trickle.await.unwrap();
    let answer = read_until_closed(&mut slow, Duration::from_secs(5))
        .await
        .expect("the slow client is closed well before its 30 s of trickling end");
    assert!(!String::from_utf8_lossy(&answer).contains("200 OK"));
    app.finish().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn idle_and_stalled_connections_are_closed_and_others_still_served() {
    let app = spawn_with_edge(|s| {
        s.header_read_timeout = Duration::from_secs(30);
        s.idle_timeout = Duration::from_secs(1);
        s.max_connections = 4;
    })
    .await;
    // Silent connections and one that stops sending its body, filling all but one slot.
    let mut silent = [connect(&app).await, connect(&app).await];
    let mut stalled = connect(&app).await;
    stalled
        .write_all(b"POST /sign-in HTTP/1.1\r\nhost: x\r\ncontent-type: application/x-www-form-urlencoded\r\ncontent-length: 100\r\n\r\nusername=a")
        .await
        .unwrap();
    // The last slot serves a normal client.
    assert_eq!(app.client().get("/sign-in").await.status, 200);
    for s in silent.iter_mut().chain(std::iter::once(&mut stalled)) {
        read_until_closed(s, Duration::from_secs(10))
            .await
            .expect("closed after the idle timeout");
    }
    // With the slots free again, more clients than the limit are all served (in turn).
    let tasks: Vec<_> = (0..8)
        .map(|_| {
            let base = app.base.clone();
            tokio::spawn(async move { TestClient::new(&base).get("/sign-in").await.status })
        })
        .collect();
    for t in tasks {
        assert_eq!(t.await.unwrap(), 200);
    }
    app.finish().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_request_that_takes_too_long_is_answered_408() {
    let app = spawn_with_edge(|s| {
        s.request_timeout = Duration::from_secs(1);
        s.idle_timeout = Duration::from_secs(30);
    })
    .await;
    let mut slow = connect(&app).await;
    slow.write_all(b"POST /api/v1/sessions HTTP/1.1\r\nhost: x\r\ncontent-type: application/json\r\ncontent-length: 1000\r\n\r\n")
        .await
        .unwrap();
    // A body byte every 200 ms: never idle, but far slower than the request timeout allows.
    let (mut rd, mut wr) = slow.into_split();
    let trickle = tokio::spawn(async move {
        for _ in 0..100 {
            if wr.write_all(b"a").await.is_err() {
                break;
            }
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
    });
    let mut got = Vec::new();
    let mut buf = [0u8; 4096];
    let read = tokio::time::timeout(Duration::from_secs(10), async {
        while !String::from_utf8_lossy(&got).contains("\r\n\r\n") {
            match rd.read(&mut buf).await {
                Ok(0) | Err(_) => break,
                Ok(n) => got.extend_from_slice(&buf[..n]),
            }
        }
    })
    .await;
    trickle.abort();
    assert!(read.is_ok(), "no answer within 10 s");
    let text = String::from_utf8_lossy(&got);
    assert!(text.starts_with("HTTP/1.1 408"), "{text}");
    assert!(
        text.to_ascii_lowercase()
            .contains("x-content-type-options: nosniff")
    );
    app.finish().await;
}

/// Sends `request` on a new connection and returns the answer's head.
async fn raw_head(app: &TestApp, request: &[u8]) -> String {
    let mut s = connect(app).await;
    // The server may answer (and close) before the whole request is sent.
    let _ = s.write_all(request).await;
    let got = read_until_closed(&mut s, Duration::from_secs(10))
        .await
        .expect("answered and closed");
    let text = String::from_utf8_lossy(&got).into_owned();
    text.split("\r\n\r\n").next().unwrap_or_default().to_owned()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_http_layers_own_414_and_431_carry_the_security_headers() {
    let app = spawn_with_edge(|_| {}).await;
    let long_uri = format!("GET /{} HTTP/1.1\r\nhost: x\r\n\r\n", "a".repeat(70_000));
    let huge_header = format!(
        "GET /sign-in HTTP/1.1\r\nhost: x\r\nx-big: {}\r\n\r\n",
        "b".repeat(500_000)
    );
    for (request, status) in [(long_uri, "414"), (huge_header, "431")] {
        let head = raw_head(&app, request.as_bytes()).await;
        assert!(head.starts_with(&format!("HTTP/1.1 {status} ")), "{head}");
        let lower = head.to_ascii_lowercase();
        for h in [
            "content-security-policy: default-src 'self'",
            "x-content-type-options: nosniff",
            "x-frame-options: deny",
            "referrer-policy: same-origin",
            "cache-control: no-store",
        ] {
            assert!(lower.contains(h), "{status} lacks {h}: {head}");
        }
    }
    // The connection after them is served as usual.
    assert_eq!(app.client().get("/sign-in").await.status, 200);
    app.finish().await;
}

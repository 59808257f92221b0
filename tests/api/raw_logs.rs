//! Raw-log uploads: both formats, gzip and digests, idempotency, refusals that change nothing,
//! downloads as stored.

use crate::client::*;
use crate::common::*;
use crate::on_both_engines;

/// Uploads an evaluation for `api`; returns its uuid.
async fn new_evaluation(api: &Api, patient: &str) -> String {
    let up = upload(patient);
    let r = api.json("POST", "/api/v1/evaluations", &up).await;
    assert_eq!(r.status, 201);
    up["uuid"].as_str().unwrap().to_owned()
}

async fn stored_logs(app: &TestApp) -> (i64, i64) {
    (
        count(app, "SELECT COUNT(*) FROM raw_logs").await,
        count(app, "SELECT COUNT(*) FROM raw_log_chunks").await,
    )
}

async fn logs_round_trip_in_both_formats(app: &TestApp) {
    let _f = Fixture::seed(&app.db).await;
    let api = signed_in(&app.base, "a1").await;
    // A project log of about 3 MB, sent gzip with its digest: several chunks of 1 MiB stored.
    let uuid = new_evaluation(&api, "P-LOG").await;
    let (fixture_logs, fixture_chunks) = stored_logs(app).await;
    let log = raw_log(40_000, 1);
    assert!(log.len() > 3_000_000, "{}", log.len());
    let gz = gzip(&log);
    let digest = content_digest(&gz);
    let r = api
        .put_log(
            &uuid,
            gz.clone(),
            &[("content-encoding", "gzip"), ("content-digest", &digest)],
        )
        .await;
    assert_eq!(r.status, 201, "{}", String::from_utf8_lossy(&r.bytes));
    let info = r.json();
    assert_eq!(info["bytes"], log.len());
    assert_eq!(info["sha256"], sha256_hex(&log));
    assert_eq!(info["file_name"], "P-LOG 16122026 092030");
    let eval = api.get(&format!("/api/v1/evaluations/{uuid}")).await.json();
    assert_eq!(eval["raw_log"], info);
    // As stored: the gzip stream as sent, in order, in chunks.
    let chunks = count(app, "SELECT COUNT(*) FROM raw_log_chunks").await - fixture_chunks;
    assert!(chunks >= 2, "{chunks} chunks");
    let plain = api
        .get(&format!("/api/v1/evaluations/{uuid}/raw-log"))
        .await;
    assert_eq!(plain.status, 200);
    assert_eq!(plain.header("content-encoding"), None);
    assert_eq!(plain.bytes.as_ref(), &log[..], "identical bytes back");
    assert_eq!(
        plain.header("content-digest"),
        Some(content_digest(&log).as_str())
    );
    let zipped = api
        .send(
            "GET",
            &format!("/api/v1/evaluations/{uuid}/raw-log"),
            &[("accept-encoding", "gzip")],
            vec![],
        )
        .await;
    assert_eq!(zipped.header("content-encoding"), Some("gzip"));
    assert_eq!(zipped.bytes.as_ref(), &gz[..], "the stream as sent");
    assert_eq!(zipped.header("content-digest"), Some(digest.as_str()));
    assert_eq!(gunzip(&zipped.bytes), log);

    // Sending it again, in either coding, is idempotent.
    assert_eq!(
        api.put_log(&uuid, gz.clone(), &[("content-encoding", "gzip")])
            .await
            .status,
        200
    );
    assert_eq!(api.put_log(&uuid, log.clone(), &[]).await.status, 200);
    assert_eq!(
        stored_logs(app).await,
        (fixture_logs + 1, fixture_chunks + chunks)
    );
    // Audited once, with what was stored.
    assert_eq!(
        count(
            app,
            &format!(
                "SELECT COUNT(*) FROM audit_log WHERE action = 'raw_log_uploaded' \
                 AND detail LIKE '%sha256 {}%'",
                sha256_hex(&log)
            )
        )
        .await,
        1
    );
    // A different log for the same evaluation: 409, the first one is kept.
    api.put_log(&uuid, raw_log(100, 2), &[])
        .await
        .problem(409, "conflict");
    assert_eq!(
        api.get(&format!("/api/v1/evaluations/{uuid}/raw-log"))
            .await
            .bytes
            .as_ref(),
        &log[..]
    );

    // The thesis app's lines, sent as is: stored compressed, returned identical.
    let uuid2 = new_evaluation(&api, "P-THESIS").await;
    let thesis = thesis_log(500);
    let r = api
        .put_log(
            &uuid2,
            thesis.clone(),
            &[("content-digest", &content_digest(&thesis))],
        )
        .await;
    assert_eq!(r.status, 201, "{}", String::from_utf8_lossy(&r.bytes));
    assert_eq!(
        api.get(&format!("/api/v1/evaluations/{uuid2}/raw-log"))
            .await
            .bytes
            .as_ref(),
        &thesis[..]
    );
    let (stored,): (i64,) = sqlx::query_as(
        "SELECT r.stored_bytes FROM raw_logs r JOIN evaluations e ON e.id = r.evaluation_id WHERE e.client_uuid = $1",
    )
    .bind(&uuid2)
    .fetch_one(app.db.pool())
    .await
    .unwrap();
    assert!(
        (stored as usize) < thesis.len() / 4,
        "compressed: {stored} of {}",
        thesis.len()
    );

    // The page's download serves API logs too.
    let mut web = TestClient::new(&app.base);
    web.sign_in("a2", PW).await;
    let page = web.get("/evaluations?patient=P-THESIS").await;
    let id: String = page
        .body
        .split("<tr id=\"evaluation-")
        .nth(1)
        .unwrap()
        .chars()
        .take_while(|c| c.is_ascii_digit())
        .collect();
    let d = web.get(&format!("/evaluations/{id}/raw-log")).await;
    assert_eq!(d.status, 200);
    assert_eq!(d.bytes.as_ref(), &thesis[..]);
}
on_both_engines!(
    logs_round_trip_in_both_formats_both,
    logs_round_trip_in_both_formats
);

async fn bad_uploads_change_nothing(app: &TestApp) {
    let _f = Fixture::seed(&app.db).await;
    let api = signed_in(&app.base, "a1").await;
    let uuid = new_evaluation(&api, "P-BAD").await;
    let log = raw_log(2_000, 3);
    let gz = gzip(&log);
    let before = stored_logs(app).await;
    let bad_digest = content_digest(b"something else");
    let mut corrupt = gz.clone();
    let mid = corrupt.len() / 2;
    corrupt[mid] ^= 0x55;
    let mut wrong_line = log.clone();
    let at = wrong_line.len() - 30;
    wrong_line[at] = b'x';
    // (what, body, headers, status, problem type)
    type Case<'a> = (&'a str, Vec<u8>, Vec<(&'a str, &'a str)>, u16, &'a str);
    let cases: Vec<Case> = vec![
        (
            "truncated gzip",
            gz[..gz.len() / 2].to_vec(),
            vec![("content-encoding", "gzip")],
            400,
            "bad-request",
        ),
        (
            "gzip without its trailer",
            gz[..gz.len() - 8].to_vec(),
            vec![("content-encoding", "gzip")],
            400,
            "bad-request",
        ),
        (
            "corrupt gzip",
            corrupt,
            vec![("content-encoding", "gzip")],
            400,
            "bad-request",
        ),
        (
            "not gzip at all",
            log.clone(),
            vec![("content-encoding", "gzip")],
            400,
            "bad-request",
        ),
        (
            "digest mismatch",
            log.clone(),
            vec![("content-digest", &bad_digest)],
            400,
            "digest-mismatch",
        ),
        (
            "malformed digest",
            log.clone(),
            vec![("content-digest", "sha-256=abc")],
            400,
            "bad-request",
        ),
        (
            "unsupported coding",
            log.clone(),
            vec![("content-encoding", "br")],
            415,
            "unsupported-media-type",
        ),
        (
            "JSON",
            b"{\"frames\":[]}\n".to_vec(),
            vec![],
            415,
            "unsupported-media-type",
        ),
        (
            "a damaged line",
            wrong_line,
            vec![],
            415,
            "unsupported-media-type",
        ),
        (
            "cut mid-line",
            log[..log.len() - 10].to_vec(),
            vec![],
            415,
            "unsupported-media-type",
        ),
        ("empty", Vec::new(), vec![], 415, "unsupported-media-type"),
        (
            "too large",
            raw_log(20_000, 4),
            vec![],
            413,
            "payload-too-large",
        ),
        (
            "too large once decompressed",
            gzip(&raw_log(20_000, 4)),
            vec![("content-encoding", "gzip")],
            413,
            "payload-too-large",
        ),
    ];
    for (what, body, headers, status, slug) in cases {
        let r = api.put_log(&uuid, body, &headers).await;
        assert_eq!(
            r.status,
            status,
            "{what}: {}",
            String::from_utf8_lossy(&r.bytes)
        );
        r.problem(status, slug);
        assert_eq!(stored_logs(app).await, before, "{what}: nothing stored");
    }
    // The evaluation is untouched and takes the right log afterwards.
    let r = api
        .put_log(
            &uuid,
            gz.clone(),
            &[
                ("content-encoding", "gzip"),
                ("content-digest", &content_digest(&gz)),
            ],
        )
        .await;
    assert_eq!(r.status, 201);
    // A refused upload after that changes nothing either.
    api.put_log(&uuid, gz[..100].to_vec(), &[("content-encoding", "gzip")])
        .await
        .problem(400, "bad-request");
    assert_eq!(
        api.get(&format!("/api/v1/evaluations/{uuid}/raw-log"))
            .await
            .bytes
            .as_ref(),
        &log[..]
    );

    // Only the uploader sends the log; other institutions do not see the evaluation.
    let a2 = signed_in(&app.base, "a2").await;
    a2.put_log(&uuid, log.clone(), &[])
        .await
        .problem(403, "forbidden");
    let b1 = signed_in(&app.base, "b1").await;
    b1.put_log(&uuid, log.clone(), &[])
        .await
        .problem(404, "not-found");
    api.put_log(&uuid::Uuid::new_v4().to_string(), log, &[])
        .await
        .problem(404, "not-found");
}
// A limit of 1 MB keeps the oversized uploads small.
on_both_engines!(
    bad_uploads_change_nothing_both,
    bad_uploads_change_nothing,
    |s| s.max_raw_log_bytes = 1_000_000
);

async fn concurrent_log_uploads_store_one(app: &TestApp) {
    let _f = Fixture::seed(&app.db).await;
    let api = signed_in(&app.base, "a1").await;
    let uuid = new_evaluation(&api, "P-RACE").await;
    let log = raw_log(3_000, 5);
    let gz = gzip(&log);
    let tasks: Vec<_> = (0..10)
        .map(|i| {
            let api = api.clone();
            let (uuid, body) = (
                uuid.clone(),
                if i % 2 == 0 { gz.clone() } else { log.clone() },
            );
            tokio::spawn(async move {
                let coding: &[(&str, &str)] = if i % 2 == 0 {
                    &[("content-encoding", "gzip")]
                } else {
                    &[]
                };
                api.put_log(&uuid, body, coding).await.status
            })
        })
        .collect();
    let mut statuses = Vec::new();
    for t in tasks {
        statuses.push(t.await.unwrap());
    }
    assert_eq!(
        statuses.iter().filter(|&&s| s == 201).count(),
        1,
        "{statuses:?}"
    );
    assert!(
        statuses.iter().all(|&s| s == 201 || s == 200),
        "{statuses:?}"
    );
    assert_eq!(count(app, "SELECT COUNT(*) FROM raw_logs r JOIN evaluations e ON e.id = r.evaluation_id WHERE e.patient_id = 'P-RACE'").await, 1);
    assert_eq!(
        api.get(&format!("/api/v1/evaluations/{uuid}/raw-log"))
            .await
            .bytes
            .as_ref(),
        &log[..]
    );
}
on_both_engines!(
    concurrent_log_uploads_store_one_both,
    concurrent_log_uploads_store_one
);

/// Sends a raw-log `PUT` over a plain TCP connection in 64 KiB pieces `pause` apart, then reads
/// the answer up to the end of its (small) JSON body; returns it as text.
async fn slow_put(app: &TestApp, api: &Api, uuid: &str, body: &[u8], pause_ms: u64) -> String {
    use tokio::io::{AsyncReadExt as _, AsyncWriteExt as _};
    let addr = app.base.trim_start_matches("http://");
    let mut tcp = tokio::net::TcpStream::connect(addr).await.unwrap();
    let head = format!(
        "PUT /api/v1/evaluations/{uuid}/raw-log HTTP/1.1\r\nHost: {addr}\r\n\
         Authorization: Bearer {}\r\nContent-Length: {}\r\n\r\n",
        api.token.as_deref().unwrap(),
        body.len()
    );
    tcp.write_all(head.as_bytes()).await.unwrap();
    for (i, chunk) in body.chunks(64 * 1024).enumerate() {
        tcp.write_all(chunk)
            .await
            .unwrap_or_else(|e| panic!("chunk {i} of the body: {e}"));
        tokio::time::sleep(std::time::Duration::from_millis(pause_ms)).await;
    }
    let mut answer = Vec::new();
    let mut buf = [0u8; 4096];
    while !String::from_utf8_lossy(&answer).ends_with('}') {
        let n = tcp
            .read(&mut buf)
            .await
            .unwrap_or_else(|e| panic!("reading the answer: {e}"));
        assert!(
            n > 0,
            "closed before the answer: {}",
            String::from_utf8_lossy(&answer)
        );
        answer.extend_from_slice(&buf[..n]);
    }
    String::from_utf8_lossy(&answer).into_owned()
}

/// A refusal known after the first line still reaches a client that is slow to send the rest:
/// the server reads the body on instead of closing the connection under it (which a client
/// still sending sees as a reset, not as the answer).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_refusal_reaches_a_client_still_sending() {
    let app = TestApp::spawn(Engine::Sqlite).await.unwrap();
    let _f = Fixture::seed(&app.db).await;
    let api = signed_in(&app.base, "a1").await;
    let uuid = new_evaluation(&api, "P-SLOW").await;
    let before = stored_logs(&app).await;

    let mut body = b"this is not a raw log\n".to_vec();
    body.resize(2_000_000, b'x');
    let answer = slow_put(&app, &api, &uuid, &body, 5).await;
    assert!(answer.starts_with("HTTP/1.1 415"), "{answer}");
    assert!(answer.contains("unsupported-media-type"), "{answer}");
    assert_eq!(stored_logs(&app).await, before, "nothing stored");
    app.finish().await;
}

/// A raw-log upload slower than the request timeout is not cut off (a long recording over a slow
/// link would otherwise never arrive); other requests keep the timeout (tests/web/edge.rs).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_slow_raw_log_upload_outlasts_the_request_timeout() {
    let app = TestApp::spawn_with(Engine::Sqlite, |s| {
        s.request_timeout = std::time::Duration::from_secs(1);
    })
    .await
    .unwrap();
    let _f = Fixture::seed(&app.db).await;
    let api = signed_in(&app.base, "a1").await;
    let uuid = new_evaluation(&api, "P-SLOWLINK").await;
    let log = raw_log(8_000, 3);
    let pieces = log.len().div_ceil(64 * 1024) as u64;
    let pause_ms = 2_500 / pieces; // about 2.5 s in all
    let answer = slow_put(&app, &api, &uuid, &log, pause_ms).await;
    assert!(answer.starts_with("HTTP/1.1 201"), "{answer}");
    assert_eq!(
        api.get(&format!("/api/v1/evaluations/{uuid}/raw-log"))
            .await
            .bytes
            .as_ref(),
        &log[..]
    );
    app.finish().await;
}

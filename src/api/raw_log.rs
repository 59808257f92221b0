//! `PUT` and `GET /api/v1/evaluations/{uuid}/raw-log`.

use super::auth::ApiUser;
use super::error::{ApiError, ApiResult};
use super::evaluations::visible;
use super::upload_stream::{self, Expect, ReceiveError};
use crate::db::Db;
use crate::db::audit::{self, Action};
use crate::db::raw_logs::{self, Encoding, NewLog, Stored, StoredLog};
use crate::web::client_ip::ClientIp;
use crate::web::routes::respond::actor;
use crate::web::state::AppState;
use axum::Json;
use axum::body::Body;
use axum::extract::{Path, Request, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use bioglove_wire::{Problem, ProblemKind, RawLogInfo};
use bytes::Bytes;

fn info(log: &StoredLog) -> RawLogInfo {
    RawLogInfo {
        bytes: log.size_bytes.max(0) as u64,
        sha256: log.sha256.clone(),
        file_name: log.file_name.clone(),
    }
}

/// Whether the body is gzip; other codings are refused.
fn content_encoding(headers: &HeaderMap) -> ApiResult<bool> {
    let Some(v) = headers.get(header::CONTENT_ENCODING) else {
        return Ok(false);
    };
    match v
        .to_str()
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase()
        .as_str()
    {
        "" | "identity" => Ok(false),
        "gzip" | "x-gzip" => Ok(true),
        other => Err(ApiError::new(
            ProblemKind::UnsupportedMediaType,
            format!("Content-Encoding {other:?} is not accepted: send the log as is or gzip."),
        )),
    }
}

fn receive_error(e: ReceiveError) -> ApiError {
    match e {
        ReceiveError::TooLarge(max) => ApiError::new(
            ProblemKind::PayloadTooLarge,
            format!(
                "The raw log is larger than {max} bytes (uncompressed or as sent), the most a 6-hour recording needs. Nothing was stored."
            ),
        ),
        ReceiveError::Gzip(e) => ApiError::bad_request(format!(
            "The body is not a complete gzip stream ({e}): it was cut off or damaged. Nothing was stored; send it again."
        )),
        ReceiveError::Format(e) => ApiError::new(
            ProblemKind::UnsupportedMediaType,
            format!("Not a raw log the server takes: {e}. Nothing was stored."),
        ),
        ReceiveError::DigestMismatch(alg) => ApiError::new(
            ProblemKind::DigestMismatch,
            format!(
                "The body's {alg} does not match Content-Digest: it changed on the way. Nothing was stored; send it again."
            ),
        ),
        ReceiveError::Interrupted(e) => ApiError::bad_request(format!(
            "The upload stopped before its end ({e}). Nothing was stored."
        )),
        ReceiveError::Internal(e) => ApiError::internal(e),
    }
}

/// Upload the raw log of an evaluation (its uploader only). The body is the log as recorded, in
/// the project's format (`bioglove-rawlog 1`) or the thesis app's lines, optionally with
/// `Content-Encoding: gzip` and a `Content-Digest` (sha-256 or sha-512, over the body as sent)
/// that is verified. Sending the same log again changes nothing.
#[utoipa::path(
    put,
    path = "/api/v1/evaluations/{uuid}/raw-log",
    tag = "evaluations",
    security(("bearer" = []), ("session" = [])),
    params(
        ("uuid" = String, Path, description = "The evaluation's uuid"),
        ("Content-Encoding" = Option<String>, Header, description = "`gzip`, or none"),
        ("Content-Digest" = Option<String>, Header, description = "RFC 9530, e.g. `sha-256=:BASE64:`, over the body as sent"),
    ),
    request_body(content = Vec<u8>, description = "The raw log", content_type = "text/plain"),
    responses(
        (status = 201, description = "Stored", body = RawLogInfo),
        (status = 200, description = "This log was stored before; nothing changed", body = RawLogInfo),
        (status = 400, description = "`bad-request`: a truncated or damaged gzip stream or a malformed Content-Digest; `digest-mismatch`: the body does not match it", body = Problem, content_type = "application/problem+json"),
        (status = 401, description = "No valid token or session", body = Problem, content_type = "application/problem+json"),
        (status = 403, description = "Not the evaluation's uploader", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such evaluation, or not visible to you", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "A different raw log is stored for this evaluation", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Larger than a 6-hour recording", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not a raw log format or content coding the server takes", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn put(
    State(state): State<AppState>,
    ClientIp(ip): ClientIp,
    me: Result<ApiUser, ApiError>,
    Path(uuid): Path<String>,
    req: Request,
) -> ApiResult<Response> {
    let (parts, mut body) = req.into_parts();
    let answer = match me {
        Ok(me) => store_log(&state, &me, ip, &uuid, &parts.headers, &mut body).await,
        Err(e) => Err(e),
    };
    if answer.is_err() {
        // The client may still be sending: it hears the refusal instead of a reset connection.
        upload_stream::drain(&mut body, state.settings.max_raw_log_bytes).await;
    }
    answer
}

/// Checks, receives and stores the log of `put`; on an error the body may be partly unread.
async fn store_log(
    state: &AppState,
    me: &ApiUser,
    ip: String,
    uuid: &str,
    headers: &HeaderMap,
    body: &mut Body,
) -> ApiResult<Response> {
    let (e, wire) = visible(state, me, uuid).await?;
    if e.user_id != me.user.id {
        return Err(ApiError::new(
            ProblemKind::Forbidden,
            "Only the clinician who uploaded the evaluation can send its raw log.",
        ));
    }
    let gzip = content_encoding(headers)?;
    let digests = match headers.get("content-digest") {
        Some(v) => upload_stream::parse_content_digest(v.to_str().unwrap_or(""))
            .map_err(ApiError::bad_request)?,
        None => Vec::new(),
    };
    let declared = headers
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    let max_bytes = state.settings.max_raw_log_bytes;
    if declared.is_some_and(|n| n > max_bytes) {
        return Err(receive_error(ReceiveError::TooLarge(max_bytes)));
    }
    let file_name = wire
        .upload
        .raw_log_file_name()
        .unwrap_or_else(|| format!("{} raw log", e.patient_id));
    let received = upload_stream::receive(
        body,
        Expect {
            gzip,
            digests,
            max_bytes,
        },
    )
    .await
    .map_err(receive_error)?;
    let log = NewLog {
        evaluation_id: e.id,
        file_name,
        size_bytes: received.size_bytes as i64,
        sha256: received.sha256.clone(),
        stored_bytes: received.stored_bytes as i64,
        stored_sha256: received.stored_sha256.clone(),
        format: Some(received.format.as_str().to_owned()),
        gzip: Box::new(received.spool),
    };
    match raw_logs::store(&state.db, log).await? {
        Stored::New => {
            let stored = raw_logs::info(&state.db, e.id)
                .await?
                .ok_or_else(|| ApiError::internal("raw log missing after storing it"))?;
            audit::record(
                &state.db,
                &actor(&me.user, ip),
                Action::RawLogUploaded,
                &format!("evaluation #{}", e.id),
                &format!(
                    "patient {}, {} bytes, sha256 {}, API",
                    e.patient_id, stored.size_bytes, stored.sha256
                ),
            )
            .await?;
            Ok((StatusCode::CREATED, Json(info(&stored))).into_response())
        }
        Stored::Same(stored) => Ok((StatusCode::OK, Json(info(&stored))).into_response()),
        Stored::Different(stored) => Err(ApiError::new(
            ProblemKind::Conflict,
            format!(
                "This evaluation has a different raw log already ({} bytes, sha256 {}); it is kept. Nothing was changed.",
                stored.size_bytes, stored.sha256
            ),
        )),
    }
}

/// The stored log as a response body, streamed chunk by chunk: the gzip stream itself when the
/// client takes gzip, else decompressed on the way.
pub fn log_body(db: Db, log: &StoredLog, gzip: bool) -> Body {
    let id = log.evaluation_id;
    let chunks = log.chunks;
    if log.encoding == Encoding::Identity {
        return Body::from_stream(futures_util::stream::once(async move {
            raw_logs::identity_content(&db, id)
                .await
                .map(|c| Bytes::from(c.unwrap_or_default()))
                .map_err(std::io::Error::other)
        }));
    }
    let decoder = (!gzip).then(|| flate2::write::MultiGzDecoder::new(Vec::new()));
    let stream = futures_util::stream::try_unfold(
        (db, 0_i64, decoder),
        move |(db, seq, decoder)| async move {
            if seq >= chunks {
                // The end: whatever the decoder still holds.
                let Some(mut d) = decoder else {
                    return Ok::<_, std::io::Error>(None);
                };
                d.try_finish()?;
                let rest = std::mem::take(d.get_mut());
                if rest.is_empty() {
                    return Ok(None);
                }
                return Ok(Some((Bytes::from(rest), (db, seq, None))));
            }
            let data = raw_logs::chunk(&db, id, seq)
                .await
                .map_err(std::io::Error::other)?
                .ok_or_else(|| std::io::Error::other("raw log chunk missing"))?;
            match decoder {
                None => Ok(Some((Bytes::from(data), (db, seq + 1, None)))),
                Some(d) => {
                    let (d, out) = tokio::task::spawn_blocking(move || {
                        use std::io::Write as _;
                        let mut d = d;
                        d.write_all(&data)?;
                        let out = std::mem::take(d.get_mut());
                        Ok::<_, std::io::Error>((d, out))
                    })
                    .await
                    .map_err(std::io::Error::other)??;
                    Ok(Some((Bytes::from(out), (db, seq + 1, Some(d)))))
                }
            }
        },
    );
    Body::from_stream(stream)
}

/// True when `Accept-Encoding` takes gzip.
pub fn accepts_gzip(headers: &HeaderMap) -> bool {
    headers
        .get_all(header::ACCEPT_ENCODING)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .any(|item| {
            let mut parts = item.split(';');
            let coding = parts.next().unwrap_or("").trim();
            let refused = parts.any(|p| {
                p.trim()
                    .strip_prefix("q=")
                    .and_then(|q| q.trim().parse::<f32>().ok())
                    == Some(0.0)
            });
            (coding.eq_ignore_ascii_case("gzip") || coding.eq_ignore_ascii_case("x-gzip"))
                && !refused
        })
}

/// The response for a stored log: headers (length, digest, coding) and the streamed body.
pub fn log_response(db: Db, log: &StoredLog, request_headers: &HeaderMap) -> Response {
    use base64::Engine as _;
    let gzip = log.encoding == Encoding::Gzip && accepts_gzip(request_headers);
    let (length, sha) = if gzip {
        (log.stored_bytes.unwrap_or(0), log.stored_sha256.clone())
    } else {
        (log.size_bytes, Some(log.sha256.clone()))
    };
    let mut resp = log_body(db, log, gzip).into_response();
    let h = resp.headers_mut();
    h.insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("text/plain; charset=utf-8"),
    );
    h.insert(header::CONTENT_LENGTH, HeaderValue::from(length.max(0)));
    h.insert(header::VARY, HeaderValue::from_static("Accept-Encoding"));
    if gzip {
        h.insert(header::CONTENT_ENCODING, HeaderValue::from_static("gzip"));
    }
    let digest = sha
        .and_then(|hex| {
            (0..hex.len())
                .step_by(2)
                .map(|i| u8::from_str_radix(hex.get(i..i + 2)?, 16).ok())
                .collect::<Option<Vec<u8>>>()
        })
        .map(|d| {
            format!(
                "sha-256=:{}:",
                base64::engine::general_purpose::STANDARD.encode(d)
            )
        });
    if let Some(v) = digest.and_then(|d| HeaderValue::from_str(&d).ok()) {
        h.insert("content-digest", v);
    }
    resp
}

/// Download the raw log: `text/plain`, or its stored gzip stream with
/// `Content-Encoding: gzip` when `Accept-Encoding` takes it. `Content-Digest` is over the body
/// as sent.
#[utoipa::path(
    get,
    path = "/api/v1/evaluations/{uuid}/raw-log",
    tag = "evaluations",
    security(("bearer" = []), ("session" = [])),
    params(("uuid" = String, Path, description = "The evaluation's uuid")),
    responses(
        (status = 200, description = "The raw log", body = Vec<u8>, content_type = "text/plain"),
        (status = 401, description = "No valid token or session", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such evaluation or raw log, or not visible to you", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn get(
    State(state): State<AppState>,
    me: ApiUser,
    ClientIp(ip): ClientIp,
    Path(uuid): Path<String>,
    headers: HeaderMap,
) -> ApiResult<Response> {
    let (e, _) = visible(&state, &me, &uuid).await?;
    let log = raw_logs::info(&state.db, e.id)
        .await?
        .ok_or_else(|| ApiError::not_found("This evaluation has no raw log."))?;
    audit::record(
        &state.db,
        &actor(&me.user, ip),
        Action::RawLogDownloaded,
        &format!("evaluation #{}", e.id),
        &format!(
            "patient {}, {} bytes, sha256 {}, API",
            e.patient_id, log.size_bytes, log.sha256
        ),
    )
    .await?;
    Ok(log_response(state.db.clone(), &log, &headers))
}

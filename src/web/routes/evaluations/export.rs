//! `GET /evaluations/export.csv` and `GET /admin/evaluations/export.csv`: every row the table
//! shows for the same query string (the same filter, scope and order, all pages), as CSV.
//!
//! The body streams: rows are read in batches of [`Settings::export_batch_rows`] with a keyset
//! cursor and written as they come, so memory stays bounded whatever the filter matches.
//!
//! [`Settings::export_batch_rows`]: crate::config::Settings::export_batch_rows

use super::query::FilterQuery;
use crate::db::audit::{self, Action};
use crate::db::evaluations::{self as evals, Cursor, EvaluationFilter, Scope};
use crate::db::uploads;
use crate::db::users::User;
use crate::records::csv::Csv;
use crate::records::export;
use crate::web::auth::extractors::{Admin, Signed};
use crate::web::client_ip::ClientIp;
use crate::web::error::AppError;
use crate::web::forms::Query;
use crate::web::routes::download::content_disposition;
use crate::web::routes::respond::actor;
use crate::web::routes::see_other;
use crate::web::state::AppState;
use axum::body::{Body, Bytes};
use axum::extract::State;
use axum::http::{HeaderValue, header};
use axum::response::{IntoResponse, Response};

/// The user's export: the valid evaluations of their institution.
pub async fn user_export(
    State(state): State<AppState>,
    ClientIp(ip): ClientIp,
    Signed(me): Signed,
    Query(q): Query<FilterQuery>,
) -> Result<Response, AppError> {
    let Some(inst) = me.institution_id else {
        if me.is_admin {
            let query = q.to_query();
            return Ok(see_other(&format!("/admin/evaluations/export.csv?{query}")));
        }
        return Err(AppError::Forbidden);
    };
    audited(&state, &me, ip, "CSV of the institution's table", &q).await?;
    Ok(stream(state, Scope::Institution(inst), q.parse(false).0))
}

/// Every export leaves an audit entry naming who took which filter's rows.
async fn audited(
    state: &AppState,
    me: &User,
    ip: String,
    what: &str,
    q: &FilterQuery,
) -> Result<(), AppError> {
    audit::record(
        &state.db,
        &actor(me, ip),
        Action::EvaluationsExported,
        what,
        &format!("filter ?{}", q.to_query()),
    )
    .await?;
    Ok(())
}

/// The administrators' export: every institution, discarded ones as the status filter says.
pub async fn admin_export(
    State(state): State<AppState>,
    ClientIp(ip): ClientIp,
    Admin(me): Admin,
    Query(q): Query<FilterQuery>,
) -> Result<Response, AppError> {
    audited(&state, &me, ip, "CSV of all institutions' table", &q).await?;
    Ok(stream(state, Scope::Everything, q.parse(true).0))
}

/// The administrators' research export: the filter's evaluations, pseudonymised, with their raw
/// logs and a data dictionary, as `.tar.gz` (see `records::research`).
pub async fn research_export(
    State(state): State<AppState>,
    ClientIp(ip): ClientIp,
    Admin(me): Admin,
    Query(q): Query<FilterQuery>,
) -> Result<Response, AppError> {
    let filter = q.parse(true).0;
    let (file, rows) =
        crate::records::research::build(&state.db, &filter, state.settings.export_batch_rows)
            .await?;
    audited(
        &state,
        &me,
        ip,
        &format!("research archive of {rows} evaluations"),
        &q,
    )
    .await?;
    let file = tokio::fs::File::from_std(file);
    let body = futures_util::stream::unfold(Some(file), |file| async move {
        use tokio::io::AsyncReadExt as _;
        let mut file = file?;
        let mut buf = vec![0_u8; 64 * 1024];
        match file.read(&mut buf).await {
            Ok(0) => None,
            Ok(n) => {
                buf.truncate(n);
                Some((Ok::<_, std::io::Error>(Bytes::from(buf)), Some(file)))
            }
            Err(e) => Some((Err(e), None)),
        }
    });
    Ok(timestamped_download(
        Body::from_stream(body),
        ("bioglove research", "research"),
        "tar.gz",
        "application/gzip",
    ))
}

/// A download named `{stem} {UTC time}.{ext}` (`fallback` for clients that need plain ASCII),
/// never kept by a shared cache: it holds patient data.
fn timestamped_download(
    body: Body,
    (stem, fallback): (&str, &str),
    ext: &str,
    content_type: &'static str,
) -> Response {
    let name = format!(
        "{stem} {}",
        crate::web::views::iso_utc(crate::db::now_ms())
            .replace([':', '-'], "")
            .trim_end_matches('Z')
    );
    let mut resp = body.into_response();
    let h = resp.headers_mut();
    h.insert(header::CONTENT_TYPE, HeaderValue::from_static(content_type));
    if let Ok(v) = HeaderValue::from_str(&content_disposition(&name, ext, fallback)) {
        h.insert(header::CONTENT_DISPOSITION, v);
    }
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    resp
}

/// Where the stream is.
enum Step {
    /// The header is next.
    Start,
    /// The rows after this cursor are next (`None`: from the first).
    After(Option<Cursor>),
    /// Everything was sent.
    Done,
}

/// One batch of the CSV after `after`, and the cursor after it (`None` at the end).
async fn batch(
    state: &AppState,
    scope: Scope,
    filter: &EvaluationFilter,
    after: Option<Cursor>,
) -> anyhow::Result<(String, Option<Cursor>)> {
    let size = state.settings.export_batch_rows.max(1);
    let rows = evals::list_after(&state.db, scope, filter, after, size).await?;
    let ids: Vec<i64> = rows.iter().map(|e| e.id).collect();
    let extras = uploads::extras(&state.db, &ids).await?;
    let mut csv = Csv::new();
    for e in &rows {
        export::row(&mut csv, e, extras.get(&e.id));
    }
    let next = match rows.last() {
        Some(last) if rows.len() as i64 == size => Some((last.recorded_at, last.id)),
        _ => None,
    };
    Ok((csv.take(), next))
}

fn stream(state: AppState, scope: Scope, filter: EvaluationFilter) -> Response {
    let body = futures_util::stream::unfold(Step::Start, move |step| {
        let state = state.clone();
        let filter = filter.clone();
        async move {
            match step {
                Step::Start => {
                    let mut csv = Csv::new();
                    export::header(&mut csv);
                    // A byte order mark, so that spreadsheets read the file as UTF-8.
                    let first = format!("\u{feff}{}", csv.take());
                    Some((Ok(Bytes::from(first)), Step::After(None)))
                }
                Step::After(after) => match batch(&state, scope, &filter, after).await {
                    Ok((text, Some(next))) => {
                        Some((Ok(Bytes::from(text)), Step::After(Some(next))))
                    }
                    Ok((text, None)) => Some((Ok(Bytes::from(text)), Step::Done)),
                    Err(e) => {
                        // Headers are sent: the only way left to say so is to end the body
                        // early, which the client sees as a failed download, not a short file.
                        tracing::error!(error = %e, "CSV export failed midway");
                        Some((Err(std::io::Error::other(e.to_string())), Step::Done))
                    }
                },
                Step::Done => None,
            }
        }
    });
    timestamped_download(
        Body::from_stream(body),
        ("evaluations", "evaluations"),
        "csv",
        "text/csv; charset=utf-8; header=present",
    )
}

//! The evaluation tables (users: their institution; administrators: everything), the detail page,
//! discarding and raw-log downloads.

use super::{path_id, see_other};
use crate::db::audit::{self, Action, Actor};
use crate::db::evaluations::{self as evals, EvaluationFilter, MEASURES, Scope, Status};
use crate::db::users::User;
use crate::web::error::{AppError, render};
use crate::web::forms::{self, Form, Query};
use crate::web::middleware::escape_html;
use crate::web::session::{ClientIp, Ctx, Htmx, Signed, set_flash};
use crate::web::state::AppState;
use crate::web::views;
use askama::Template;
use axum::Router;
use axum::extract::{Path, State};
use axum::http::{HeaderValue, header};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use serde::Deserialize;
use std::sync::Arc;

/// Routes of this area.
pub fn router() -> Router<AppState> {
    Router::new()
        .route("/evaluations", get(list))
        .route("/evaluations/{id}", get(detail))
        .route(
            "/evaluations/{id}/discard",
            post(discard).get(back_to_detail),
        )
        .route("/evaluations/{id}/raw-log", get(raw_log))
}

/// The query string of the evaluation tables: every field as text, parsed leniently (a bad value
/// is ignored with a notice, never an error page).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(default)]
pub struct FilterQuery {
    pub patient: String,
    pub from: String,
    pub to: String,
    pub limb: String,
    pub methodology: String,
    pub min_flexion: String,
    pub min_extension: String,
    pub min_pronation: String,
    pub min_supination: String,
    pub min_radial: String,
    pub min_ulnar: String,
    pub min_rigidity: String,
    pub user: String,
    pub institution: String,
    pub status: String,
    pub raw: String,
    pub tz: String,
    /// The browser's UTC offset on the `from` date (it differs from `tz` across a change of
    /// daylight saving time).
    pub tz_from: String,
    /// The browser's UTC offset on the `to` date.
    pub tz_to: String,
    pub page: String,
}

impl FilterQuery {
    fn mins(&self) -> [&String; 7] {
        [
            &self.min_flexion,
            &self.min_extension,
            &self.min_pronation,
            &self.min_supination,
            &self.min_radial,
            &self.min_ulnar,
            &self.min_rigidity,
        ]
    }

    /// The filter, the requested page and notices about ignored values.
    pub fn parse(&self, admin: bool) -> (EvaluationFilter, i64, Vec<String>) {
        let mut notes = Vec::new();
        let text = |s: &str, what: &str, notes: &mut Vec<String>| {
            let t = s.trim();
            if t.chars().count() > 100 {
                notes.push(format!("The {what} filter is too long and was ignored."));
                None
            } else if t.is_empty() {
                None
            } else {
                Some(t.to_owned())
            }
        };
        let offset = |s: &str| s.trim().parse::<i64>().ok().filter(|v| v.abs() <= 16 * 60);
        let tz = offset(&self.tz).unwrap_or(0);
        let date = |s: &str, tz_of_date: &str, what: &str, notes: &mut Vec<String>| {
            if s.trim().is_empty() {
                return None;
            }
            let v = views::local_midnight_ms(s, offset(tz_of_date).unwrap_or(tz));
            if v.is_none() {
                notes.push(format!(
                    "The {what} date must look like 2026-01-31; it was ignored."
                ));
            }
            v
        };
        let mut f = EvaluationFilter {
            patient: text(&self.patient, "patient", &mut notes),
            from_ms: date(&self.from, &self.tz_from, "from", &mut notes),
            // The end of the `to` day is the midnight after it, in the offset of that day.
            to_ms: date(&self.to, &self.tz_to, "to", &mut notes).map(|t| t + 86_400_000),
            user: text(&self.user, "clinician", &mut notes),
            institution: if admin {
                text(&self.institution, "institution", &mut notes)
            } else {
                None
            },
            with_raw_log: self.raw == "1",
            ..Default::default()
        };
        f.limb = match self.limb.as_str() {
            "left" | "right" => Some(self.limb.clone()),
            "" => None,
            _ => {
                notes.push("Limb must be left or right; the filter was ignored.".into());
                None
            }
        };
        f.methodology = match self.methodology.as_str() {
            "active" | "passive" => Some(self.methodology.clone()),
            "" => None,
            _ => {
                notes.push("Methodology must be active or passive; the filter was ignored.".into());
                None
            }
        };
        for (i, raw) in self.mins().into_iter().enumerate() {
            let t = raw.trim();
            if t.is_empty() {
                continue;
            }
            match t.replace(',', ".").parse::<f64>() {
                Ok(v) if v.is_finite() && v.abs() <= 360.0 => f.min[i] = Some(v),
                _ => notes.push(format!(
                    "Minimum {} must be a number; it was ignored.",
                    MEASURES[i].1.to_lowercase()
                )),
            }
        }
        f.status = if admin {
            match self.status.as_str() {
                "valid" => Status::Valid,
                "discarded" => Status::Discarded,
                _ => Status::All,
            }
        } else {
            Status::Valid
        };
        (f, forms::page_number(&self.page), notes)
    }

    /// The query string without the page (for paging links).
    pub fn to_query(&self) -> String {
        let mut s = form_urlencoded::Serializer::new(String::new());
        let pairs: [(&str, &String); 19] = [
            ("patient", &self.patient),
            ("from", &self.from),
            ("to", &self.to),
            ("limb", &self.limb),
            ("methodology", &self.methodology),
            ("min_flexion", &self.min_flexion),
            ("min_extension", &self.min_extension),
            ("min_pronation", &self.min_pronation),
            ("min_supination", &self.min_supination),
            ("min_radial", &self.min_radial),
            ("min_ulnar", &self.min_ulnar),
            ("min_rigidity", &self.min_rigidity),
            ("user", &self.user),
            ("institution", &self.institution),
            ("status", &self.status),
            ("raw", &self.raw),
            ("tz", &self.tz),
            ("tz_from", &self.tz_from),
            ("tz_to", &self.tz_to),
        ];
        for (k, v) in pairs {
            if !v.is_empty() {
                s.append_pair(k, v);
            }
        }
        s.finish()
    }
}

/// One row as shown.
pub struct Row {
    pub id: i64,
    pub patient_id: String,
    pub iso: String,
    pub when: String,
    pub limb: String,
    pub methodology: String,
    pub measures: Vec<String>,
    pub clinician: String,
    pub institution: String,
    pub discarded: bool,
    pub has_raw_log: bool,
    pub can_discard: bool,
}

/// The results part of the page (swapped by htmx on every filter change).
pub struct Table {
    pub admin: bool,
    pub base: &'static str,
    pub rows: Vec<Row>,
    pub total: i64,
    pub page: i64,
    pub pages: i64,
    pub first: i64,
    pub last: i64,
    pub query: String,
    pub notices: Vec<String>,
    pub measure_names: Vec<&'static str>,
}

impl Table {
    /// URL of page `p` with the current filter.
    pub fn page_url(&self, p: impl std::borrow::Borrow<i64>) -> String {
        let p = *p.borrow();
        if self.query.is_empty() {
            format!("{}?page={p}", self.base)
        } else {
            format!("{}?{}&page={p}", self.base, self.query)
        }
    }

    /// Page numbers to link: first, last and a window around the current one (0 = gap).
    pub fn page_links(&self) -> Vec<i64> {
        let mut out = Vec::new();
        for p in 1..=self.pages {
            if p == 1 || p == self.pages || (p - self.page).abs() <= 2 {
                out.push(p);
            } else if out.last() != Some(&0) {
                out.push(0);
            }
        }
        out
    }

    /// Number of columns, for the empty-table cell.
    pub fn columns(&self) -> usize {
        4 + MEASURES.len() + 1 + usize::from(self.admin) + 1
    }
}

/// The scope a user's tables and pages are limited to.
pub fn scope_of(user: &User) -> Option<Scope> {
    if user.is_admin {
        Some(Scope::Everything)
    } else {
        user.institution_id.map(Scope::Institution)
    }
}

/// The evaluation `id` if `user` may see it; otherwise (or when it does not exist) not found, so
/// that ids of other institutions reveal nothing.
pub async fn visible(
    state: &AppState,
    user: &User,
    id: i64,
) -> Result<(Scope, evals::Evaluation), AppError> {
    let scope = scope_of(user).ok_or(AppError::NotFound)?;
    let e = evals::get(&state.db, scope, id)
        .await?
        .ok_or(AppError::NotFound)?;
    Ok((scope, e))
}

/// Loads one page of evaluations for `q` and builds the table.
pub async fn load_table(
    state: &AppState,
    me: &User,
    scope: Scope,
    admin: bool,
    q: &FilterQuery,
) -> Result<Table, AppError> {
    let (filter, page, notices) = q.parse(admin);
    let size = state.settings.page_size;
    let (mut rows, mut total) =
        evals::list(&state.db, scope, &filter, size, (page - 1) * size).await?;
    let pages = ((total + size - 1) / size).max(1);
    let mut page = page;
    if page > pages {
        // Past the end (e.g. after discarding the last row of the last page): show the last page.
        page = pages;
        (rows, total) = evals::list(&state.db, scope, &filter, size, (page - 1) * size).await?;
    }
    let first = if total == 0 { 0 } else { (page - 1) * size + 1 };
    let last = (first + rows.len() as i64 - 1).max(0);
    let rows = rows
        .into_iter()
        .map(|e| Row {
            id: e.id,
            iso: views::iso_utc(e.recorded_at),
            when: views::display_utc(e.recorded_at),
            limb: e.limb.clone(),
            methodology: e.methodology.clone(),
            measures: e.measures().iter().map(|m| views::measure(*m)).collect(),
            clinician: format!("{} {}", e.first_name, e.last_name)
                .trim()
                .to_owned(),
            institution: e.institution_name.clone(),
            discarded: e.discarded,
            has_raw_log: e.raw_log_size.is_some(),
            can_discard: !e.discarded && (admin || e.user_id == me.id),
            patient_id: e.patient_id,
        })
        .collect();
    Ok(Table {
        admin,
        base: if admin {
            "/admin/evaluations"
        } else {
            "/evaluations"
        },
        rows,
        total,
        page,
        pages,
        first,
        last,
        query: q.to_query(),
        notices,
        measure_names: MEASURES.iter().map(|m| m.1).collect(),
    })
}

/// The full evaluation page.
#[derive(Template)]
#[template(path = "evaluations/list.html")]
pub struct ListPage {
    pub ctx: Ctx,
    pub title: String,
    pub q: FilterQuery,
    pub table: Table,
}

/// Only the results (htmx).
#[derive(Template)]
#[template(path = "evaluations/results_partial.html")]
pub struct ResultsPartial {
    pub ctx: Ctx,
    pub table: Table,
}

/// Renders the page, or only its results for htmx.
pub fn list_response(
    ctx: Ctx,
    htmx: bool,
    title: String,
    q: FilterQuery,
    table: Table,
) -> Response {
    if htmx {
        render(&ResultsPartial { ctx, table })
    } else {
        render(&ListPage {
            ctx,
            title,
            q,
            table,
        })
    }
}

async fn list(
    State(state): State<AppState>,
    ctx: Ctx,
    Signed(me): Signed,
    Htmx(htmx): Htmx,
    Query(q): Query<FilterQuery>,
) -> Result<Response, AppError> {
    let Some(inst) = me.institution_id else {
        if me.is_admin {
            return Ok(see_other("/admin/evaluations"));
        }
        return Err(AppError::Forbidden);
    };
    let table = load_table(&state, &me, Scope::Institution(inst), false, &q).await?;
    let title = format!(
        "Evaluations · {}",
        me.institution_name.clone().unwrap_or_default()
    );
    Ok(list_response(ctx, htmx, title, q, table))
}

#[derive(Template)]
#[template(path = "evaluations/detail.html")]
struct DetailPage {
    ctx: Ctx,
    e: evals::Evaluation,
    iso: String,
    when: String,
    stored_iso: String,
    stored: String,
    measures: Vec<(&'static str, String, &'static str)>,
    raw: Option<evals::RawLogInfo>,
    raw_size: String,
    can_discard: bool,
    admin: bool,
}

async fn detail(
    State(state): State<AppState>,
    ctx: Ctx,
    Signed(me): Signed,
    Path(id): Path<String>,
) -> Result<Response, AppError> {
    let id = path_id(&id)?;
    let (_, e) = visible(&state, &me, id).await?;
    let raw = evals::raw_log_info(&state.db, id).await?;
    let units = ["°", "°", "°", "°", "°", "°", "%"];
    let measures = MEASURES
        .iter()
        .zip(e.measures())
        .zip(units)
        .map(|((m, v), u)| (m.1, views::measure(v), if v.is_some() { u } else { "" }))
        .collect();
    Ok(render(&DetailPage {
        iso: views::iso_utc(e.recorded_at),
        when: views::display_utc(e.recorded_at),
        stored_iso: views::iso_utc(e.created_at),
        stored: views::display_utc(e.created_at),
        measures,
        raw_size: raw
            .as_ref()
            .map(|r| views::bytes(r.size_bytes))
            .unwrap_or_default(),
        raw,
        can_discard: !e.discarded && (me.is_admin || e.user_id == me.id),
        admin: me.is_admin,
        ctx,
        e,
    }))
}

async fn back_to_detail(Path(id): Path<String>) -> Result<Response, AppError> {
    Ok(see_other(&format!("/evaluations/{}", path_id(&id)?)))
}

/// Who sends a state-changing request, and how.
pub struct Caller {
    /// Page context (session, CSRF token).
    pub ctx: Ctx,
    /// The signed-in user.
    pub me: Arc<User>,
    /// Client address for the audit trail.
    pub ip: String,
    /// Sent by htmx (answer with a fragment).
    pub htmx: bool,
}

/// Discards an evaluation the user may discard; answers with the refreshed table (htmx) or a
/// redirect. Shared by the user and the administrator routes: `admin_view` says which table the
/// request came from and gets back (an administrator may also act on the institution page).
pub async fn discard_or_restore(
    state: &AppState,
    caller: Caller,
    id: i64,
    discard: bool,
    q: FilterQuery,
    admin_view: bool,
) -> Result<Response, AppError> {
    let Caller { ctx, me, ip, htmx } = caller;
    let (_, e) = visible(state, &me, id).await?;
    if !me.is_admin && (e.user_id != me.id || !discard) {
        // Users may only discard their own evaluations (and never restore).
        return Err(AppError::Forbidden);
    }
    let changed = evals::set_discarded(&state.db, id, discard).await?;
    let msg = if changed {
        let actor = Actor {
            user_id: Some(me.id),
            name: me.username.clone(),
            ip,
        };
        let action = if discard {
            Action::EvaluationDiscarded
        } else {
            Action::EvaluationRevalidated
        };
        audit::record(
            &state.db,
            &actor,
            action,
            &format!("evaluation #{id}"),
            &format!("patient {}, {}", e.patient_id, e.institution_name),
        )
        .await?;
        if discard {
            format!("Evaluation of patient {} discarded.", e.patient_id)
        } else {
            format!("Evaluation of patient {} is valid again.", e.patient_id)
        }
    } else {
        "Nothing changed: the evaluation already had that state.".to_owned()
    };
    let table_scope = match me.institution_id {
        Some(inst) if !admin_view => Scope::Institution(inst),
        _ => Scope::Everything,
    };
    let admin_table = table_scope == Scope::Everything;
    if htmx {
        let table = load_table(state, &me, table_scope, admin_table, &q).await?;
        return with_message(&ResultsPartial { ctx, table }, &msg);
    }
    set_flash(&ctx.session, "ok", msg).await?;
    Ok(see_other(if admin_table {
        "/admin/evaluations"
    } else {
        "/evaluations"
    }))
}

/// An htmx answer: the fragment `t`, plus `msg` in the page's message area (out-of-band swap).
pub fn with_message<T: Template>(t: &T, msg: &str) -> Result<Response, AppError> {
    let html = t.render().map_err(|e| AppError::Internal(e.into()))?;
    let oob = format!(
        "<div id=\"messages\" class=\"messages\" aria-live=\"polite\" hx-swap-oob=\"true\"><p class=\"flash ok\">{}</p></div>",
        escape_html(msg)
    );
    Ok(Html(html + &oob).into_response())
}

async fn discard(
    State(state): State<AppState>,
    ctx: Ctx,
    Signed(me): Signed,
    ClientIp(ip): ClientIp,
    Htmx(htmx): Htmx,
    Path(id): Path<String>,
    Form(q): Form<FilterQuery>,
) -> Result<Response, AppError> {
    let id = path_id(&id)?;
    // Administrators without an institution have no institution table to go back to.
    let admin_view = me.institution_id.is_none();
    discard_or_restore(
        &state,
        Caller { ctx, me, ip, htmx },
        id,
        true,
        q,
        admin_view,
    )
    .await
}

/// A file name safe in a `Content-Disposition` header.
fn safe_file_name(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, ' ' | '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .take(120)
        .collect();
    if s.trim().is_empty() {
        "raw-log.txt".into()
    } else if s.ends_with(".txt") {
        s
    } else {
        format!("{s}.txt")
    }
}

/// The `Content-Disposition` of a download: an ASCII `filename` every client understands, plus
/// the real name (accents and all) as RFC 6266 `filename*` when it differs.
fn content_disposition(name: &str) -> String {
    let ascii = safe_file_name(name);
    let real: String = name
        .chars()
        .filter(|c| !c.is_control() && !matches!(c, '/' | '\\'))
        .take(120)
        .collect();
    let real = real.trim();
    let real = if real.is_empty() || real.ends_with(".txt") {
        real.to_owned()
    } else {
        format!("{real}.txt")
    };
    if real.is_empty() || real == ascii {
        return format!("attachment; filename=\"{ascii}\"");
    }
    let mut encoded = String::new();
    for b in real.bytes() {
        // RFC 5987 attr-char: sent as is; everything else percent-encoded.
        if b.is_ascii_alphanumeric() || b"!#$&+-.^_`|~".contains(&b) {
            encoded.push(b as char);
        } else {
            encoded.push_str(&format!("%{b:02X}"));
        }
    }
    format!("attachment; filename=\"{ascii}\"; filename*=UTF-8''{encoded}")
}

async fn raw_log(
    State(state): State<AppState>,
    Signed(me): Signed,
    ClientIp(ip): ClientIp,
    Path(id): Path<String>,
) -> Result<Response, AppError> {
    let id = path_id(&id)?;
    let (_, e) = visible(&state, &me, id).await?;
    // Streamed from the store chunk by chunk: a 6-hour log is never whole in memory.
    let log = crate::db::raw_logs::info(&state.db, id)
        .await?
        .ok_or(AppError::NotFound)?;
    let actor = Actor {
        user_id: Some(me.id),
        name: me.username.clone(),
        ip,
    };
    audit::record(
        &state.db,
        &actor,
        Action::RawLogDownloaded,
        &format!("evaluation #{id}"),
        &format!(
            "patient {}, {} bytes, sha256 {}",
            e.patient_id,
            log.size_bytes,
            log.sha256
        ),
    )
    .await?;
    let disposition = content_disposition(&log.file_name);
    let mut resp =
        crate::api::raw_log::log_response(state.db.clone(), &log, &axum::http::HeaderMap::new());
    let h = resp.headers_mut();
    if let Ok(v) = HeaderValue::from_str(&disposition) {
        h.insert(header::CONTENT_DISPOSITION, v);
    }
    Ok(resp)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_filter_values_are_ignored_with_a_notice() {
        let q = FilterQuery {
            min_flexion: "abc".into(),
            min_extension: "12,5".into(),
            limb: "both".into(),
            from: "2026-02-30".into(),
            page: "-3".into(),
            ..Default::default()
        };
        let (f, page, notes) = q.parse(false);
        assert_eq!(f.min[0], None);
        assert_eq!(f.min[1], Some(12.5));
        assert_eq!(f.limb, None);
        assert_eq!(f.from_ms, None);
        assert_eq!(page, 1);
        assert_eq!(notes.len(), 3);
        assert_eq!(f.status, Status::Valid);
    }

    #[test]
    fn each_date_uses_the_offset_of_its_own_day() {
        // Lisbon: UTC+1 in summer (offset -60), UTC in winter (0); the page is used in winter.
        let q = FilterQuery {
            from: "2026-07-01".into(),
            to: "2026-07-01".into(),
            tz: "0".into(),
            tz_from: "-60".into(),
            tz_to: "-60".into(),
            ..Default::default()
        };
        let (f, _, notes) = q.parse(false);
        assert!(notes.is_empty());
        let midnight_utc = views::local_midnight_ms("2026-07-01", 0).unwrap();
        assert_eq!(f.from_ms, Some(midnight_utc - 3_600_000));
        assert_eq!(f.to_ms, Some(midnight_utc - 3_600_000 + 86_400_000));
        // Without the per-day offsets (no script), the page's offset is used; garbage is ignored.
        let q = FilterQuery {
            from: "2026-07-01".into(),
            tz: "0".into(),
            tz_from: "lots".into(),
            ..Default::default()
        };
        assert_eq!(q.parse(false).0.from_ms, Some(midnight_utc));
    }

    #[test]
    fn file_names_are_sanitised() {
        assert_eq!(
            safe_file_name("P-001 14122026 101500"),
            "P-001 14122026 101500.txt"
        );
        assert_eq!(safe_file_name("a\"b\r\nc"), "a_b__c.txt");
        assert_eq!(safe_file_name(""), "raw-log.txt");
        assert_eq!(
            content_disposition("P-001 14122026 101500"),
            "attachment; filename=\"P-001 14122026 101500.txt\""
        );
        assert_eq!(
            content_disposition("José\"; x=\r\n/..\\a"),
            "attachment; filename=\"Jos___ x____.._a.txt\"; filename*=UTF-8''Jos%C3%A9%22%3B%20x%3D..a.txt"
        );
        assert!(content_disposition("").ends_with("filename=\"raw-log.txt\""));
    }
}

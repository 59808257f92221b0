//! What the evaluation pages show: the table and its rows, the list page, the detail page.

use super::query::FilterQuery;
use crate::db::evaluations::{Evaluation, RawLogInfo};
use crate::db::users::User;
use crate::domain::{ByMeasure, Limb, Measure, Methodology};
use crate::web::context::Ctx;
use crate::web::error::render;
use crate::web::routes::paging::{Page, Pager};
use crate::web::views;
use askama::Template;
use axum::response::Response;

/// One row as shown.
pub struct Row {
    pub id: i64,
    pub patient_id: String,
    pub iso: String,
    pub when: String,
    pub limb: Limb,
    pub methodology: Methodology,
    pub measures: ByMeasure<String>,
    pub clinician: String,
    pub institution: String,
    pub discarded: bool,
    pub has_raw_log: bool,
    pub can_discard: bool,
}

impl Row {
    /// The row of `e` for `me`; `admin` when shown in the administrators' table.
    fn new(e: Evaluation, me: &User, admin: bool) -> Row {
        Row {
            id: e.id,
            iso: views::iso_utc(e.recorded_at),
            when: views::display_utc(e.recorded_at),
            limb: e.limb,
            methodology: e.methodology,
            measures: e.measures.map(views::measure),
            clinician: format!("{} {}", e.first_name, e.last_name)
                .trim()
                .to_owned(),
            institution: e.institution_name,
            discarded: e.discarded,
            has_raw_log: e.raw_log_size.is_some(),
            can_discard: !e.discarded && (admin || e.user_id == me.id),
            patient_id: e.patient_id,
        }
    }
}

/// The results part of the page (swapped by htmx on every filter change).
pub struct Table {
    pub admin: bool,
    pub base: &'static str,
    pub rows: Vec<Row>,
    pub total: i64,
    pub pager: Pager,
    pub first: i64,
    pub last: i64,
    pub notices: Vec<String>,
}

impl Table {
    /// The table of `page` for `me`, filtered by `q`, with notices about ignored filters.
    pub fn new(
        me: &User,
        admin: bool,
        q: &FilterQuery,
        page: Page<Evaluation>,
        size: i64,
        notices: Vec<String>,
    ) -> Table {
        let base = if admin {
            "/admin/evaluations"
        } else {
            "/evaluations"
        };
        let pager = Pager::new(base, q.to_query(), &page);
        let first = if page.total == 0 {
            0
        } else {
            (page.page - 1) * size + 1
        };
        let last = (first + page.rows.len() as i64 - 1).max(0);
        Table {
            admin,
            base,
            rows: page
                .rows
                .into_iter()
                .map(|e| Row::new(e, me, admin))
                .collect(),
            total: page.total,
            pager,
            first,
            last,
            notices,
        }
    }

    /// The measure columns.
    pub fn measures(&self) -> [Measure; Measure::COUNT] {
        Measure::ALL
    }

    /// Number of columns, for the empty-table cell.
    pub fn columns(&self) -> usize {
        4 + Measure::COUNT + 1 + usize::from(self.admin) + 1
    }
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

/// One maximum as the detail page shows it.
pub struct MeasureLine {
    pub label: &'static str,
    pub value: String,
    /// The unit, or nothing when the movement was not measured.
    pub unit: &'static str,
}

/// The page of one evaluation.
#[derive(Template)]
#[template(path = "evaluations/detail.html")]
pub struct DetailPage {
    pub ctx: Ctx,
    pub e: Evaluation,
    pub iso: String,
    pub when: String,
    pub stored_iso: String,
    pub stored: String,
    pub measures: Vec<MeasureLine>,
    pub raw: Option<RawLogInfo>,
    pub raw_size: String,
    pub can_discard: bool,
    pub admin: bool,
    /// The angles over the evaluation (SVG), when its raw log can be replayed.
    pub chart: Option<String>,
}

impl DetailPage {
    /// The page of `e` and its raw log for `me`.
    pub fn new(ctx: Ctx, e: Evaluation, raw: Option<RawLogInfo>, me: &User) -> DetailPage {
        let measures = e
            .measures
            .iter()
            .map(|(m, v)| MeasureLine {
                label: m.label(),
                value: views::measure(*v),
                unit: if v.is_some() { m.unit().symbol() } else { "" },
            })
            .collect();
        DetailPage {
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
            chart: None,
            ctx,
            e,
        }
    }
}

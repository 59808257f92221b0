//! What the evaluation pages show: the table and its rows, the list page, the detail page.

use super::query::FilterQuery;
use crate::db::evaluations::{Evaluation, RawLogInfo};
use crate::db::uploads::Extras;
use crate::db::users::User;
use crate::domain::{ByMeasure, Limb, Measure, Methodology};
use crate::records::quality;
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
    /// The patient's page (their evaluations in this institution).
    pub patient_url: String,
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
            patient_url: crate::web::routes::patients::url(e.institution_id, &e.patient_id),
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
    /// The CSV export of every row of this filter (all pages).
    pub export_url: String,
    /// The administrators' research archive of this filter.
    pub research_url: String,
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
        let query = q.to_query();
        let with_query = |path: &str| {
            if query.is_empty() {
                format!("{base}/{path}")
            } else {
                format!("{base}/{path}?{query}")
            }
        };
        let export_url = with_query("export.csv");
        let research_url = with_query("research-export.tar.gz");
        let pager = Pager::new(base, query, &page);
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
            export_url,
            research_url,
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
    pub patient_url: String,
    pub iso: String,
    pub when: String,
    pub stored_iso: String,
    pub stored: String,
    pub measures: Vec<MeasureLine>,
    pub raw: Option<RawLogInfo>,
    pub raw_size: String,
    /// What an API upload carried beside the maxima (empty for demo and older rows).
    pub extras: Extras,
    pub can_discard: bool,
    pub admin: bool,
    /// A DBS trial's session id and stimulation setting.
    pub dbs: Option<(i64, String)>,
    /// The angles over the evaluation (SVG), when its raw log can be replayed.
    pub chart: Option<String>,
    /// The quality marks in words; `None`: recorded without them.
    pub quality: Option<quality::Shown>,
}

/// A stimulation setting in words.
pub fn setting_text(t: &bioglove_wire::dbs::StimulationTrial) -> String {
    format!(
        "{} side, track {}, depth {:+.1} mm, contact {}, {:.1} mA, {:.0} µs, {:.0} Hz",
        t.side.as_str(),
        t.electrode_track,
        t.depth_mm,
        t.contact,
        t.amplitude_ma,
        t.pulse_width_us,
        t.frequency_hz
    )
}

impl DetailPage {
    /// The page of `e` and its raw log for `me`.
    pub fn new(
        ctx: Ctx,
        e: Evaluation,
        raw: Option<RawLogInfo>,
        extras: Extras,
        me: &User,
    ) -> DetailPage {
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
            patient_url: crate::web::routes::patients::url(e.institution_id, &e.patient_id),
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
            extras,
            can_discard: !e.discarded && (me.is_admin || e.user_id == me.id),
            admin: me.is_admin,
            dbs: None,
            chart: None,
            quality: quality::shown(e.quality.as_ref()),
            ctx,
            e,
        }
    }
}

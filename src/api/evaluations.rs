//! `POST /api/v1/evaluations` (idempotent on the client's UUID), `GET /api/v1/evaluations` (the
//! pages' filters and paging) and `GET /api/v1/evaluations/{uuid}`, with the pages' visibility:
//! administrators see every evaluation, users the valid ones of their institution; anything else
//! is not found.

use super::auth::ApiUser;
use super::error::{ApiError, ApiResult};
use super::{ApiQuery, JsonBody};
use crate::db::audit::{self, Action};
use crate::db::evaluations::{self as evals, Scope};
use crate::db::uploads::{self, Extras, UploadError};
use crate::domain::Measure;
use crate::web::client_ip::ClientIp;
use crate::web::routes::evaluations::query::{FilterQuery, MinTexts};
use crate::web::routes::evaluations::scope_of;
use crate::web::routes::respond::actor;
use crate::web::state::AppState;
use crate::web::views::iso_utc;
use axum::Json;
use axum::extract::{Path, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use bioglove_wire::{
    API_PREFIX, Evaluation, EvaluationList, EvaluationUpload, Placement, Problem, ProblemKind,
    RawLogInfo,
};
use serde::Deserialize;

/// Largest page of `GET /api/v1/evaluations`.
pub const MAX_PAGE_SIZE: u32 = 100;

/// What the API shows for provenance that a record does not have (not uploaded through it).
const UNKNOWN: &str = "unknown";

/// The API's view of a stored evaluation.
pub fn to_wire(e: &evals::Evaluation, x: &Extras) -> Evaluation {
    let mut unmeasured = Vec::new();
    let m: Vec<f64> = Measure::ALL
        .into_iter()
        .map(|k| {
            e.measures[k].unwrap_or_else(|| {
                unmeasured.push(k.field().to_owned());
                0.0
            })
        })
        .collect();
    let upload = EvaluationUpload {
        uuid: e.client_uuid.clone(),
        patient_id: e.patient_id.clone(),
        date_time: x
            .date_time
            .clone()
            .unwrap_or_else(|| iso_utc(e.recorded_at)),
        max_flexion: m[0],
        max_extension: m[1],
        max_pronation: m[2],
        max_supination: m[3],
        max_radial_deviation: m[4],
        max_ulnar_deviation: m[5],
        max_rigidity_improvement: m[6],
        limb: e.limb,
        // Evaluations of before the API did not record it; the thesis's default is the back
        // of the hand.
        sensor_position: if x.sensor_position.as_deref() == Some("palm") {
            Placement::Palm
        } else {
            Placement::Top
        },
        methodology: e.methodology,
        notes: x.notes.clone(),
        algorithm: x.algorithm.clone().unwrap_or_else(|| UNKNOWN.into()),
        client_version: x.client_version.clone().unwrap_or_else(|| UNKNOWN.into()),
        dbs: x.dbs.as_ref().map(|(_, t)| t.clone()),
        quality: e.quality,
    };
    Evaluation {
        upload,
        uploaded_by: e.username.clone(),
        clinician: format!("{} {}", e.first_name, e.last_name)
            .trim()
            .to_owned(),
        institution: e.institution_name.clone(),
        uploaded_at: iso_utc(e.created_at),
        discarded: e.discarded,
        raw_log: x.raw_log.as_ref().map(|(file_name, size, sha)| RawLogInfo {
            bytes: (*size).max(0) as u64,
            sha256: sha.clone(),
            file_name: file_name.clone(),
        }),
        unmeasured,
    }
}

/// One evaluation for the API, whatever its scope (callers check visibility).
async fn load(state: &AppState, id: i64) -> ApiResult<(evals::Evaluation, Evaluation)> {
    let e = evals::get(&state.db, Scope::Everything, id)
        .await?
        .ok_or_else(|| ApiError::not_found("The evaluation was deleted."))?;
    let x = uploads::extras(&state.db, &[id])
        .await?
        .remove(&id)
        .unwrap_or_default();
    let wire = to_wire(&e, &x);
    Ok((e, wire))
}

fn location(uuid: &str) -> HeaderValue {
    HeaderValue::from_str(&format!("{API_PREFIX}/evaluations/{uuid}"))
        .unwrap_or(HeaderValue::from_static("/"))
}

/// Upload a finished evaluation. Retrying with the same `uuid` and the same fields returns the
/// stored record; the same `uuid` with other fields is a conflict.
#[utoipa::path(
    post,
    path = "/api/v1/evaluations",
    tag = "evaluations",
    security(("bearer" = []), ("session" = [])),
    request_body = EvaluationUpload,
    responses(
        (status = 201, description = "Stored; `Location` is its URL", body = Evaluation),
        (status = 200, description = "A retry: this evaluation was stored before with the same fields", body = Evaluation),
        (status = 400, description = "Not JSON, a wrong type or an unknown field", body = Problem, content_type = "application/problem+json"),
        (status = 401, description = "No valid token or session", body = Problem, content_type = "application/problem+json"),
        (status = 403, description = "The account belongs to no institution, or a missing CSRF token with the session", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "This uuid is stored with other fields", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "The body is not application/json", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "A field breaks its rules (see `errors`)", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn create(
    State(state): State<AppState>,
    ClientIp(ip): ClientIp,
    me: ApiUser,
    JsonBody(mut upload): JsonBody<EvaluationUpload>,
) -> ApiResult<Response> {
    upload.validate().map_err(ApiError::validation)?;
    // One UUID, one spelling: retries in another case are the same evaluation.
    upload.uuid = upload.uuid.to_ascii_lowercase();
    if let Some(d) = upload.dbs.as_mut() {
        d.session_uuid = d.session_uuid.to_ascii_lowercase();
    }
    let recorded_at = upload.recorded_at().map_err(ApiError::bad_request)?;
    match uploads::insert(&state.db, me.user.id, &upload, recorded_at).await {
        Ok(Ok(id)) => {
            let (e, wire) = load(&state, id).await?;
            audit::record(
                &state.db,
                &actor(&me.user, ip),
                Action::EvaluationUploaded,
                &format!("evaluation #{id}"),
                &format!(
                    "patient {}, uuid {}, {}, client {}, API",
                    e.patient_id, upload.uuid, upload.algorithm, upload.client_version
                ),
            )
            .await?;
            Ok((
                StatusCode::CREATED,
                [(header::LOCATION, location(&upload.uuid))],
                Json(wire),
            )
                .into_response())
        }
        Ok(Err(id)) => {
            let (e, wire) = load(&state, id).await?;
            if e.user_id == me.user.id && wire.upload == upload {
                return Ok((
                    StatusCode::OK,
                    [(header::LOCATION, location(&upload.uuid))],
                    Json(wire),
                )
                    .into_response());
            }
            Err(ApiError::new(
                ProblemKind::Conflict,
                format!(
                    "An evaluation with uuid {} is stored already with other content. A retry must send the same fields; a new evaluation needs a new uuid.",
                    upload.uuid
                ),
            ))
        }
        Err(UploadError::NoInstitution) => Err(ApiError::new(
            ProblemKind::Forbidden,
            "Your account belongs to no institution, so it cannot store evaluations. Ask your administrator.",
        )),
        Err(UploadError::DbsSession(why)) => {
            Err(ApiError::validation(vec![bioglove_wire::FieldError::new(
                "dbs.session_uuid",
                why,
            )]))
        }
        Err(UploadError::Db(e)) => Err(e.into()),
    }
}

/// The query of `GET /api/v1/evaluations`: the filters of the evaluation pages, by the same
/// names, plus paging.
#[derive(Debug, Default, Deserialize, utoipa::IntoParams)]
#[serde(default, deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct ListQuery {
    /// Patient ID contains (ignoring case).
    pub patient: String,
    /// Recorded on or after this day, `YYYY-MM-DD` (in the `tz` offset).
    pub from: String,
    /// Recorded on or before this day, `YYYY-MM-DD`.
    pub to: String,
    /// `left` or `right`.
    pub limb: String,
    /// `active` or `passive`.
    pub methodology: String,
    /// Maximum flexion at least, degrees.
    pub min_flexion: String,
    /// Maximum extension at least, degrees.
    pub min_extension: String,
    /// Maximum pronation at least, degrees.
    pub min_pronation: String,
    /// Maximum supination at least, degrees.
    pub min_supination: String,
    /// Maximum radial deviation at least, degrees.
    pub min_radial: String,
    /// Maximum ulnar deviation at least, degrees.
    pub min_ulnar: String,
    /// Maximum rigidity improvement at least, percent.
    pub min_rigidity: String,
    /// Clinician's username or name contains.
    pub user: String,
    /// Institution name contains (administrators).
    pub institution: String,
    /// `valid` or `discarded` (administrators; users only ever see valid ones).
    pub status: String,
    /// `1`: only evaluations with a raw log.
    pub raw: String,
    /// The dates' UTC offset as JavaScript's `getTimezoneOffset()` gives it (minutes, UTC − local).
    pub tz: String,
    /// The offset on the `from` day, when it differs from `tz` (daylight saving time).
    pub tz_from: String,
    /// The offset on the `to` day.
    pub tz_to: String,
    /// Page number, from 1.
    pub page: Option<u32>,
    /// Evaluations per page, 1 to 100 (default: the pages' size).
    pub page_size: Option<u32>,
}

impl ListQuery {
    fn min_texts(&self) -> MinTexts {
        let mut min = MinTexts::default();
        for (k, text) in [
            (Measure::Flexion, &self.min_flexion),
            (Measure::Extension, &self.min_extension),
            (Measure::Pronation, &self.min_pronation),
            (Measure::Supination, &self.min_supination),
            (Measure::RadialDeviation, &self.min_radial),
            (Measure::UlnarDeviation, &self.min_ulnar),
            (Measure::RigidityImprovement, &self.min_rigidity),
        ] {
            min[k] = text.clone();
        }
        min
    }

    fn filter_query(&self) -> FilterQuery {
        FilterQuery {
            patient: self.patient.clone(),
            from: self.from.clone(),
            to: self.to.clone(),
            limb: self.limb.clone(),
            methodology: self.methodology.clone(),
            min: self.min_texts(),
            user: self.user.clone(),
            institution: self.institution.clone(),
            status: self.status.clone(),
            raw: self.raw.clone(),
            tz: self.tz.clone(),
            tz_from: self.tz_from.clone(),
            tz_to: self.tz_to.clone(),
            page: String::new(),
        }
    }
}

/// The evaluations the caller may see, newest first, filtered like the evaluation pages.
#[utoipa::path(
    get,
    path = "/api/v1/evaluations",
    tag = "evaluations",
    security(("bearer" = []), ("session" = [])),
    params(ListQuery),
    responses(
        (status = 200, description = "One page", body = EvaluationList),
        (status = 400, description = "A filter or paging value is not valid", body = Problem, content_type = "application/problem+json"),
        (status = 401, description = "No valid token or session", body = Problem, content_type = "application/problem+json"),
        (status = 403, description = "The account belongs to no institution", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn list(
    State(state): State<AppState>,
    me: ApiUser,
    ApiQuery(q): ApiQuery<ListQuery>,
) -> ApiResult<Json<EvaluationList>> {
    let admin = me.user.is_admin;
    // The pages' scopes: the administrators' table shows everything, a user's their
    // institution's valid evaluations.
    let scope = match (admin, me.user.institution_id) {
        (true, _) => Scope::Everything,
        (false, Some(inst)) => Scope::Institution(inst),
        (false, None) => {
            return Err(ApiError::new(
                ProblemKind::Forbidden,
                "Your account belongs to no institution, so it sees no evaluations.",
            ));
        }
    };
    let page = q.page.unwrap_or(1);
    if page == 0 || i64::from(page) > crate::web::forms::MAX_PAGE {
        return Err(ApiError::bad_request(format!(
            "page must be 1 to {}",
            crate::web::forms::MAX_PAGE
        )));
    }
    let size = q
        .page_size
        .unwrap_or(state.settings.page_size.clamp(1, 100) as u32);
    if !(1..=MAX_PAGE_SIZE).contains(&size) {
        return Err(ApiError::bad_request(format!(
            "page_size must be 1 to {MAX_PAGE_SIZE}"
        )));
    }
    let (filter, _, notices) = q.filter_query().parse(admin);
    if !notices.is_empty() {
        return Err(ApiError::bad_request(notices.join(" ")));
    }
    let (rows, total) = evals::list(
        &state.db,
        scope,
        &filter,
        i64::from(size),
        i64::from(page - 1) * i64::from(size),
    )
    .await?;
    let ids: Vec<i64> = rows.iter().map(|e| e.id).collect();
    let mut extras = uploads::extras(&state.db, &ids).await?;
    let items = rows
        .iter()
        .map(|e| to_wire(e, &extras.remove(&e.id).unwrap_or_default()))
        .collect();
    Ok(Json(EvaluationList {
        items,
        page,
        page_size: size,
        total: total.max(0) as u64,
    }))
}

/// The evaluation `uuid` if the caller may see it (the pages' rules); its id and record.
pub async fn visible(
    state: &AppState,
    me: &ApiUser,
    uuid: &str,
) -> ApiResult<(evals::Evaluation, Evaluation)> {
    let not_found =
        || ApiError::not_found(format!("No evaluation with uuid {uuid} is visible to you."));
    let uuid = uuid.to_ascii_lowercase();
    let scope = scope_of(&me.user).ok_or_else(not_found)?;
    let id = uploads::id_by_uuid(&state.db, &uuid)
        .await?
        .ok_or_else(not_found)?;
    evals::get(&state.db, scope, id)
        .await?
        .ok_or_else(not_found)?;
    load(state, id).await
}

/// One evaluation.
#[utoipa::path(
    get,
    path = "/api/v1/evaluations/{uuid}",
    tag = "evaluations",
    security(("bearer" = []), ("session" = [])),
    params(("uuid" = String, Path, description = "The evaluation's uuid")),
    responses(
        (status = 200, description = "The evaluation", body = Evaluation),
        (status = 401, description = "No valid token or session", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such evaluation, or not visible to you", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn get_one(
    State(state): State<AppState>,
    me: ApiUser,
    Path(uuid): Path<String>,
) -> ApiResult<Json<Evaluation>> {
    let (_, wire) = visible(&state, &me, &uuid).await?;
    Ok(Json(wire))
}

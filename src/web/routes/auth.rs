//! Sign in, sign out, create account, forgot password.

use super::see_other;
use crate::db::audit::{self, Action, Actor};
use crate::db::institutions::{self, Institution};
use crate::db::users::{self, CreateUserError, NewUser};
use crate::web::auth::extractors::{MaybeUser, Sess};
use crate::web::auth::sign_in::{self, Outcome, Via};
use crate::web::auth::{session, throttle};
use crate::web::client_ip::ClientIp;
use crate::web::context::Ctx;
use crate::web::error::{AppError, render};
use crate::web::forms::{self, Form, Query};
use crate::web::state::AppState;
use askama::Template;
use axum::Router;
use axum::extract::State;
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use serde::Deserialize;

/// Routes of this area.
pub fn router() -> Router<AppState> {
    Router::new()
        .route("/sign-in", get(sign_in_page).post(sign_in))
        .route("/sign-out", post(sign_out).get(|| async { see_other("/") }))
        .route("/register", get(register_page).post(register))
        .route("/forgot-password", get(forgot))
}

#[derive(Template)]
#[template(path = "auth/sign_in.html")]
struct SignInPage {
    ctx: Ctx,
    username: String,
    error: Option<String>,
    notice: Option<String>,
}

#[derive(Debug, Default, Deserialize)]
struct SignInQuery {
    #[serde(default)]
    signed_out: String,
}

async fn sign_in_page(ctx: Ctx, Query(q): Query<SignInQuery>) -> Response {
    if ctx.user.is_some() {
        return see_other("/");
    }
    let notice = (!q.signed_out.is_empty()).then(|| "You have signed out.".to_owned());
    render(&SignInPage {
        ctx,
        username: String::new(),
        error: None,
        notice,
    })
}

/// Form of the sign-in page (every field as text, see `forms`).
#[derive(Debug, Default, Deserialize)]
pub struct SignInForm {
    #[serde(default)]
    username: String,
    #[serde(default)]
    password: String,
}

fn sign_in_error(ctx: Ctx, username: &str, status: StatusCode, msg: &str) -> Response {
    let mut r = render(&SignInPage {
        ctx,
        username: username.to_owned(),
        error: Some(msg.to_owned()),
        notice: None,
    });
    *r.status_mut() = status;
    r
}

async fn sign_in(
    State(state): State<AppState>,
    ctx: Ctx,
    ClientIp(ip): ClientIp,
    Form(f): Form<SignInForm>,
) -> Result<Response, AppError> {
    let typed = f.username.trim().to_owned();
    if typed.is_empty() || f.password.is_empty() {
        return Ok(sign_in_error(
            ctx,
            &typed,
            StatusCode::UNPROCESSABLE_ENTITY,
            "Enter your username and password.",
        ));
    }
    let invalid = "Invalid username or password";
    let outcome = sign_in::check(&state, &typed, &f.password, &ip, Via::Page).await?;
    // A name longer than any account's is not shown back.
    let typed = if typed.chars().count() > forms::MAX_NAME_CHARS {
        String::new()
    } else {
        typed
    };
    let user = match outcome {
        Outcome::SignedIn(u) => u,
        Outcome::Throttled(refused) => {
            let mut r = sign_in_error(
                ctx,
                &typed,
                StatusCode::TOO_MANY_REQUESTS,
                &refused.message("failed sign-in attempts"),
            );
            r.headers_mut().insert(
                header::RETRY_AFTER,
                HeaderValue::from(refused.retry_after_s),
            );
            return Ok(r);
        }
        Outcome::UnknownUser | Outcome::WrongPassword => {
            return Ok(sign_in_error(
                ctx,
                &typed,
                StatusCode::UNAUTHORIZED,
                invalid,
            ));
        }
        Outcome::Inactive => {
            return Ok(sign_in_error(
                ctx,
                &typed,
                StatusCode::FORBIDDEN,
                "Inactive user: an administrator has to activate this account before you can sign in.",
            ));
        }
        Outcome::OneTimePasswordExpired => {
            return Ok(sign_in_error(
                ctx,
                &typed,
                StatusCode::UNAUTHORIZED,
                "This one-time password has expired. Ask your administrator for a new one.",
            ));
        }
    };
    session::start(&ctx.session, &user).await?;
    sign_in::record_sign_in(&state, &user, &ip, "").await?;
    Ok(see_other(if user.must_change_password {
        "/account/password"
    } else {
        "/"
    }))
}

async fn sign_out(
    State(state): State<AppState>,
    Sess(session): Sess,
    ClientIp(ip): ClientIp,
    MaybeUser(user): MaybeUser,
) -> Result<Response, AppError> {
    if let Some(u) = user {
        let actor = Actor {
            user_id: Some(u.id),
            name: u.username.clone(),
            ip,
        };
        audit::record(
            &state.db,
            &actor,
            Action::SignOut,
            &users::username_key(&u.username),
            "",
        )
        .await?;
    }
    session.flush().await?;
    Ok(see_other("/sign-in?signed_out=1"))
}

#[derive(Template)]
#[template(path = "auth/register.html")]
struct RegisterPage {
    ctx: Ctx,
    institutions: Vec<Institution>,
    form: RegisterForm,
    errors: Vec<String>,
}

#[derive(Template)]
#[template(path = "auth/register_done.html")]
struct RegisterDone {
    ctx: Ctx,
    username: String,
}

/// Form of the create-account page.
#[derive(Clone, Debug, Default, Deserialize)]
pub struct RegisterForm {
    #[serde(default)]
    username: String,
    #[serde(default)]
    first_name: String,
    #[serde(default)]
    last_name: String,
    #[serde(default)]
    institution: String,
    #[serde(default)]
    password: String,
    #[serde(default)]
    password_confirm: String,
}

impl RegisterForm {
    /// True when `id` is the institution chosen in the form (keeps the selection on errors).
    fn is_selected(&self, id: &i64) -> bool {
        forms::id(&self.institution) == Some(*id)
    }
}

async fn register_page(State(state): State<AppState>, ctx: Ctx) -> Result<Response, AppError> {
    let institutions = institutions::list(&state.db).await?;
    Ok(render(&RegisterPage {
        ctx,
        institutions,
        form: RegisterForm::default(),
        errors: vec![],
    }))
}

async fn register(
    State(state): State<AppState>,
    ctx: Ctx,
    ClientIp(ip): ClientIp,
    Form(f): Form<RegisterForm>,
) -> Result<Response, AppError> {
    let institutions = institutions::list(&state.db).await?;
    let mut errors = Vec::new();
    let username = forms::username(&f.username)
        .map_err(|e| errors.push(e))
        .ok();
    let first = forms::name(&f.first_name, "first name")
        .map_err(|e| errors.push(e))
        .ok();
    let last = forms::name(&f.last_name, "last name")
        .map_err(|e| errors.push(e))
        .ok();
    let inst = forms::id(&f.institution).filter(|id| institutions.iter().any(|i| i.id == *id));
    if inst.is_none() {
        errors.push("Choose your institution from the list.".into());
    }
    let owner = crate::password::policy::Owner {
        username: username.as_deref().unwrap_or(f.username.trim()),
        first_name: first.as_deref().unwrap_or(""),
        last_name: last.as_deref().unwrap_or(""),
    };
    if let Err(e) = forms::new_password(&f.password, &f.password_confirm, owner) {
        errors.push(e);
    }
    let fail = |ctx, errors, status| {
        let mut form = f.clone();
        form.password.clear();
        form.password_confirm.clear();
        let mut r = render(&RegisterPage {
            ctx,
            institutions: institutions.clone(),
            form,
            errors,
        });
        *r.status_mut() = status;
        r
    };
    let (Some(username), Some(first), Some(last), Some(inst), true) =
        (username, first, last, inst, errors.is_empty())
    else {
        return Ok(fail(ctx, errors, StatusCode::UNPROCESSABLE_ENTITY));
    };
    // Each try tells whether a username is taken and may cost a hash: a few per address.
    if let Err(refused) = throttle::begin_registration(&state.db, &state.settings, &ip).await? {
        let mut r = fail(
            ctx,
            vec![refused.message("accounts created from your address")],
            StatusCode::TOO_MANY_REQUESTS,
        );
        r.headers_mut().insert(
            header::RETRY_AFTER,
            HeaderValue::from(refused.retry_after_s),
        );
        return Ok(r);
    }
    // The cheap check first: a taken name costs no hash (the insert below still decides).
    if users::find_by_username(&state.db, &username)
        .await?
        .is_some()
    {
        return Ok(fail(
            ctx,
            vec!["Username already exists".into()],
            StatusCode::CONFLICT,
        ));
    }
    let hash = state.passwords.hash(&f.password).await?;
    let new = NewUser {
        username: &username,
        password_hash: &hash,
        first_name: &first,
        last_name: &last,
        institution_id: Some(inst),
        is_admin: false,
        is_active: false,
    };
    match users::create(&state.db, &new).await {
        Ok(id) => {
            let actor = Actor {
                user_id: None,
                name: "-".into(),
                ip,
            };
            let inst_name = institutions
                .iter()
                .find(|i| i.id == inst)
                .map(|i| i.name.as_str())
                .unwrap_or("");
            audit::record(
                &state.db,
                &actor,
                Action::AccountCreated,
                &users::username_key(&username),
                &format!(
                    "user #{id}, self-registered, institution {inst_name}, pending activation"
                ),
            )
            .await?;
            Ok(render(&RegisterDone { ctx, username }))
        }
        Err(CreateUserError::UsernameTaken) => Ok(fail(
            ctx,
            vec!["Username already exists".into()],
            StatusCode::CONFLICT,
        )),
        Err(CreateUserError::Db(e)) => Err(e.into()),
    }
}

#[derive(Template)]
#[template(path = "auth/forgot.html")]
struct ForgotPage {
    ctx: Ctx,
}

async fn forgot(ctx: Ctx) -> impl IntoResponse {
    render(&ForgotPage { ctx })
}

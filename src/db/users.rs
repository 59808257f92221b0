//! User accounts. Usernames are unique ignoring case; new self-registered accounts start inactive.

use super::{Bind, Db, Where, bind_all, flag, is_unique_violation, like_pattern, now_ms};
use sqlx::Row as _;
use sqlx::any::AnyRow;

/// A user account as the application sees it.
#[derive(Clone)]
pub struct User {
    /// Surrogate key.
    pub id: i64,
    /// Sign-in name as typed at creation.
    pub username: String,
    /// The argon2id PHC string.
    pub password_hash: String,
    /// Given name.
    pub first_name: String,
    /// Family name.
    pub last_name: String,
    /// Administrators see every institution and manage accounts.
    pub is_admin: bool,
    /// Only active accounts may sign in.
    pub is_active: bool,
    /// Set by an administrator's password reset: the next page is "change password".
    pub must_change_password: bool,
    /// Sessions remember the epoch they were created in; a bump ends them.
    pub auth_epoch: i64,
    /// The institution the user works for (administrators may have none).
    pub institution_id: Option<i64>,
    /// Its name.
    pub institution_name: Option<String>,
    /// When the account was created (UTC ms).
    pub created_at: i64,
    /// When the password was last set (UTC ms): by the user, at creation or by a reset.
    pub password_changed_at: i64,
}

impl std::fmt::Debug for User {
    // The password hash stays out of logs.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("User")
            .field("id", &self.id)
            .field("username", &self.username)
            .field("is_admin", &self.is_admin)
            .field("is_active", &self.is_active)
            .field("institution_id", &self.institution_id)
            .finish_non_exhaustive()
    }
}

impl<'r> sqlx::FromRow<'r, AnyRow> for User {
    fn from_row(r: &'r AnyRow) -> Result<Self, sqlx::Error> {
        Ok(User {
            id: r.try_get("id")?,
            username: r.try_get("username")?,
            password_hash: r.try_get("password_hash")?,
            first_name: r.try_get("first_name")?,
            last_name: r.try_get("last_name")?,
            is_admin: flag(r, "is_admin")?,
            is_active: flag(r, "is_active")?,
            must_change_password: flag(r, "must_change_password")?,
            auth_epoch: r.try_get("auth_epoch")?,
            institution_id: r.try_get("institution_id")?,
            institution_name: r.try_get("institution_name")?,
            created_at: r.try_get("created_at")?,
            password_changed_at: r.try_get("password_changed_at")?,
        })
    }
}

impl User {
    /// True when the password is a one-time password older than `hours`: it no longer signs in.
    pub fn one_time_password_expired(&self, hours: i64, now_ms: i64) -> bool {
        self.must_change_password && now_ms - self.password_changed_at > hours * 3_600_000
    }

    /// "First Last", or the username when both names are empty.
    pub fn full_name(&self) -> String {
        let n = format!("{} {}", self.first_name, self.last_name);
        let n = n.trim();
        if n.is_empty() {
            self.username.clone()
        } else {
            n.to_owned()
        }
    }
}

const SELECT_USER: &str = "SELECT u.id, u.username, u.password_hash, u.first_name, u.last_name, \
    u.is_admin, u.is_active, u.must_change_password, u.auth_epoch, u.institution_id, \
    i.name AS institution_name, u.created_at, \
    COALESCE(u.password_changed_at, u.created_at) AS password_changed_at \
    FROM users u LEFT JOIN institutions i ON i.id = u.institution_id";

/// The fields of a new account.
#[derive(Clone, Debug)]
pub struct NewUser<'a> {
    /// Sign-in name (already validated).
    pub username: &'a str,
    /// argon2id PHC string.
    pub password_hash: &'a str,
    /// Given name.
    pub first_name: &'a str,
    /// Family name.
    pub last_name: &'a str,
    /// Institution, if any.
    pub institution_id: Option<i64>,
    /// Administrator role.
    pub is_admin: bool,
    /// Active immediately (command line) or pending (self-registration).
    pub is_active: bool,
}

/// Why an account could not be created.
#[derive(Debug, thiserror::Error)]
pub enum CreateUserError {
    /// The username exists already (ignoring case).
    #[error("Username already exists")]
    UsernameTaken,
    /// The database failed.
    #[error(transparent)]
    Db(#[from] sqlx::Error),
}

/// Creates an account and returns its id.
pub async fn create(db: &Db, u: &NewUser<'_>) -> Result<i64, CreateUserError> {
    let row: Result<(i64,), sqlx::Error> = sqlx::query_as(
        "INSERT INTO users (username, password_hash, first_name, last_name, is_admin, is_active, \
         must_change_password, auth_epoch, institution_id, created_at, password_changed_at) \
         VALUES ($1, $2, $3, $4, $5, $6, $7, 0, $8, $9, $9) RETURNING id",
    )
    .bind(u.username)
    .bind(u.password_hash)
    .bind(u.first_name)
    .bind(u.last_name)
    .bind(i64::from(u.is_admin))
    .bind(i64::from(u.is_active))
    .bind(0_i64)
    .bind(u.institution_id)
    .bind(now_ms())
    .fetch_one(db.pool())
    .await;
    match row {
        Ok((id,)) => Ok(id),
        Err(e) if is_unique_violation(&e) => Err(CreateUserError::UsernameTaken),
        Err(e) => Err(e.into()),
    }
}

/// The form of a username that identifies an account: ASCII lower case. Usernames are ASCII
/// (see `web::forms::username`), so this is what `lower()` gives for a stored name on both
/// engines. A typed name is never lowered by the database: PostgreSQL's Unicode `lower()` maps
/// e.g. `İ` to `i`, which would let `admİn` reach `admin` under a different throttling key.
pub fn username_key(username: &str) -> String {
    username.trim().to_ascii_lowercase()
}

/// Looks an account up by username, ignoring ASCII case (see [`username_key`]).
pub async fn find_by_username(db: &Db, username: &str) -> Result<Option<User>, sqlx::Error> {
    // No username has one, and PostgreSQL cannot take a NUL in a parameter.
    if username.contains('\0') {
        return Ok(None);
    }
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "{SELECT_USER} WHERE lower(u.username) = $1"
    )))
    .bind(username_key(username))
    .fetch_optional(db.pool())
    .await
}

/// Looks an account up by id.
pub async fn find_by_id(db: &Db, id: i64) -> Result<Option<User>, sqlx::Error> {
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "{SELECT_USER} WHERE u.id = $1"
    )))
    .bind(id)
    .fetch_optional(db.pool())
    .await
}

/// True when at least one active administrator exists.
pub async fn has_active_admin(db: &Db) -> Result<bool, sqlx::Error> {
    let (n,): (i64,) =
        sqlx::query_as("SELECT COUNT(*) FROM users WHERE is_admin = $1 AND is_active = $2")
            .bind(1_i64)
            .bind(1_i64)
            .fetch_one(db.pool())
            .await?;
    Ok(n > 0)
}

/// Filter of the administrators' user table.
#[derive(Clone, Debug, Default)]
pub struct UserFilter {
    /// Text found in the username, names or institution.
    pub text: Option<String>,
    /// `Some(true)` only active, `Some(false)` only inactive accounts.
    pub active: Option<bool>,
}

/// Users matching `filter`, newest accounts first (pending ones are the ones to act on).
pub async fn list(db: &Db, filter: &UserFilter, limit: i64) -> Result<Vec<User>, sqlx::Error> {
    let mut w = Where::default();
    if let Some(t) = filter.text.as_deref().filter(|t| !t.is_empty()) {
        let p = like_pattern(t);
        w.push(
            "(lower(u.username) LIKE ? ESCAPE '\\' OR lower(u.first_name) LIKE ? ESCAPE '\\' \
             OR lower(u.last_name) LIKE ? ESCAPE '\\' OR lower(COALESCE(i.name, '')) LIKE ? ESCAPE '\\')",
            std::iter::repeat_n(Bind::Text(p), 4),
        );
    }
    if let Some(a) = filter.active {
        w.push("u.is_active = ?", [Bind::Bool(a)]);
    }
    let lim = w.next_placeholder(Bind::Int(limit));
    let sql = format!(
        "{SELECT_USER} {} ORDER BY u.created_at DESC, u.id DESC LIMIT {lim}",
        w.sql()
    );
    bind_all!(sqlx::query_as::<_, User>(sqlx::AssertSqlSafe(sql)), w.binds)
        .fetch_all(db.pool())
        .await
}

/// Activates or deactivates an account. Deactivation bumps the epoch so that every session of the
/// account stops working at its next request. Returns false when no such user exists.
pub async fn set_active(db: &Db, id: i64, active: bool) -> Result<bool, sqlx::Error> {
    let bump = if active { 0 } else { 1 };
    let r =
        sqlx::query("UPDATE users SET is_active = $1, auth_epoch = auth_epoch + $2 WHERE id = $3")
            .bind(i64::from(active))
            .bind(bump as i64)
            .bind(id)
            .execute(db.pool())
            .await?;
    if !active {
        super::sessions::delete_for_user(db, id).await?;
        super::tokens::delete_for_user(db, id).await?;
    }
    Ok(r.rows_affected() > 0)
}

/// Replaces the password hash and bumps the epoch (other sessions end). Returns the new epoch,
/// or `None` when the user does not exist.
pub async fn set_password(
    db: &Db,
    id: i64,
    password_hash: &str,
    must_change: bool,
) -> Result<Option<i64>, sqlx::Error> {
    let row: Option<(i64,)> = sqlx::query_as(
        "UPDATE users SET password_hash = $1, must_change_password = $2, auth_epoch = auth_epoch + 1, \
         password_changed_at = $4 WHERE id = $3 RETURNING auth_epoch",
    )
    .bind(password_hash)
    .bind(i64::from(must_change))
    .bind(id)
    .bind(now_ms())
    .fetch_optional(db.pool())
    .await?;
    // The API's tokens end with the old password (the epoch check would refuse them anyway).
    super::tokens::delete_for_user(db, id).await?;
    Ok(row.map(|r| r.0))
}

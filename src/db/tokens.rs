//! Bearer tokens of the REST API. A token is shown once, at sign-in; only its SHA-256 is kept.
//! It works until it expires, its holder revokes it, or the account's `auth_epoch` moves on
//! (password changed or reset, account disabled: those also delete the account's tokens).

use super::{Db, now_ms};
use base64::Engine as _;
use sha2::{Digest, Sha256};
use sqlx::FromRow;

/// Every token starts with this, so that one pasted somewhere is recognisable.
pub const TOKEN_PREFIX: &str = "bgt_";

/// Longest `User-Agent` kept to name a device.
const MAX_USER_AGENT_CHARS: usize = 200;

/// Lower-case hex SHA-256 of a token, as stored.
pub fn token_hash(token: &str) -> String {
    Sha256::digest(token.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// A new random token: the prefix and 256 random bits, base64url.
fn new_token() -> String {
    let bytes = crate::random::bytes::<32>();
    format!(
        "{TOKEN_PREFIX}{}",
        base64::engine::general_purpose::URL_SAFE_NO_PAD.encode(bytes)
    )
}

/// Who asks for a token, and from where (shown in the list of signed-in devices).
#[derive(Clone, Debug)]
pub struct NewToken<'a> {
    /// The account.
    pub user_id: i64,
    /// The account's epoch now; the token ends when it changes.
    pub auth_epoch: i64,
    /// Lifetime, milliseconds.
    pub lifetime_ms: i64,
    /// The client's `User-Agent`.
    pub user_agent: &'a str,
    /// The client's address.
    pub ip: &'a str,
}

/// Issues a token; returns it (the only time it exists in clear) and its expiry (UTC ms).
pub async fn create(db: &Db, t: &NewToken<'_>) -> Result<(String, i64), sqlx::Error> {
    let now = now_ms();
    let expires = now + t.lifetime_ms;
    let agent: String = t
        .user_agent
        .chars()
        .filter(|c| !c.is_control())
        .take(MAX_USER_AGENT_CHARS)
        .collect();
    // 256 random bits do not collide; the unique index would refuse it if they did.
    let token = new_token();
    sqlx::query(
        "INSERT INTO api_tokens (user_id, token_hash, auth_epoch, created_at, expires_at, \
         last_used_at, user_agent, ip) VALUES ($1, $2, $3, $4, $5, $4, $6, $7)",
    )
    .bind(t.user_id)
    .bind(token_hash(&token))
    .bind(t.auth_epoch)
    .bind(now)
    .bind(expires)
    .bind(agent)
    .bind(t.ip)
    .execute(db.pool())
    .await?;
    Ok((token, expires))
}

/// A stored, unexpired token.
#[derive(Clone, Debug, FromRow)]
pub struct Token {
    /// Key (what the revoke button names).
    pub id: i64,
    /// The account.
    pub user_id: i64,
    /// The account's epoch when the token was issued.
    pub auth_epoch: i64,
    /// Issued (UTC ms).
    pub created_at: i64,
    /// Ends (UTC ms).
    pub expires_at: i64,
    /// Last request made with it (UTC ms, to the minute).
    pub last_used_at: i64,
    /// The client that asked for it.
    pub user_agent: String,
    /// From where.
    pub ip: String,
}

const SELECT_TOKEN: &str = "SELECT id, user_id, auth_epoch, created_at, expires_at, last_used_at, \
    user_agent, ip FROM api_tokens";

/// The unexpired token `token`, if it exists.
pub async fn find(db: &Db, token: &str) -> Result<Option<Token>, sqlx::Error> {
    if !token.starts_with(TOKEN_PREFIX) {
        return Ok(None);
    }
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "{SELECT_TOKEN} WHERE token_hash = $1 AND expires_at > $2"
    )))
    .bind(token_hash(token))
    .bind(now_ms())
    .fetch_optional(db.pool())
    .await
}

/// Notes a use of the token. Callers do it at most once a minute per token, so that reads do not
/// each cost a write.
pub async fn touch(db: &Db, id: i64, at_ms: i64) -> Result<(), sqlx::Error> {
    sqlx::query("UPDATE api_tokens SET last_used_at = $1 WHERE id = $2")
        .bind(at_ms)
        .bind(id)
        .execute(db.pool())
        .await?;
    Ok(())
}

/// The account's working tokens (unexpired, issued in its current epoch), most recently used
/// first: its signed-in devices.
pub async fn list_for_user(db: &Db, user_id: i64) -> Result<Vec<Token>, sqlx::Error> {
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "{SELECT_TOKEN} WHERE user_id = $1 AND expires_at > $2 \
         AND auth_epoch = (SELECT auth_epoch FROM users WHERE id = $1) \
         ORDER BY last_used_at DESC, id DESC"
    )))
    .bind(user_id)
    .bind(now_ms())
    .fetch_all(db.pool())
    .await
}

/// Revokes one of the account's tokens. Returns false when it has no such token.
pub async fn revoke(db: &Db, user_id: i64, id: i64) -> Result<bool, sqlx::Error> {
    let r = sqlx::query("DELETE FROM api_tokens WHERE id = $1 AND user_id = $2")
        .bind(id)
        .bind(user_id)
        .execute(db.pool())
        .await?;
    Ok(r.rows_affected() > 0)
}

/// Revokes every token of an account (disabled, password reset or changed).
pub async fn delete_for_user(db: &Db, user_id: i64) -> Result<u64, sqlx::Error> {
    let r = sqlx::query("DELETE FROM api_tokens WHERE user_id = $1")
        .bind(user_id)
        .execute(db.pool())
        .await?;
    Ok(r.rows_affected())
}

/// Deletes expired tokens; returns how many.
pub async fn delete_expired(db: &Db) -> Result<u64, sqlx::Error> {
    let r = sqlx::query("DELETE FROM api_tokens WHERE expires_at <= $1")
        .bind(now_ms())
        .execute(db.pool())
        .await?;
    Ok(r.rows_affected())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_are_prefixed_random_and_hashed() {
        let a = new_token();
        let b = new_token();
        assert_ne!(a, b);
        assert!(a.starts_with(TOKEN_PREFIX));
        assert_eq!(a.len(), TOKEN_PREFIX.len() + 43);
        assert_eq!(token_hash(&a).len(), 64);
        assert_ne!(token_hash(&a), token_hash(&b));
    }
}

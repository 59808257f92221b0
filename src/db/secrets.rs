//! The `app_secrets` table: keys that every app server on the database shares.

use super::Db;

/// The secret `name`: created at random by the first server that asks, then the same for all.
pub async fn get_or_create(db: &Db, name: &str) -> Result<String, sqlx::Error> {
    sqlx::query(
        "INSERT INTO app_secrets (name, value) VALUES ($1, $2) ON CONFLICT (name) DO NOTHING",
    )
    .bind(name)
    .bind(crate::random::hex::<32>())
    .execute(db.pool())
    .await?;
    let (v,): (String,) = sqlx::query_as("SELECT value FROM app_secrets WHERE name = $1")
        .bind(name)
        .fetch_one(db.pool())
        .await?;
    Ok(v)
}

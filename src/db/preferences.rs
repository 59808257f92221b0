//! Each user's target per movement (the evaluation page's "% of target"); no row means the
//! SPEC §4 defaults.

use super::{Db, now_ms};
use bioglove_core::session::Targets;

/// The user's targets, or `None` when they never changed the defaults.
pub async fn get(db: &Db, user_id: i64) -> Result<Option<Targets>, sqlx::Error> {
    let row: Option<(f64, f64, f64, f64, f64, f64)> = sqlx::query_as(
        "SELECT target_flexion, target_extension, target_pronation, target_supination, \
         target_radial_deviation, target_ulnar_deviation FROM user_preferences WHERE user_id = $1",
    )
    .bind(user_id)
    .fetch_optional(db.pool())
    .await?;
    Ok(row.map(|r| Targets {
        flexion_deg: r.0,
        extension_deg: r.1,
        pronation_deg: r.2,
        supination_deg: r.3,
        radial_deg: r.4,
        ulnar_deg: r.5,
    }))
}

/// Stores the user's targets (validated by the caller).
pub async fn put(db: &Db, user_id: i64, t: &Targets) -> Result<(), sqlx::Error> {
    sqlx::query(
        "INSERT INTO user_preferences (user_id, target_flexion, target_extension, target_pronation, \
         target_supination, target_radial_deviation, target_ulnar_deviation, updated_at) \
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8) \
         ON CONFLICT (user_id) DO UPDATE SET target_flexion = excluded.target_flexion, \
         target_extension = excluded.target_extension, target_pronation = excluded.target_pronation, \
         target_supination = excluded.target_supination, \
         target_radial_deviation = excluded.target_radial_deviation, \
         target_ulnar_deviation = excluded.target_ulnar_deviation, updated_at = excluded.updated_at",
    )
    .bind(user_id)
    .bind(t.flexion_deg)
    .bind(t.extension_deg)
    .bind(t.pronation_deg)
    .bind(t.supination_deg)
    .bind(t.radial_deg)
    .bind(t.ulnar_deg)
    .bind(now_ms())
    .execute(db.pool())
    .await?;
    Ok(())
}

/// Back to the defaults.
pub async fn reset(db: &Db, user_id: i64) -> Result<(), sqlx::Error> {
    sqlx::query("DELETE FROM user_preferences WHERE user_id = $1")
        .bind(user_id)
        .execute(db.pool())
        .await?;
    Ok(())
}

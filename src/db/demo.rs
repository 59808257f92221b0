//! Realistic random evaluations, for `serve --demo` and for the table benchmark.

use super::Db;
use super::evaluations::{INSERT_COLUMNS, INSERT_VALUES, placeholders};
use crate::domain::{Limb, Measure, Measures, Methodology};
use bioglove_sim::rng::SimRng;

/// One generated evaluation (before it is given a user and stored).
#[derive(Clone, Debug)]
pub struct DemoEvaluation {
    /// Random UUID v4 text.
    pub client_uuid: String,
    /// Patient identifier.
    pub patient_id: String,
    /// When (UTC ms).
    pub recorded_at: i64,
    /// The limb evaluated.
    pub limb: Limb,
    /// Active or passive.
    pub methodology: Methodology,
    /// The maxima, rounded to 0.1.
    pub measures: Measures,
}

/// `v` rounded to one decimal, as the tables show it.
pub fn round1(v: f64) -> f64 {
    (v * 10.0).round() / 10.0
}

/// Normal(mean, sd).
fn normal(rng: &mut SimRng, mean: f64, sd: f64) -> f64 {
    mean + sd * rng.normal()
}

/// A plausible evaluation recorded within `span_ms` before `now_ms`. Patients come from a pool
/// of `patients` ids so that the same patient appears several times, as in follow-up visits.
pub fn evaluation(rng: &mut SimRng, now_ms: i64, span_ms: i64, patients: u64) -> DemoEvaluation {
    let patient = rng.below(patients.max(1)) + 1;
    // Mean, spread and ceiling per movement: normal ranges (SPEC §4) lowered for a patient
    // population. Rigidity improvement is drawn apart below.
    let angle = |m: Measure| match m {
        Measure::Flexion => Some((62.0, 14.0, 90.0)),
        Measure::Extension => Some((55.0, 13.0, 85.0)),
        Measure::Pronation => Some((72.0, 12.0, 95.0)),
        Measure::Supination => Some((74.0, 12.0, 95.0)),
        Measure::RadialDeviation => Some((17.0, 5.0, 35.0)),
        Measure::UlnarDeviation => Some((26.0, 7.0, 45.0)),
        Measure::RigidityImprovement => None,
    };
    let mut measures = Measures::default();
    for m in Measure::ALL {
        // Now and then a movement was not measured in a session.
        if let Some((mean, sd, max)) = angle(m)
            && rng.below(20) != 0
        {
            measures[m] = Some(round1(normal(rng, mean, sd).clamp(0.0, max)));
        }
    }
    let passive = rng.below(3) == 0;
    if passive && rng.below(2) == 0 {
        // Rigidity improvement is measured in passive tests during surgery; below 35 % counts as 0.
        let v = normal(rng, 52.0, 15.0).clamp(0.0, 80.0);
        measures[Measure::RigidityImprovement] = Some(if v < 35.0 { 0.0 } else { round1(v) });
    }
    let mut b = [0u8; 16];
    for chunk in b.chunks_mut(8) {
        chunk.copy_from_slice(&rng.next_u64().to_le_bytes());
    }
    DemoEvaluation {
        client_uuid: uuid::Builder::from_random_bytes(b).into_uuid().to_string(),
        patient_id: format!("P-{patient:05}"),
        recorded_at: now_ms - (rng.uniform() * span_ms as f64) as i64,
        limb: if rng.below(2) == 0 {
            Limb::Left
        } else {
            Limb::Right
        },
        methodology: if passive {
            Methodology::Passive
        } else {
            Methodology::Active
        },
        measures,
    }
}

/// Stores many evaluations fast: multi-row inserts inside one transaction per batch.
/// `user_institutions` are (user id, institution id) pairs the evaluations are spread over.
pub async fn bulk_insert(
    db: &Db,
    user_institutions: &[(i64, i64)],
    evaluations: &[DemoEvaluation],
    rng: &mut SimRng,
) -> Result<(), sqlx::Error> {
    if user_institutions.is_empty() {
        return Ok(());
    }
    const BATCH: usize = 400;
    let now = super::now_ms();
    for batch in evaluations.chunks(BATCH) {
        let rows: Vec<String> = (0..batch.len())
            .map(|r| format!("({})", placeholders(r * INSERT_VALUES + 1, INSERT_VALUES)))
            .collect();
        let sql = format!(
            "INSERT INTO evaluations ({}) VALUES {}",
            *INSERT_COLUMNS,
            rows.join(",")
        );
        let mut q = sqlx::query(sqlx::AssertSqlSafe(sql));
        for e in batch {
            let (user, inst) =
                user_institutions[rng.below(user_institutions.len() as u64) as usize];
            q = q
                .bind(e.client_uuid.clone())
                .bind(user)
                .bind(inst)
                .bind(e.patient_id.clone())
                .bind(e.recorded_at)
                .bind(e.limb.as_str())
                .bind(e.methodology.as_str());
            for v in e.measures.values() {
                q = q.bind(*v);
            }
            q = q.bind(0_i64).bind(now);
        }
        let mut tx = db.pool().begin().await?;
        q.execute(&mut *tx).await?;
        tx.commit().await?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_values_stay_in_physiological_ranges() {
        let mut rng = SimRng::new(7);
        for _ in 0..2000 {
            let e = evaluation(&mut rng, 1_000_000_000_000, 86_400_000, 50);
            for (m, v) in e.measures.iter() {
                if let Some(v) = v {
                    let max = if m == Measure::RigidityImprovement {
                        80.0
                    } else {
                        95.0
                    };
                    assert!((0.0..=max).contains(v), "{m:?}: {v}");
                }
            }
            assert!(
                e.recorded_at <= 1_000_000_000_000
                    && e.recorded_at > 1_000_000_000_000 - 86_400_000
            );
            assert!(e.patient_id.starts_with("P-"));
            assert_eq!(e.client_uuid.len(), 36);
        }
    }
}

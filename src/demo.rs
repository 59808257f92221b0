//! `serve --demo`: a demo institution, its accounts and evaluations, some recorded by the
//! virtual glove.

use crate::db::{Db, demo, evaluations, institutions, users};
use crate::domain::{Limb, Methodology};
use crate::password::Passwords;
use bioglove_core::rawlog::{ParseLimits, RawLogReader, keys};
use bioglove_core::session::{EvaluationSession, EvaluationSetup, FinishedEvaluation};
use bioglove_sim::rng::SimRng;
use bioglove_sim::{Scenario, SimConfig};

/// Seeds the demo: an institution, an administrator and two clinicians with fresh random
/// passwords (printed once), and 300 evaluations when the demo institution has none.
pub async fn seed(db: &Db) -> anyhow::Result<()> {
    const INSTITUTION: &str = "Demo Hospital";
    let inst = match institutions::find_by_name(db, INSTITUTION).await? {
        Some(id) => id,
        None => institutions::create(db, INSTITUTION).await?,
    };
    let passwords = Passwords::new(argon2::Params::DEFAULT_M_COST)?;
    let people = [
        ("demo-admin", "Ana", "Costa", true),
        ("demo-clinician", "Rui", "Moreira", false),
        ("demo-surgeon", "Marta", "Lopes", false),
    ];
    let mut ids = Vec::new();
    println!("Demo accounts (passwords are shown only now):");
    for (username, first, last, admin) in people {
        let pw = crate::random::one_time_password();
        let hash = passwords.hash(&pw).await?;
        let id = match users::find_by_username(db, username).await? {
            Some(u) => {
                users::set_password(db, u.id, &hash, false).await?;
                users::set_active(db, u.id, true).await?;
                u.id
            }
            None => {
                let new = users::NewUser {
                    username,
                    password_hash: &hash,
                    first_name: first,
                    last_name: last,
                    institution_id: Some(inst),
                    is_admin: admin,
                    is_active: true,
                };
                users::create(db, &new).await?
            }
        };
        println!(
            "  {:<15} {:<13} password: {pw}",
            username,
            if admin { "administrator" } else { "clinician" }
        );
        if !admin {
            ids.push((id, inst));
        }
    }
    let (existing,): (i64,) =
        sqlx::query_as("SELECT COUNT(*) FROM evaluations WHERE institution_id = $1")
            .bind(inst)
            .fetch_one(db.pool())
            .await?;
    if existing == 0 {
        let mut rng = SimRng::new(u64::from_le_bytes(crate::random::bytes::<8>()));
        let now = crate::db::now_ms();
        let simulated = simulated_evaluations(&ids, &mut rng, now, DEMO_SIMULATED)?;
        let rows: Vec<_> = (simulated.len()..DEMO_EVALUATIONS)
            .map(|_| demo::evaluation(&mut rng, now, 365 * 86_400_000, 60))
            .collect();
        demo::bulk_insert(db, &ids, &rows, &mut rng).await?;
        for e in &simulated {
            evaluations::insert(db, e).await?;
        }
        println!(
            "Seeded {DEMO_EVALUATIONS} demo evaluations, {} of them with a raw log from the virtual glove.",
            simulated.len()
        );
    }
    Ok(())
}

/// Evaluations the demo seeds.
const DEMO_EVALUATIONS: usize = 300;
/// How many of them are recorded by the virtual glove, with raw logs.
const DEMO_SIMULATED: usize = 8;

/// Evaluations recorded by the virtual glove: each runs a library scenario of the simulator, keeps
/// its raw log, and takes its record from replaying that log through the evaluation session the
/// clinic uses, so the numbers and the log agree.
fn simulated_evaluations(
    users: &[(i64, i64)],
    rng: &mut SimRng,
    now_ms: i64,
    count: usize,
) -> anyhow::Result<Vec<evaluations::NewEvaluation>> {
    let scenarios: Vec<Scenario> = Scenario::list()
        .into_iter()
        .filter_map(|i| Scenario::by_name(&i.name).ok())
        .filter(|s| s.name != "rest" && s.duration_s <= 150.0)
        .collect();
    let mut out = Vec::new();
    if scenarios.is_empty() || users.is_empty() {
        return Ok(out);
    }
    for i in 0..count {
        let scenario = &scenarios[i % scenarios.len()];
        let left = rng.below(2) == 0;
        let config = SimConfig {
            seed: rng.next_u64(),
            limb: if left { Limb::Left } else { Limb::Right },
            ..SimConfig::default()
        };
        let sim = bioglove_sim::simulate(scenario, &config)?;
        let raw = sim.raw_log();
        let base = demo::evaluation(rng, now_ms, 365 * 86_400_000, 60);
        let done = replay(&raw, &base.patient_id, base.recorded_at, &base.client_uuid)?;
        let (user, _) = users[rng.below(users.len() as u64) as usize];
        let mut e = evaluations::NewEvaluation::from_record(
            &done.record,
            user,
            Some((done.raw_log_file_name, raw)),
        );
        e.measures = e.measures.map(|v| v.map(demo::round1));
        out.push(e);
    }
    Ok(out)
}

/// Replays a raw log through an evaluation session with the default method and filter, set up
/// for the limb and placement the log names. The finished evaluation is active unless the
/// rigidity improvement was measured (a passive test during surgery); its raw log file name is
/// the thesis's `patientID ddmmyyyy hhmmss` for `started_ms`.
fn replay(
    raw_log: &[u8],
    patient_id: &str,
    started_ms: i64,
    client_uuid: &str,
) -> anyhow::Result<FinishedEvaluation> {
    let reader = RawLogReader::new(raw_log, &ParseLimits::DEFAULT)?;
    let header = reader.header();
    let limb = header.get(keys::LIMB).unwrap_or("right").parse()?;
    let placement = header.get(keys::PLACEMENT).unwrap_or("top").parse()?;
    let setup = EvaluationSetup::new(patient_id, limb, placement);
    let mut session = EvaluationSession::new(setup, started_ms)?;
    // Records and marks (a mounting calibration), in order.
    session.replay_raw_log(raw_log)?;
    let methodology = if session.maxima().rigidity_improvement_percent > 0.0 {
        Methodology::Passive
    } else {
        Methodology::Active
    };
    Ok(session.finish(methodology, client_uuid))
}

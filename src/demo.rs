//! `serve --demo`: a demo institution, its accounts and evaluations, some recorded by the
//! virtual glove.

use crate::db::{Db, demo, evaluations, institutions, users};
use crate::password::Passwords;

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
        let mut rng = demo::Rng::seeded(u64::from_le_bytes(crate::random::bytes::<8>()));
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
/// its raw log, and takes its maxima from replaying that log through the same evaluation session
/// the clinic uses, so the numbers and the log agree.
fn simulated_evaluations(
    users: &[(i64, i64)],
    rng: &mut demo::Rng,
    now_ms: i64,
    count: usize,
) -> anyhow::Result<Vec<evaluations::NewEvaluation>> {
    use bioglove_core::Limb;
    use bioglove_sim::{Scenario, SimConfig};
    let scenarios: Vec<Scenario> = Scenario::list()
        .into_iter()
        .filter_map(|i| Scenario::by_name(&i.name).ok())
        .filter(|s| s.name != "rest" && s.duration_s <= 150.0)
        .collect();
    let mut out = Vec::new();
    if scenarios.is_empty() || users.is_empty() {
        return Ok(out);
    }
    let replay_args = bioglove_tools::replay::ReplayArgs {
        input: Default::default(),
        method: bioglove_core::wrist::AngleMethod::parse("default")?,
        filter: bioglove_core::fusion::FilterConfig::parse("default")?,
        limb: None,
        placement: None,
        rate: 22.0,
        out: Default::default(),
        json: false,
    };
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
        let decoded = bioglove_tools::replay::decode_input(&raw, 22.0)?;
        let m = bioglove_tools::replay::replay(&decoded, &replay_args, &mut std::io::sink())?;
        let base = demo::evaluation(rng, now_ms, 365 * 86_400_000, 60);
        // The thesis's file name: `patientID ddmmyyyy hhmmss`.
        let when = time::OffsetDateTime::from_unix_timestamp(base.recorded_at / 1000)
            .ok()
            .and_then(|t| {
                t.format(time::macros::format_description!(
                    "[day][month][year] [hour][minute][second]"
                ))
                .ok()
            })
            .unwrap_or_default();
        let (user, _) = users[rng.below(users.len() as u64) as usize];
        let finite = |v: f64| v.is_finite().then_some((v * 10.0).round() / 10.0);
        out.push(evaluations::NewEvaluation {
            client_uuid: base.client_uuid,
            user_id: user,
            patient_id: base.patient_id.clone(),
            recorded_at: base.recorded_at,
            limb: if left { "left" } else { "right" }.to_owned(),
            methodology: if m.max_rigidity_improvement > 0.0 {
                "passive"
            } else {
                "active"
            }
            .to_owned(),
            measures: [
                finite(m.max_flexion),
                finite(m.max_extension),
                finite(m.max_pronation),
                finite(m.max_supination),
                finite(m.max_radial_deviation),
                finite(m.max_ulnar_deviation),
                finite(m.max_rigidity_improvement),
            ],
            raw_log: Some((format!("{} {when}", base.patient_id), raw)),
        });
    }
    Ok(out)
}

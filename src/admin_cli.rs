//! The web platform's commands: `serve`, `institution …`, `user …`, `bench table`.

use crate::db::audit::{self, Action, Actor};
use crate::db::{Db, institutions, users};
use crate::web::config::{DEFAULT_DATABASE_URL, Settings};
use crate::web::{Application, forms, password::Passwords};
use anyhow::{Context as _, bail};
use clap::{Args, Subcommand};
use std::io::{BufRead as _, IsTerminal as _};
use std::net::SocketAddr;

/// Where the database is (shared by every command).
#[derive(Debug, Clone, Args)]
pub struct DbArgs {
    /// Database URL: `sqlite://FILE` (created when missing) or `postgres://USER@HOST/DB`.
    #[arg(long, env = "BIOGLOVE_DATABASE_URL", default_value = DEFAULT_DATABASE_URL, hide_env_values = true)]
    pub database_url: String,
}

/// `bioglove serve`.
#[derive(Debug, Clone, Args)]
pub struct ServeArgs {
    /// Address and port to listen on.
    #[arg(long, env = "BIOGLOVE_BIND", default_value = "127.0.0.1:8080")]
    pub bind: SocketAddr,
    #[command(flatten)]
    pub db: DbArgs,
    /// Mark the session cookie Secure and send HSTS (set when users reach the server over HTTPS).
    #[arg(long, env = "BIOGLOVE_SECURE_COOKIES")]
    pub secure_cookies: bool,
    /// Trust the client address in X-Forwarded-For, its last entry (only behind your own reverse
    /// proxy, which appends it).
    #[arg(long, env = "BIOGLOVE_TRUST_PROXY")]
    pub trust_proxy: bool,
    /// Hours of inactivity after which a session ends.
    #[arg(long, env = "BIOGLOVE_SESSION_IDLE_HOURS", default_value_t = 8, value_parser = clap::value_parser!(i64).range(1..=720))]
    pub session_idle_hours: i64,
    /// Hours for which a one-time password from an administrator's reset can sign in.
    #[arg(long, env = "BIOGLOVE_ONE_TIME_PASSWORD_HOURS", default_value_t = 72, value_parser = clap::value_parser!(i64).range(1..=720))]
    pub one_time_password_hours: i64,
    /// Hours for which a bearer token of the REST API (POST /api/v1/sessions) works.
    #[arg(long, env = "BIOGLOVE_API_TOKEN_HOURS", default_value_t = 12, value_parser = clap::value_parser!(i64).range(1..=720))]
    pub api_token_hours: i64,
    /// Seed a demo institution, an administrator and two clinicians with random passwords (printed
    /// once) and a few hundred evaluations.
    #[arg(long)]
    pub demo: bool,
}

/// `bioglove institution …`.
#[derive(Debug, Subcommand)]
pub enum InstitutionCommand {
    /// Add an institution.
    Create {
        /// Its name (unique, ignoring case).
        name: String,
        #[command(flatten)]
        db: DbArgs,
    },
    /// List institutions.
    List {
        #[command(flatten)]
        db: DbArgs,
    },
}

/// `bioglove user …`.
#[derive(Debug, Subcommand)]
pub enum UserCommand {
    /// Create an active account; the password is read from standard input (or asked for on a
    /// terminal).
    Create(UserCreateArgs),
}

/// Arguments of `user create`.
#[derive(Debug, Args)]
pub struct UserCreateArgs {
    /// Sign-in name.
    #[arg(long)]
    pub username: String,
    /// Institution name (must exist; optional for administrators).
    #[arg(long)]
    pub institution: Option<String>,
    /// Given name.
    #[arg(long, default_value = "")]
    pub first_name: String,
    /// Family name.
    #[arg(long, default_value = "")]
    pub last_name: String,
    /// Make the account an administrator.
    #[arg(long)]
    pub admin: bool,
    #[command(flatten)]
    pub db: DbArgs,
}

/// Arguments of `bench table`.
#[derive(Debug, Args)]
pub struct BenchTableArgs {
    /// Evaluations to seed.
    #[arg(long, default_value_t = 100_000)]
    pub rows: usize,
    /// Timed requests per scenario.
    #[arg(long, default_value_t = 200)]
    pub iterations: usize,
    /// Database URL; a fresh SQLite file in a temporary directory when absent. Use an empty
    /// PostgreSQL database: the benchmark adds rows to it.
    #[arg(long)]
    pub database_url: Option<String>,
}

fn runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("cannot start the async runtime")
}

fn init_tracing() {
    let filter = tracing_subscriber::EnvFilter::try_from_env("BIOGLOVE_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt().with_env_filter(filter).try_init();
}

/// Runs `serve`.
pub fn serve(args: ServeArgs) -> anyhow::Result<()> {
    init_tracing();
    runtime()?.block_on(async move {
        let mut settings = Settings::new(args.bind, args.db.database_url.clone());
        settings.secure_cookies = args.secure_cookies;
        settings.trust_proxy = args.trust_proxy;
        settings.session_idle_hours = args.session_idle_hours;
        settings.one_time_password_hours = args.one_time_password_hours;
        settings.api_token_hours = args.api_token_hours;
        let db = Db::connect(&settings.database_url).await?;
        if args.demo {
            crate::demo::seed(&db).await?;
        }
        if !users::has_active_admin(&db).await? {
            eprintln!(
                "No administrator exists yet. Create the first one with:\n  \
                 bioglove institution create \"My Hospital\"\n  \
                 bioglove user create --username admin --admin --institution \"My Hospital\"   (asks for the password)\n\
                 or start once with --demo for a populated demo."
            );
        }
        let app = Application::build_with_db(settings, db).await?;
        eprintln!("BioGlove listening on http://{}:{}", args.bind.ip(), app.port());
        app.run_until_stopped(true).await?;
        Ok(())
    })
}

fn cli_actor() -> Actor {
    Actor {
        user_id: None,
        name: "cli".into(),
        ip: "cli".into(),
    }
}

/// Runs `institution …`.
pub fn institution(cmd: InstitutionCommand) -> anyhow::Result<()> {
    runtime()?.block_on(async move {
        match cmd {
            InstitutionCommand::Create { name, db } => {
                let name = forms::name(&name, "institution name").map_err(anyhow::Error::msg)?;
                let db = Db::connect(&db.database_url).await?;
                let id = institutions::create(&db, &name).await?;
                audit::record(
                    &db,
                    &cli_actor(),
                    Action::InstitutionCreated,
                    &name,
                    &format!("institution #{id}"),
                )
                .await?;
                println!("Institution {name:?} created (id {id}).");
            }
            InstitutionCommand::List { db } => {
                let db = Db::connect(&db.database_url).await?;
                for i in institutions::list(&db).await? {
                    println!("{}\t{}\t{} users", i.id, i.name, i.user_count);
                }
            }
        }
        Ok(())
    })
}

fn read_password() -> anyhow::Result<String> {
    if std::io::stdin().is_terminal() {
        let a = rpassword::prompt_password("Password: ")?;
        let b = rpassword::prompt_password("Repeat password: ")?;
        forms::new_password(&a, &b).map_err(anyhow::Error::msg)?;
        Ok(a)
    } else {
        let mut line = String::new();
        std::io::stdin().lock().read_line(&mut line)?;
        let pw = line.trim_end_matches(['\n', '\r']).to_owned();
        forms::new_password(&pw, &pw).map_err(anyhow::Error::msg)?;
        Ok(pw)
    }
}

/// Runs `user …`.
pub fn user(cmd: UserCommand) -> anyhow::Result<()> {
    let UserCommand::Create(a) = cmd;
    let username = forms::username(&a.username).map_err(anyhow::Error::msg)?;
    let first = if a.first_name.trim().is_empty() {
        String::new()
    } else {
        forms::name(&a.first_name, "first name").map_err(anyhow::Error::msg)?
    };
    let last = if a.last_name.trim().is_empty() {
        String::new()
    } else {
        forms::name(&a.last_name, "last name").map_err(anyhow::Error::msg)?
    };
    if a.institution.is_none() && !a.admin {
        bail!("a clinician needs --institution NAME (only administrators may have none)");
    }
    let password = read_password()?;
    runtime()?.block_on(async move {
        let db = Db::connect(&a.db.database_url).await?;
        let inst = match &a.institution {
            Some(name) => Some(
                institutions::find_by_name(&db, name)
                    .await?
                    .with_context(|| format!("no institution named {name:?}: create it with `bioglove institution create`"))?,
            ),
            None => None,
        };
        let hash = Passwords::new(argon2::Params::DEFAULT_M_COST)?.hash(&password).await?;
        let new = users::NewUser {
            username: &username,
            password_hash: &hash,
            first_name: &first,
            last_name: &last,
            institution_id: inst,
            is_admin: a.admin,
            is_active: true,
        };
        let id = users::create(&db, &new).await?;
        let role = if a.admin { "administrator" } else { "clinician" };
        audit::record(&db, &cli_actor(), Action::AccountCreated, &users::username_key(&username), &format!("user #{id}, {role}, created on the command line")).await?;
        println!("Active {role} account {username:?} created (id {id}).");
        Ok(())
    })
}

/// Runs `bench table`: seeds evaluations and times "filter + render one page" through the real
/// HTTP server, printing p50 and p99 per scenario.
pub fn bench_table(args: BenchTableArgs) -> anyhow::Result<()> {
    runtime()?.block_on(crate::web::bench::run(args))
}

/// Runs `bench upload` (see `bench::upload`).
pub fn bench_upload(args: crate::bench::upload::BenchUploadArgs) -> anyhow::Result<()> {
    runtime()?.block_on(crate::bench::upload::run(args))
}

//! Command line: `bioglove <command>`, and the arguments of the web platform's commands.
use anyhow::Context as _;
use bioglove::config::{
    CONNECTIONS, DEFAULT_API_TOKEN_HOURS, DEFAULT_BIND, DEFAULT_DATABASE_URL,
    DEFAULT_HEADER_READ_TIMEOUT_S, DEFAULT_IDLE_TIMEOUT_S, DEFAULT_MAX_CONNECTIONS,
    DEFAULT_ONE_TIME_PASSWORD_HOURS, DEFAULT_REQUEST_TIMEOUT_S, DEFAULT_SESSION_IDLE_HOURS,
    DEFAULT_SESSION_MAX_HOURS, HOURS, Settings, TIMEOUT_S,
};
use clap::{Args, Parser, Subcommand};
use std::net::SocketAddr;
use std::time::Duration;

/// BioGlove: wrist range-of-motion evaluations from a two-IMU glove.
#[derive(Debug, Parser)]
#[command(name = "bioglove", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the web server.
    Serve(ServeArgs),
    /// Manage institutions.
    Institution {
        #[command(subcommand)]
        cmd: InstitutionCommand,
    },
    /// Manage user accounts.
    User {
        #[command(subcommand)]
        cmd: UserCommand,
    },
    /// Bring a site's data of an older system into the database.
    Import {
        #[command(subcommand)]
        from: ImportCommand,
    },
    /// Benchmarks of the sensing core.
    Bench {
        #[command(subcommand)]
        which: BenchCommand,
    },
    /// The thesis's offline gain study (Madgwick β, Mahony Kp/Ki) on a stream with ground truth.
    Tune(bioglove_tools::tune::TuneArgs),
    /// Re-process a recorded stream or raw log: wrist angles per loop, evaluation maxima.
    Replay(bioglove_tools::replay::ReplayArgs),
    /// Run a scenario of the virtual glove: its wire stream to a file, stdout or a live pty.
    Simulate(bioglove_tools::simulate::SimulateArgs),
    /// Serve the glove on a serial port to the evaluation page, as a WebSocket on loopback.
    Bridge(bioglove::bridge::BridgeArgs),
}

#[derive(Debug, Subcommand)]
enum BenchCommand {
    /// Orientation filters on BROAD trials, scored with the BROAD error metric.
    Broad(bioglove_tools::bench_broad::BenchBroadArgs),
    /// Wrist-angle accuracy of both angle methods on the simulator's scenarios.
    Sim(bioglove_tools::bench_sim::BenchSimArgs),
    /// How fast the wrist's relative heading settles when the field at the hand is disturbed from
    /// the first sample.
    Startup(bioglove_tools::bench_startup::BenchStartupArgs),
    /// Evaluation table of the web platform: filter and render one page, p50/p99.
    Table(BenchTableArgs),
    /// REST API: evaluations with raw logs uploaded by concurrent clients, per second and p50/p99.
    Upload(bioglove::bench::upload::BenchUploadArgs),
    /// Sign-in latency p50/p99 on a quiet server and during a flood of "Create account".
    SigninFlood(bioglove::bench::signin_flood::BenchSigninFloodArgs),
}

/// Parses the command line and runs the chosen command.
pub fn run() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Serve(args) => block_on(bioglove::web::startup::serve(args.settings(), args.demo)),
        Command::Institution {
            cmd: InstitutionCommand::Create { name, db },
        } => block_on(bioglove::accounts::create_institution(
            &db.database_url,
            &name,
        )),
        Command::Institution {
            cmd: InstitutionCommand::List { db },
        } => block_on(bioglove::accounts::list_institutions(&db.database_url)),
        Command::User {
            cmd: UserCommand::Create(a),
        } => {
            // Wrong names are reported before the password is asked for.
            let account = a.account()?;
            let password = bioglove::accounts::read_password(account.owner())?;
            block_on(account.create(&a.db.database_url, &password))
        }
        Command::Import {
            from: ImportCommand::Thesis(a),
        } => block_on(import_thesis(a)),
        Command::Bench {
            which: BenchCommand::Table(a),
        } => block_on(bioglove::bench::table::run(
            a.rows,
            a.iterations,
            a.database_url,
        )),
        Command::Bench {
            which: BenchCommand::Upload(args),
        } => block_on(bioglove::bench::upload::run(args)),
        Command::Bench {
            which: BenchCommand::SigninFlood(args),
        } => block_on(bioglove::bench::signin_flood::run(args)),
        Command::Bench {
            which: BenchCommand::Broad(args),
        } => bioglove_tools::bench_broad::run(&args),
        Command::Bench {
            which: BenchCommand::Sim(args),
        } => bioglove_tools::bench_sim::run(&args),
        Command::Bench {
            which: BenchCommand::Startup(args),
        } => bioglove_tools::bench_startup::run(&args),
        Command::Tune(args) => bioglove_tools::tune::run(&args),
        Command::Replay(args) => bioglove_tools::replay::run(&args),
        Command::Simulate(args) => bioglove_tools::simulate::run(&args),
        Command::Bridge(args) => bioglove::bridge::run(args),
    }
}

/// `import thesis`: prints the report; exits with status 2 when something was skipped, so that a
/// script notices.
async fn import_thesis(a: ImportThesisArgs) -> anyhow::Result<()> {
    let opts = bioglove::import::Options {
        database: a.database,
        logs: a.logs,
        dry_run: a.dry_run,
        utc_offset_min: bioglove::import::parse::utc_offset(&a.utc_offset)
            .map_err(anyhow::Error::msg)?,
    };
    let report = bioglove::import::thesis::run(&a.db.database_url, &opts).await?;
    print!("{report}");
    if !report.problems.is_empty() {
        use std::io::Write as _;
        std::io::stdout().flush()?;
        std::process::exit(2);
    }
    Ok(())
}

/// Runs an async command of the web platform to its end.
fn block_on(command: impl Future<Output = anyhow::Result<()>>) -> anyhow::Result<()> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("cannot start the async runtime")?
        .block_on(command)
}

/// Where the database is (shared by every web platform command).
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
    #[arg(long, env = "BIOGLOVE_BIND", default_value = DEFAULT_BIND)]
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
    #[arg(long, env = "BIOGLOVE_SESSION_IDLE_HOURS", default_value_t = DEFAULT_SESSION_IDLE_HOURS, value_parser = clap::value_parser!(i64).range(HOURS))]
    pub session_idle_hours: i64,
    /// Hours after sign-in at which a session ends however active it is (an evaluation in
    /// progress keeps its data; the page asks to sign in again).
    #[arg(long, env = "BIOGLOVE_SESSION_MAX_HOURS", default_value_t = DEFAULT_SESSION_MAX_HOURS, value_parser = clap::value_parser!(i64).range(HOURS))]
    pub session_max_hours: i64,
    /// Seconds a client has to send a request's headers.
    #[arg(long, env = "BIOGLOVE_HEADER_READ_TIMEOUT_S", default_value_t = DEFAULT_HEADER_READ_TIMEOUT_S, value_parser = clap::value_parser!(u64).range(TIMEOUT_S))]
    pub header_read_timeout_s: u64,
    /// Seconds a connection may stay silent (no request in progress) before it is closed.
    #[arg(long, env = "BIOGLOVE_IDLE_TIMEOUT_S", default_value_t = DEFAULT_IDLE_TIMEOUT_S, value_parser = clap::value_parser!(u64).range(TIMEOUT_S))]
    pub idle_timeout_s: u64,
    /// Longest handling of one request, its body included, in seconds (then 408).
    #[arg(long, env = "BIOGLOVE_REQUEST_TIMEOUT_S", default_value_t = DEFAULT_REQUEST_TIMEOUT_S, value_parser = clap::value_parser!(u64).range(TIMEOUT_S))]
    pub request_timeout_s: u64,
    /// Connections served at once; more wait to be accepted.
    #[arg(long, env = "BIOGLOVE_MAX_CONNECTIONS", default_value_t = DEFAULT_MAX_CONNECTIONS, value_parser = clap::value_parser!(u64).range(CONNECTIONS))]
    pub max_connections: u64,
    /// Hours for which a one-time password from an administrator's reset can sign in.
    #[arg(long, env = "BIOGLOVE_ONE_TIME_PASSWORD_HOURS", default_value_t = DEFAULT_ONE_TIME_PASSWORD_HOURS, value_parser = clap::value_parser!(i64).range(HOURS))]
    pub one_time_password_hours: i64,
    /// Hours for which a bearer token of the REST API (POST /api/v1/sessions) works.
    #[arg(long, env = "BIOGLOVE_API_TOKEN_HOURS", default_value_t = DEFAULT_API_TOKEN_HOURS, value_parser = clap::value_parser!(i64).range(HOURS))]
    pub api_token_hours: i64,
    /// Largest raw log an upload may carry, in bytes (uncompressed and as sent); the default fits
    /// a 6-hour surgery at the glove's rate.
    #[arg(long, env = "BIOGLOVE_MAX_RAW_LOG_BYTES", default_value_t = bioglove_wire::MAX_RAW_LOG_BYTES, value_parser = clap::value_parser!(u64).range(1_000..))]
    pub max_raw_log_bytes: u64,
    /// Seed a demo institution, an administrator and two clinicians with random passwords (printed
    /// once) and a few hundred evaluations.
    #[arg(long)]
    pub demo: bool,
}

impl ServeArgs {
    /// The server's settings: these flags, the defaults of [`Settings::new`] for the rest.
    pub fn settings(&self) -> Settings {
        Settings {
            secure_cookies: self.secure_cookies,
            trust_proxy: self.trust_proxy,
            session_idle_hours: self.session_idle_hours,
            session_max_hours: self.session_max_hours,
            header_read_timeout: Duration::from_secs(self.header_read_timeout_s),
            idle_timeout: Duration::from_secs(self.idle_timeout_s),
            request_timeout: Duration::from_secs(self.request_timeout_s),
            max_connections: usize::try_from(self.max_connections).unwrap_or(usize::MAX),
            one_time_password_hours: self.one_time_password_hours,
            api_token_hours: self.api_token_hours,
            max_raw_log_bytes: self.max_raw_log_bytes,
            ..Settings::new(self.bind, self.db.database_url.clone())
        }
    }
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

impl UserCreateArgs {
    /// The account to create, its names checked.
    pub fn account(&self) -> anyhow::Result<bioglove::accounts::NewAccount> {
        bioglove::accounts::NewAccount::new(
            &self.username,
            self.institution.clone(),
            &self.first_name,
            &self.last_name,
            self.admin,
        )
    }
}

/// `bioglove import …`.
#[derive(Debug, Subcommand)]
pub enum ImportCommand {
    /// The 2018 system (the thesis's app): its SQLite tables and its folder of raw-log files.
    /// Institutions, users (without their MD5 passwords: each needs a one-time password from an
    /// administrator), evaluations with their discarded flag, and each raw log matched to its
    /// evaluation by its file name `patientID ddmmyyyy hhmmss`. A second run imports nothing
    /// twice; damaged rows and logs are reported and skipped (exit status 2).
    Thesis(ImportThesisArgs),
}

/// Arguments of `import thesis`.
#[derive(Debug, Args)]
pub struct ImportThesisArgs {
    /// The old system's SQLite database (opened read-only).
    #[arg(long, value_name = "OLD.db")]
    pub database: std::path::PathBuf,
    /// Its folder of raw logs (`files/`).
    #[arg(long, value_name = "FOLDER")]
    pub logs: Option<std::path::PathBuf>,
    /// Report what would be imported; write nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// The UTC offset of the old system's clock (its times carry no zone), e.g. +01:00.
    #[arg(long, default_value = "+00:00", allow_hyphen_values = true)]
    pub utc_offset: String,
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

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory as _;

    /// Every environment variable that some command's flag reads.
    fn flag_env_vars(cmd: &clap::Command, out: &mut Vec<String>) {
        for arg in cmd.get_arguments() {
            if let Some(env) = arg.get_env() {
                out.push(env.to_string_lossy().into_owned());
            }
        }
        for sub in cmd.get_subcommands() {
            flag_env_vars(sub, out);
        }
    }

    /// The variables set by the `ENV` instructions of a Dockerfile (`ENV A=1 B=2`, `ENV A 1`,
    /// continued over lines with `\`).
    fn dockerfile_env_vars(dockerfile: &str) -> Vec<String> {
        let joined = dockerfile.replace("\\\n", " ");
        let mut vars = Vec::new();
        for line in joined.lines() {
            let mut words = line.split_whitespace();
            if !words.next().is_some_and(|w| w.eq_ignore_ascii_case("ENV")) {
                continue;
            }
            let rest: Vec<&str> = words.collect();
            if rest.first().is_some_and(|w| !w.contains('=')) {
                vars.push(rest[0].to_owned());
            } else {
                vars.extend(
                    rest.iter()
                        .filter_map(|w| w.split_once('='))
                        .map(|(k, _)| k.to_owned()),
                );
            }
        }
        vars
    }

    #[test]
    fn the_dockerfile_sets_only_variables_the_binary_reads() {
        let mut read = vec![bioglove::config::LOG_ENV.to_owned()];
        flag_env_vars(&Cli::command(), &mut read);
        read.sort();
        read.dedup();
        let dockerfile = include_str!("../Dockerfile");
        let set = dockerfile_env_vars(dockerfile);
        assert!(
            set.len() >= 3,
            "the Dockerfile's ENV was not understood: {set:?}"
        );
        for var in &set {
            assert!(
                read.contains(var),
                "the Dockerfile sets {var}, which the binary never reads (it reads {read:?})"
            );
        }
        assert!(
            set.iter().any(|v| v == bioglove::config::LOG_ENV),
            "the image sets its log level"
        );
    }

    #[test]
    fn dockerfile_env_forms_are_understood() {
        let vars = dockerfile_env_vars("FROM x\nENV A=1 \\\n    B=\"two\"\nenv C 3 4\nRUN ENV=x\n");
        assert_eq!(vars, ["A", "B", "C"]);
    }

    #[test]
    fn serve_flags_become_the_settings() {
        let cli = Cli::try_parse_from([
            "bioglove",
            "serve",
            "--bind",
            "0.0.0.0:9000",
            "--trust-proxy",
            "--session-idle-hours",
            "2",
            "--max-raw-log-bytes",
            "5000000",
        ])
        .unwrap();
        let Command::Serve(args) = cli.command else {
            panic!("not serve")
        };
        let s = args.settings();
        assert_eq!(s.bind, "0.0.0.0:9000".parse().unwrap());
        assert!(s.trust_proxy && !s.secure_cookies);
        assert_eq!(s.session_idle_hours, 2);
        assert_eq!(s.one_time_password_hours, DEFAULT_ONE_TIME_PASSWORD_HOURS);
        assert_eq!(s.max_raw_log_bytes, 5_000_000);
        assert!(Cli::try_parse_from(["bioglove", "serve", "--session-idle-hours", "0"]).is_err());
        assert!(Cli::try_parse_from(["bioglove", "serve", "--max-raw-log-bytes", "10"]).is_err());
    }
}

//! `mdle-server`: serves the MDLe behavior bank over HTTP (`serve`, the default),
//! or runs one mission file without a database (`run`).

use clap::{Parser, Subcommand};
use mdle_server::engine::mission::{self, RunOptions};
use mdle_server::engine::{bounds, document, svg};
use mdle_server::logging::{self, LogFormat};
use mdle_server::Config;
use mdle_wire::doc::MissionDoc;
use mdle_wire::limits;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Parser, Debug)]
#[command(
    name = "mdle-server",
    version,
    about = "The MDLe behavior bank service"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    serve: ServeArgs,
    /// Log lines as text or one JSON object per line (on stderr; colour only on a terminal).
    #[arg(long, env = "MDLE_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text, global = true)]
    log_format: LogFormat,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Serve the HTTP API (the default).
    Serve(Box<ServeArgs>),
    /// Run one mission document and print its execution as JSON.
    Run {
        /// The mission document (JSON, or the paper's notation in a `.mdle` file).
        file: PathBuf,
        /// Also draw the trajectory to this SVG file.
        #[arg(long)]
        svg: Option<PathBuf>,
    },
}

#[derive(clap::Args, Debug, Clone)]
struct ServeArgs {
    /// Address to listen on.
    #[arg(long, env = "MDLE_LISTEN", default_value = "127.0.0.1:8080")]
    listen: String,
    /// Database URL: SQLite (`sqlite://mdle.db` is created if missing; `sqlite::memory:` for a
    /// throwaway one) or PostgreSQL (`postgres://user@host/db`, shared by several replicas).
    #[arg(long, env = "DATABASE_URL", default_value = mdle_server::service::DEFAULT_DATABASE_URL)]
    database: String,
    /// Bearer token required for writes (reads stay open).
    #[arg(long, env = "MDLE_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// Concurrent simulations (default: number of cores).
    #[arg(long, env = "MDLE_WORKERS")]
    workers: Option<usize>,
    /// Most skills kept per model and sensor layout; the rest are retired
    /// (docs/bank.md, "A bounded library"). A mission's bank option `library` overrides it.
    #[arg(long, env = "MDLE_SKILL_LIBRARY", default_value_t = limits::DEFAULT_SKILL_LIBRARY,
          value_parser = clap::value_parser!(u32).range(1..=limits::MAX_SKILL_LIBRARY as i64))]
    skill_library: u32,
    /// Missions that may wait for a worker before submissions get 503.
    #[arg(long, env = "MDLE_QUEUE", default_value_t = limits::DEFAULT_QUEUE_CAPACITY)]
    queue: usize,
    /// Wall-clock budget of one simulation, seconds.
    #[arg(long, env = "MDLE_MISSION_DEADLINE", default_value_t = limits::DEFAULT_MISSION_DEADLINE_S)]
    mission_deadline: u64,
    /// Time until a response starts, seconds (then 503 `timeout`).
    #[arg(long, env = "MDLE_REQUEST_TIMEOUT", default_value_t = limits::DEFAULT_REQUEST_TIMEOUT_S as f64)]
    request_timeout: f64,
    /// Longest wait of `?wait=true`, seconds (then 202).
    #[arg(long, env = "MDLE_WAIT_TIMEOUT", default_value_t = limits::DEFAULT_WAIT_TIMEOUT_S as f64)]
    wait_timeout: f64,
    /// Largest request body, bytes (then 413).
    #[arg(long, env = "MDLE_BODY_LIMIT", default_value_t = limits::BODY_LIMIT)]
    body_limit: usize,
    /// Time to receive a whole request body, seconds (then 408 `body_timeout`).
    #[arg(long, env = "MDLE_BODY_TIMEOUT", default_value_t = limits::DEFAULT_BODY_TIMEOUT_S as f64)]
    body_timeout: f64,
    /// Requests in flight before new ones get 503 `overloaded`.
    #[arg(long, env = "MDLE_MAX_IN_FLIGHT", default_value_t = limits::DEFAULT_MAX_IN_FLIGHT)]
    max_in_flight: usize,
    /// Open connections served at once (one more gets 503 `too_many_connections`).
    #[arg(long, env = "MDLE_MAX_CONNECTIONS", default_value_t = limits::DEFAULT_MAX_CONNECTIONS)]
    max_connections: usize,
    /// Time to receive a whole request head once the server waits for one, seconds.
    #[arg(long, env = "MDLE_HEADER_TIMEOUT", default_value_t = limits::DEFAULT_HEADER_TIMEOUT_S as f64)]
    header_timeout: f64,
    /// A connection with no request running and no byte moved this long is closed, seconds.
    #[arg(long, env = "MDLE_IDLE_TIMEOUT", default_value_t = limits::DEFAULT_IDLE_TIMEOUT_S as f64)]
    idle_timeout: f64,
    /// How long the end of a mission is retried when it cannot be stored (a full disk), seconds.
    #[arg(long, env = "MDLE_FINISH_RETRY", default_value_t = limits::DEFAULT_FINISH_RETRY_S as f64)]
    finish_retry: f64,
    /// With PostgreSQL: a replica's lease on a running mission, seconds (a
    /// killed replica's missions run again on another after it expires).
    #[arg(long, env = "MDLE_LEASE", default_value_t = limits::DEFAULT_LEASE_S as f64)]
    lease: f64,
    /// An origin allowed by CORS (repeat, or comma-separated; `*` for any). None: no CORS.
    #[arg(long = "cors-origin", env = "MDLE_CORS_ORIGINS", value_delimiter = ',')]
    cors_origins: Vec<String>,
    /// Every `/v1` read, event stream, picture and web page needs an API key with
    /// the `read` scope (`/healthz`, `/readyz`, `/openapi.yaml` stay public). Needs `--token`.
    #[arg(long, env = "MDLE_PRIVATE", value_parser = clap::builder::BoolishValueParser::new(), default_value_t = false, num_args = 0..=1, default_missing_value = "true")]
    private: bool,
    /// The share of the mission queue one API key may hold (waiting or running),
    /// in (0, 1]; over it, 429 `key_queue_full`.
    #[arg(long, env = "MDLE_KEY_QUEUE_SHARE", default_value_t = mdle_server::service::keys::DEFAULT_KEY_QUEUE_SHARE)]
    key_queue_share: f64,
    /// Retention: delete ended missions older than this many days (a positive
    /// number, fractions allowed). Off by default. Their bank entries stay.
    #[arg(long, env = "MDLE_RETAIN_DAYS", allow_hyphen_values = true)]
    retain_days: Option<String>,
    /// Retention: keep only the newest this many missions (a positive
    /// integer), deleting older ended ones. Off by default. Their bank entries stay.
    #[arg(long, env = "MDLE_RETAIN_MISSIONS", allow_hyphen_values = true)]
    retain_missions: Option<String>,
    /// How often the sweeper applies the retention policy and vacuums after
    /// deletions, seconds.
    #[arg(long, env = "MDLE_SWEEP_INTERVAL", default_value_t = mdle_server::service::upkeep::DEFAULT_SWEEP_INTERVAL_S as f64)]
    sweep_interval: f64,
}

/// The retention policy of `--retain-days` and `--retain-missions`, or what
/// is wrong with them (not a positive number).
fn retention(args: &ServeArgs) -> Result<mdle_server::store::Retention, String> {
    let max_age_s = match &args.retain_days {
        None => None,
        Some(v) => match v.trim().parse::<f64>() {
            Ok(d) if d.is_finite() && d > 0.0 && d * 86_400.0 < 1e15 => Some(d * 86_400.0),
            _ => {
                return Err(format!(
                    "--retain-days must be a positive number of days, got '{v}'"
                ))
            }
        },
    };
    let max_missions = match &args.retain_missions {
        None => None,
        Some(v) => match v.trim().parse::<u64>() {
            Ok(n) if n > 0 && n < i64::MAX as u64 => Some(n),
            _ => {
                return Err(format!(
                    "--retain-missions must be a positive whole number of missions, got '{v}'"
                ))
            }
        },
    };
    Ok(mdle_server::store::Retention {
        max_age_s,
        max_missions,
    })
}

/// Seconds as a duration, at least 1 ms (a bad value is refused by [`seconds_ok`]).
fn secs(v: f64) -> Duration {
    Duration::from_secs_f64(v.clamp(0.001, 1e7))
}

/// The first timeout that is not a positive number of seconds.
fn seconds_ok(args: &ServeArgs) -> Result<(), String> {
    for (name, v) in [
        ("--request-timeout", args.request_timeout),
        ("--wait-timeout", args.wait_timeout),
        ("--body-timeout", args.body_timeout),
        ("--header-timeout", args.header_timeout),
        ("--idle-timeout", args.idle_timeout),
        ("--finish-retry", args.finish_retry),
        ("--lease", args.lease),
        ("--sweep-interval", args.sweep_interval),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(format!(
                "{name} must be a positive number of seconds, got {v}"
            ));
        }
    }
    Ok(())
}

/// `--private` needs the bootstrap token (else no one could make a key), and
/// the key share is a fraction of the queue.
fn keys_ok(args: &ServeArgs) -> Result<(), String> {
    if args.private && args.token.as_deref().unwrap_or("").is_empty() {
        return Err(
            "--private needs --token (MDLE_TOKEN), the admin key that makes the others".into(),
        );
    }
    let share = args.key_queue_share;
    if !(share.is_finite() && share > 0.0 && share <= 1.0) {
        return Err(format!("--key-queue-share must be in (0, 1], got {share}"));
    }
    Ok(())
}

/// mimalloc rather than glibc's malloc: the server allocates per request
/// from many threads, where glibc's arenas and locks cost a fifth of a
/// request's CPU (docs/benchmarks.md, "Service").
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[tokio::main]
async fn main() -> ExitCode {
    let cli = Cli::parse();
    logging::init(cli.log_format, "info,sqlx=warn,tower_http=info");
    match cli.command {
        Some(Command::Run { file, svg }) => run_file(&file, svg.as_deref()),
        Some(Command::Serve(args)) => serve(*args).await,
        None => serve(cli.serve).await,
    }
}

async fn serve(args: ServeArgs) -> ExitCode {
    if let Err(e) = seconds_ok(&args).and_then(|()| keys_ok(&args)) {
        eprintln!("mdle-server: {e}");
        return ExitCode::FAILURE;
    }
    let retention = match retention(&args) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("mdle-server: {e}");
            return ExitCode::FAILURE;
        }
    };
    let defaults = Config::default();
    let mut config = Config {
        database_url: args.database,
        token: args.token.filter(|t| !t.is_empty()),
        queue_capacity: args.queue,
        mission_deadline: std::time::Duration::from_secs(args.mission_deadline.max(1)),
        request_timeout: secs(args.request_timeout),
        wait_timeout: secs(args.wait_timeout),
        body_limit: args.body_limit.max(1),
        body_timeout: secs(args.body_timeout),
        max_in_flight: args.max_in_flight.max(1),
        connections: mdle_server::service::serve::ConnLimits {
            max_connections: args.max_connections.max(1),
            header_timeout: secs(args.header_timeout),
            idle_timeout: secs(args.idle_timeout),
        },
        finish_retry: secs(args.finish_retry),
        lease: secs(args.lease),
        private: args.private,
        key_queue_share: args.key_queue_share,
        retention,
        sweep_interval: secs(args.sweep_interval),
        skill_library: args.skill_library,
        cors_origins: args
            .cors_origins
            .into_iter()
            .map(|o| o.trim().to_string())
            .filter(|o| !o.is_empty())
            .collect(),
        ..defaults
    };
    if let Some(w) = args.workers {
        config.workers = w.max(1);
    }
    let listener = match tokio::net::TcpListener::bind(&args.listen).await {
        Ok(l) => l,
        Err(e) => {
            eprintln!("mdle-server: cannot listen on {}: {e}", args.listen);
            return ExitCode::FAILURE;
        }
    };
    match mdle_server::launch(config, listener, shutdown_signal()).await {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("mdle-server: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Resolves on SIGINT or SIGTERM.
async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {},
        _ = term => {},
    }
}

fn run_file(file: &std::path::Path, svg_out: Option<&std::path::Path>) -> ExitCode {
    let text = match std::fs::read_to_string(file) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("mdle-server: cannot read {}: {e}", file.display());
            return ExitCode::FAILURE;
        }
    };
    // `.mdle`: the paper's notation (docs/notation.md), into the same document.
    let doc: MissionDoc = if file.extension().is_some_and(|e| e == "mdle") {
        match mdle_wire::notation::parse_mission(&text) {
            Ok(d) => d,
            Err(e) => {
                eprintln!("mdle-server: {}: {e}", file.display());
                return ExitCode::FAILURE;
            }
        }
    } else {
        let mut de = serde_json::Deserializer::from_str(&text);
        match serde_path_to_error::deserialize(&mut de) {
            Ok(d) => d,
            Err(e) => {
                eprintln!(
                    "mdle-server: {}: {}: {}",
                    file.display(),
                    e.path(),
                    e.inner()
                );
                return ExitCode::FAILURE;
            }
        }
    };
    let problems = bounds::check_mission(&doc);
    if !problems.is_empty() {
        for p in problems {
            eprintln!(
                "mdle-server: {}: invalid: {}: {}",
                file.display(),
                p.path,
                p.message
            );
        }
        return ExitCode::FAILURE;
    }
    let mission = match document::prepare(&doc, &document::Resolved::default()) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("mdle-server: {}: invalid: {e}", file.display());
            return ExitCode::FAILURE;
        }
    };
    // The same caps as the service, its default wall-clock budget included.
    let mut opts = RunOptions::default();
    opts.caps.deadline = Some(
        std::time::Instant::now()
            + std::time::Duration::from_secs(mdle_wire::limits::DEFAULT_MISSION_DEADLINE_S),
    );
    let execution = mission::simulate(&mission, opts);
    if let Some(out) = svg_out {
        let world = doc
            .world
            .clone()
            .unwrap_or_else(mdle_wire::doc::WorldDoc::empty);
        if let Err(e) = std::fs::write(out, svg::render(&world, &execution, doc.goal.as_ref())) {
            eprintln!("mdle-server: cannot write {}: {e}", out.display());
            return ExitCode::FAILURE;
        }
    }
    match serde_json::to_string_pretty(&execution) {
        Ok(s) => {
            use std::io::Write;
            // A closed pipe (`| head`) is not an error of ours.
            let _ = writeln!(std::io::stdout().lock(), "{s}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("mdle-server: {e}");
            ExitCode::FAILURE
        }
    }
}

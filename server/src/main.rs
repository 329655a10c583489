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
    Serve(ServeArgs),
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
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(format!(
                "{name} must be a positive number of seconds, got {v}"
            ));
        }
    }
    Ok(())
}

#[tokio::main]
async fn main() -> ExitCode {
    let cli = Cli::parse();
    logging::init(cli.log_format, "info,sqlx=warn,tower_http=info");
    match cli.command {
        Some(Command::Run { file, svg }) => run_file(&file, svg.as_deref()),
        Some(Command::Serve(args)) => serve(args).await,
        None => serve(cli.serve).await,
    }
}

async fn serve(args: ServeArgs) -> ExitCode {
    if let Err(e) = seconds_ok(&args) {
        eprintln!("mdle-server: {e}");
        return ExitCode::FAILURE;
    }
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

//! `mdle-server`: serves the MDLe behavior bank over HTTP (`serve`, the default),
//! or runs one mission file without a database (`run`).

use clap::{Parser, Subcommand};
use mdle_server::engine::mission::{self, RunOptions};
use mdle_server::engine::{bounds, document, svg};
use mdle_server::Config;
use mdle_wire::doc::MissionDoc;
use std::path::PathBuf;
use std::process::ExitCode;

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
    /// SQLite database URL (`sqlite://mdle.db` is created if missing; `sqlite::memory:` for a throwaway one).
    #[arg(long, env = "DATABASE_URL", default_value = "sqlite://mdle.db")]
    database: String,
    /// Bearer token required for writes (reads stay open).
    #[arg(long, env = "MDLE_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// Concurrent simulations (default: number of cores).
    #[arg(long, env = "MDLE_WORKERS")]
    workers: Option<usize>,
    /// Missions that may wait for a worker before submissions get 503.
    #[arg(long, env = "MDLE_QUEUE", default_value_t = 64)]
    queue: usize,
    /// Wall-clock budget of one simulation, seconds.
    #[arg(long, env = "MDLE_MISSION_DEADLINE", default_value_t = 60)]
    mission_deadline: u64,
}

#[tokio::main]
async fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "info,sqlx=warn,tower_http=info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    match cli.command {
        Some(Command::Run { file, svg }) => run_file(&file, svg.as_deref()),
        Some(Command::Serve(args)) => serve(args).await,
        None => serve(cli.serve).await,
    }
}

async fn serve(args: ServeArgs) -> ExitCode {
    let mut config = Config {
        database_url: args.database,
        token: args.token.filter(|t| !t.is_empty()),
        queue_capacity: args.queue,
        mission_deadline: std::time::Duration::from_secs(args.mission_deadline.max(1)),
        ..Config::default()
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
        let world = doc.world.clone().unwrap_or(mdle_wire::doc::WorldDoc {
            name: "empty".into(),
            description: None,
            obstacles: Vec::new(),
        });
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

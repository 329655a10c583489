//! `mdle`: the command line of the MDLe behavior bank.
//!
//! ```text
//! mdle submit examples/wander-gamma1.json   # progress bar while it runs, then a summary
//! mdle missions                             # newest first
//! mdle mission 12
//! mdle bank --kind behavior --sort theta
//! mdle bank --model unicycle --near 2.5,0,0.3 --limit 5   # nearest effects first
//! mdle bank show 3
//! mdle replay 3
//! ```
//! `--server URL` (or `MDLE_SERVER`), `--token` (or `MDLE_TOKEN`), `--json` for
//! machine-readable output.

/// `println!` that ends the program quietly when stdout is closed (`mdle bank | head`).
macro_rules! println {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        if writeln!(std::io::stdout(), $($t)*).is_err() {
            std::process::exit(0);
        }
    }};
}

use clap::{Parser, Subcommand};
use futures::StreamExt;
use indicatif::{ProgressBar, ProgressStyle};
use mdle_client::client::{to_pretty, Client, MissionEvent, Submitted};
use mdle_wire::api::{
    effect_distance, BankEntry, BankQuery, BankSort, MissionRecord, MissionResult, MissionStatus,
    ReplayRequest,
};
use mdle_wire::doc::{EntryKind, MissionDoc};
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(name = "mdle", version, about = "Client of the MDLe behavior bank")]
struct Cli {
    /// Base URL of the server.
    #[arg(
        long,
        global = true,
        env = "MDLE_SERVER",
        default_value = "http://127.0.0.1:8080"
    )]
    server: String,
    /// Bearer token for writes.
    #[arg(long, global = true, env = "MDLE_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// Print JSON instead of tables.
    #[arg(long, global = true)]
    json: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Submit a mission document and follow it to its end.
    Submit {
        /// The mission (JSON).
        file: std::path::PathBuf,
        /// Do not wait: print the queued mission and return.
        #[arg(long)]
        no_wait: bool,
        /// Idempotency key (a retry with the same key returns the first submission).
        #[arg(long)]
        idempotency_key: Option<String>,
    },
    /// List missions, newest first.
    Missions {
        /// Only missions of this status.
        #[arg(long)]
        status: Option<String>,
        /// Page size.
        #[arg(long, default_value_t = 50)]
        limit: u32,
    },
    /// Show one mission.
    Mission {
        /// Mission id.
        id: i64,
    },
    /// Browse the behavior bank (`bank show ID` for one entry).
    Bank {
        #[command(subcommand)]
        show: Option<BankCommand>,
        /// `behavior` or `partial_plan`.
        #[arg(long)]
        kind: Option<String>,
        /// Model name (e.g. `unicycle`).
        #[arg(long)]
        model: Option<String>,
        /// `theta` (lowest first) or `created_at` (newest first).
        #[arg(long)]
        sort: Option<String>,
        /// Page size.
        #[arg(long, default_value_t = 50)]
        limit: u32,
        /// `dx,dy,dtheta`: the entries whose effect is nearest, nearest first.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
        near: Option<Vec<f64>>,
        /// With `--near`: only entries within this distance of it.
        #[arg(long)]
        tolerance: Option<f64>,
    },
    /// Replay a bank entry from its source start in its source world.
    Replay {
        /// Bank entry id.
        id: i64,
        /// Start state, comma separated (default: the entry's source start).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        start: Option<Vec<f64>>,
    },
    /// Check that the server answers.
    Health,
}

#[derive(Subcommand, Debug)]
enum BankCommand {
    /// Show one bank entry.
    Show {
        /// Bank entry id.
        id: i64,
    },
}

#[tokio::main]
async fn main() -> ExitCode {
    let cli = Cli::parse();
    let client = Client::new(cli.server.clone()).with_token(cli.token.clone());
    match run(&cli, &client).await {
        Ok(code) => code,
        Err(e) => {
            eprintln!("mdle: {e}");
            if let mdle_client::client::Error::Api { details, .. } = &e {
                if let Some(items) = details.as_array() {
                    for d in items {
                        eprintln!(
                            "  {}: {}",
                            d["path"].as_str().unwrap_or(""),
                            d["message"].as_str().unwrap_or("")
                        );
                    }
                }
            }
            ExitCode::FAILURE
        }
    }
}

type Res<T> = Result<T, mdle_client::client::Error>;

async fn run(cli: &Cli, client: &Client) -> Res<ExitCode> {
    match &cli.command {
        Command::Submit {
            file,
            no_wait,
            idempotency_key,
        } => {
            let text = std::fs::read_to_string(file).map_err(|e| {
                mdle_client::client::Error::Decode(format!("cannot read {}: {e}", file.display()))
            })?;
            let doc: MissionDoc = serde_json::from_str(&text).map_err(|e| {
                mdle_client::client::Error::Decode(format!("{}: {e}", file.display()))
            })?;
            let sub = client
                .submit(&doc, false, idempotency_key.as_deref())
                .await?;
            if *no_wait {
                print_submitted(cli, &sub);
                return Ok(ExitCode::SUCCESS);
            }
            let result = follow(cli, client, sub.id(), doc.max_time).await?;
            if cli.json {
                println!("{}", to_pretty(&result));
            } else {
                print_result(&result);
            }
            Ok(if result.status == MissionStatus::Succeeded {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            })
        }
        Command::Missions { status, limit } => {
            let status = match status {
                Some(s) => Some(MissionStatus::parse(s).ok_or_else(|| {
                    mdle_client::client::Error::Decode(format!("unknown status {s}"))
                })?),
                None => None,
            };
            let page = client.missions(status, Some(*limit), None).await?;
            if cli.json {
                println!("{}", to_pretty(&page));
            } else {
                print_missions(&page.items);
                if let Some(n) = page.next {
                    println!("(more: cursor {n})");
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Mission { id } => {
            let r = client.mission(*id).await?;
            if cli.json {
                println!("{}", to_pretty(&r));
            } else {
                print_result(&r);
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Bank {
            show: Some(BankCommand::Show { id }),
            ..
        } => {
            let e = client.bank_entry(*id).await?;
            if cli.json {
                println!("{}", to_pretty(&e));
            } else {
                print_entry(&e);
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Bank {
            show: None,
            kind,
            model,
            sort,
            limit,
            near,
            tolerance,
        } => {
            let kind = match kind.as_deref() {
                None => None,
                Some("behavior") => Some(EntryKind::Behavior),
                Some("partial_plan") => Some(EntryKind::PartialPlan),
                Some(k) => {
                    return Err(mdle_client::client::Error::Decode(format!(
                        "unknown kind {k} (behavior or partial_plan)"
                    )))
                }
            };
            let sort = match sort.as_deref() {
                None => None,
                Some("theta") => Some(BankSort::Theta),
                Some("created_at") => Some(BankSort::CreatedAt),
                Some(s) => {
                    return Err(mdle_client::client::Error::Decode(format!(
                        "unknown sort {s} (theta or created_at)"
                    )))
                }
            };
            let near = match near.as_deref() {
                None => None,
                Some([dx, dy, dth]) => Some([*dx, *dy, *dth]),
                Some(v) => {
                    return Err(mdle_client::client::Error::Decode(format!(
                        "--near needs three numbers dx,dy,dtheta, got {}",
                        v.len()
                    )))
                }
            };
            let mut q = match near {
                Some([dx, dy, dth]) => BankQuery::near(dx, dy, dth),
                None => BankQuery::default(),
            };
            q.kind = kind;
            q.model = model.clone();
            q.sort = sort;
            q.limit = Some(*limit);
            q.tolerance = *tolerance;
            let page = client.bank(&q).await?;
            if cli.json {
                println!("{}", to_pretty(&page));
            } else if let Some(at) = near {
                print_near(&page.items, at);
            } else {
                print_bank(&page.items);
                if let Some(n) = page.next {
                    println!("(more: cursor {n})");
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Replay { id, start } => {
            let req = ReplayRequest {
                start: start.clone(),
                ..Default::default()
            };
            let sub = client.replay(*id, &req, false).await?;
            let result = follow(cli, client, sub.id(), f64::NAN).await?;
            if cli.json {
                println!("{}", to_pretty(&result));
            } else {
                print_result(&result);
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Health => {
            let h = client.health().await?;
            if cli.json {
                println!("{}", to_pretty(&h));
            } else {
                println!(
                    "{} (version {}), {} queued of {}, {} workers",
                    h.status, h.version, h.queued, h.queue_capacity, h.workers
                );
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// Follows a mission's events with a progress bar until its result arrives.
async fn follow(cli: &Cli, client: &Client, id: i64, max_time: f64) -> Res<MissionResult> {
    let bar = if cli.json {
        ProgressBar::hidden()
    } else {
        let len = if max_time.is_finite() && max_time > 0.0 {
            max_time.ceil() as u64
        } else {
            100
        };
        let bar = ProgressBar::new(len);
        bar.set_style(
            ProgressStyle::with_template(
                "{spinner} mission {prefix} [{bar:40}] t={pos}/{len} s {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        bar.set_prefix(id.to_string());
        bar
    };
    let mut events = client.events(id).await?;
    let mut result = None;
    while let Some(ev) = events.next().await {
        match ev? {
            MissionEvent::Status(s) => bar.set_message(s.status.as_str()),
            MissionEvent::Progress(p) => {
                if p.max_time > 0.0 {
                    bar.set_length(p.max_time.ceil() as u64);
                }
                bar.set_position(p.time.max(0.0) as u64);
            }
            MissionEvent::Node(e) => bar.set_message(format!("{} {} ended", wire(&e.kind), e.name)),
            MissionEvent::Result(r) => {
                bar.set_position(r.final_time.max(0.0) as u64);
                result = Some(*r);
            }
            MissionEvent::End => break,
            MissionEvent::Other { .. } => {}
        }
    }
    bar.finish_and_clear();
    match result {
        Some(r) => Ok(r),
        None => client.mission(id).await,
    }
}

fn print_submitted(cli: &Cli, s: &Submitted) {
    match s {
        Submitted::Finished(r) if cli.json => println!("{}", to_pretty(r)),
        Submitted::Accepted(r) if cli.json => println!("{}", to_pretty(r)),
        Submitted::Finished(r) => print_result(r),
        Submitted::Accepted(r) => print_missions(std::slice::from_ref(r)),
    }
}

/// The wire name of an enum value (`partial_plan`, `not_finished`).
fn wire<T: serde::Serialize>(v: &T) -> String {
    match serde_json::to_value(v) {
        Ok(serde_json::Value::String(s)) => s,
        _ => "?".into(),
    }
}

fn opt<T: serde::Serialize>(v: &Option<T>) -> String {
    match v {
        Some(v) => wire(v),
        None => "-".into(),
    }
}

fn print_missions(items: &[MissionRecord]) {
    println!(
        "{:>6}  {:<10}  {:<12}  {:>10}  {:<28}  NAME",
        "ID", "STATUS", "OUTCOME", "THETA", "CREATED"
    );
    for m in items {
        println!(
            "{:>6}  {:<10}  {:<12}  {:>10}  {:<28}  {}",
            m.id,
            m.status.as_str(),
            opt(&m.outcome),
            m.performance
                .as_ref()
                .map(|p| format!("{:.3}", p.theta))
                .unwrap_or_else(|| "-".into()),
            m.created_at,
            m.name
        );
    }
}

fn print_result(r: &MissionResult) {
    println!("mission {} ({})", r.id, r.name);
    println!("  status   {}", r.status.as_str());
    println!("  outcome  {}", opt(&r.outcome));
    if let Some(m) = &r.message {
        println!("  message  {m}");
    }
    if let Some(p) = &r.performance {
        println!(
            "  T = {:.4} s, |Γ| = {}, τ = {}, Θ = {:.4}, switches {}",
            p.duration, p.length, p.tau, p.theta, p.switches
        );
    }
    println!(
        "  final    t = {:.4}, state {:?}",
        r.final_time, r.final_state
    );
    println!("  events   {}", r.events.len());
    if !r.bank_log.is_empty() {
        println!("  bank log:");
        for l in &r.bank_log {
            println!(
                "    {:<13} {:<24} {:<18} {}",
                wire(&l.kind),
                l.name,
                wire(&l.reason),
                l.entry_id.map(|i| format!("entry {i}")).unwrap_or_default()
            );
        }
    }
}

fn print_bank(items: &[BankEntry]) {
    println!(
        "{:>6}  {:<13}  {:<24}  {:<10}  {:>10}  {:>10}  {:>5}  SOURCE",
        "ID", "KIND", "NAME", "MODEL", "T", "THETA", "SEEN"
    );
    for e in items {
        println!(
            "{:>6}  {:<13}  {:<24}  {:<10}  {:>10.3}  {:>10.3}  {:>5}  mission {}",
            e.id,
            wire(&e.kind),
            e.name,
            e.model,
            e.performance.duration,
            e.performance.theta,
            e.times_seen,
            e.source_mission
        );
    }
}

/// The entries of a `near` query with their effect and its distance.
fn print_near(items: &[BankEntry], at: [f64; 3]) {
    println!(
        "{:>6}  {:<13}  {:<24}  {:>9}  {:>9}  {:>9}  {:>9}  {:>10}  {:>5}",
        "ID", "KIND", "NAME", "DX", "DY", "DTHETA", "DISTANCE", "THETA", "SEEN"
    );
    for e in items {
        let x = &e.effect;
        println!(
            "{:>6}  {:<13}  {:<24}  {:>9.3}  {:>9.3}  {:>9.3}  {:>9.4}  {:>10.3}  {:>5}",
            e.id,
            wire(&e.kind),
            e.name,
            x.dx,
            x.dy,
            x.dtheta,
            effect_distance([x.dx, x.dy, x.dtheta], at),
            e.performance.theta,
            e.times_seen
        );
    }
}

fn print_entry(e: &BankEntry) {
    println!("bank entry {} ({} {})", e.id, wire(&e.kind), e.name);
    println!("  model    {}", e.model);
    println!(
        "  T = {:.4} s, |π| = {}, τ = {}, Θ = {:.4}",
        e.performance.duration, e.performance.length, e.performance.tau, e.performance.theta
    );
    println!(
        "  effect   dx = {:.4}, dy = {:.4}, dθ = {:.4}",
        e.effect.dx, e.effect.dy, e.effect.dtheta
    );
    println!(
        "  seen {} times, used {} times; from mission {} at t = {}",
        e.times_seen, e.times_used, e.source_mission, e.start_time
    );
    println!("  body:\n{}", to_pretty(&e.body));
}

#[cfg(test)]
mod tests {
    use super::{Cli, Command};
    use clap::Parser;

    #[test]
    fn bank_near_takes_three_signed_numbers() {
        let cli = Cli::try_parse_from([
            "mdle",
            "bank",
            "--model",
            "unicycle",
            "--near",
            "2.5,-1,-0.3",
            "--tolerance",
            "0.5",
        ])
        .unwrap();
        match cli.command {
            Command::Bank {
                near, tolerance, ..
            } => {
                assert_eq!(near, Some(vec![2.5, -1.0, -0.3]));
                assert_eq!(tolerance, Some(0.5));
            }
            other => panic!("{other:?}"),
        }
    }
}

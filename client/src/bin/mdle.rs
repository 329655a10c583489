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
//! mdle watch 12                             # follow a running mission's events
//! mdle cancel 12
//! mdle civ 12 wander off                    # a live CIV change
//! mdle svg mission 12 -o m12.svg
//! mdle worlds --all; mdle alphabets show 2
//! mdle analyze unicycle --alphabet forward.json   # which alphabets can steer a model (§6.4)
//! mdle keys create ci --scope submit        # an API key; its secret printed once
//! mdle keys list; mdle keys revoke 3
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

#[path = "../cli/analyze.rs"]
mod analyze_cli;
#[path = "../cli/keys.rs"]
mod keys_cli;
#[path = "../cli/missions.rs"]
mod missions_cli;
#[path = "../cli/notation.rs"]
mod notation_cli;
#[path = "../cli/transfer.rs"]
mod transfer_cli;

use clap::{Parser, Subcommand, ValueEnum};
use futures::StreamExt;
use indicatif::{ProgressBar, ProgressStyle};
use mdle_client::client::{to_pretty, Client, MissionEvent, Submitted};
use mdle_wire::api::{
    effect_distance, BankEntry, BankQuery, BankSort, MissionRecord, MissionResult, MissionStatus,
    Page, ReplayRequest,
};
use mdle_wire::doc::{EntryKind, MissionDoc, ModelDoc, ModelName};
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
    /// Print a document in the other form: JSON as the paper's notation, a
    /// `.mdle` file as JSON (docs/notation.md).
    Fmt {
        /// A mission, alphabet, world or bank body (`.json` or `.mdle`).
        file: std::path::PathBuf,
        /// The form to print, `json` or `mdle` (default: the other one).
        #[arg(long)]
        to: Option<String>,
    },
    /// Submit a mission document and follow it to its end.
    Submit {
        /// The mission (JSON, or the notation in a `.mdle` file).
        file: std::path::PathBuf,
        /// Do not wait: print the queued mission and return.
        #[arg(long)]
        no_wait: bool,
        /// Idempotency key (a retry with the same key returns the first submission).
        #[arg(long)]
        idempotency_key: Option<String>,
    },
    /// List missions, newest first (`missions delete ID...` to delete ended ones).
    Missions {
        #[command(subcommand)]
        action: Option<missions_cli::MissionsCommand>,
        /// Only missions of this status.
        #[arg(long, value_enum)]
        status: Option<StatusArg>,
        #[command(flatten)]
        page: PageArgs,
    },
    /// Show one mission (a one-line summary of its bank log; `--bank-log` for every decision).
    Mission {
        /// Mission id.
        id: i64,
        /// Print every decision of the bank rule (all pages).
        #[arg(long)]
        bank_log: bool,
    },
    /// Follow a mission's events until it ends (or the server shuts down).
    Watch {
        /// Mission id.
        id: i64,
    },
    /// Cancel a queued or running mission.
    Cancel {
        /// Mission id.
        id: i64,
    },
    /// Change a running mission's control interrupt vector entry.
    Civ {
        /// Mission id.
        id: i64,
        /// Behavior name.
        behavior: String,
        /// `on`/`true` enables the behavior, `off`/`false` inhibits it.
        #[arg(value_parser = parse_switch)]
        value: bool,
    },
    /// Draw a mission's or a bank entry's trajectory to an SVG file.
    Svg {
        /// `mission` or `bank`.
        #[arg(value_enum)]
        what: SvgOf,
        /// Its id.
        id: i64,
        /// Output file (default: `mission-ID.svg` or `bank-ID.svg`).
        #[arg(long, short)]
        output: Option<std::path::PathBuf>,
    },
    /// List stored worlds (`worlds show ID` for one).
    Worlds {
        #[command(subcommand)]
        show: Option<ShowCommand>,
        #[command(flatten)]
        page: PageArgs,
    },
    /// List stored alphabets (`alphabets show ID` for one).
    Alphabets {
        #[command(subcommand)]
        show: Option<ShowCommand>,
        #[command(flatten)]
        page: PageArgs,
    },
    /// Browse the behavior bank (`bank show ID` for one entry, `bank export`,
    /// `bank import FILE`).
    Bank {
        #[command(subcommand)]
        show: Option<BankCommand>,
        /// Only entries of this kind.
        #[arg(long, value_enum)]
        kind: Option<KindArg>,
        /// Model name (e.g. `unicycle`).
        #[arg(long)]
        model: Option<String>,
        /// Sort order.
        #[arg(long, value_enum)]
        sort: Option<SortArg>,
        /// `dx,dy,dtheta`: the entries whose effect is nearest, nearest first (one page).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
        near: Option<Vec<f64>>,
        /// With `--near`: only entries within this distance of it.
        #[arg(long)]
        tolerance: Option<f64>,
        #[command(flatten)]
        page: PageArgs,
    },
    /// Replay a bank entry from its source start in its source world.
    Replay {
        /// Bank entry id.
        id: i64,
        /// Start state, comma separated (default: the entry's source start).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        start: Option<Vec<f64>>,
    },
    /// Which alphabets can steer a model: the rank of its control Lie algebra,
    /// the simple alphabet of Prop. 6.4.1, and an alphabet's own rank (docs/controllability.md).
    Analyze {
        /// `unicycle`, `point2d`, or a JSON file: a model, `{"model": …}` or a mission.
        model: std::path::PathBuf,
        /// An alphabet document for the model.
        #[arg(long)]
        alphabet: Option<std::path::PathBuf>,
        /// The state, comma separated (default: the least rank over the sample states).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        at: Option<Vec<f64>>,
    },
    /// Check that the server answers.
    Health,
    /// API keys (admin): `keys create NAME --scope submit`, `keys list`, `keys revoke ID`.
    Keys {
        #[command(subcommand)]
        command: keys_cli::KeysCommand,
    },
}

/// Paging of a listing.
#[derive(clap::Args, Debug, Clone)]
struct PageArgs {
    /// Page size (1 to 500).
    #[arg(long, default_value_t = mdle_wire::limits::DEFAULT_PAGE)]
    limit: u32,
    /// Start at this cursor (the `more: cursor …` of the previous page).
    #[arg(long)]
    cursor: Option<String>,
    /// Every page, not only the first.
    #[arg(long, conflicts_with = "cursor")]
    all: bool,
}

#[derive(Subcommand, Debug)]
enum ShowCommand {
    /// Show one by id.
    Show {
        /// Its id.
        id: i64,
    },
}

#[derive(Subcommand, Debug)]
enum BankCommand {
    /// Show one entry by id.
    Show {
        /// Bank entry id.
        id: i64,
        /// Print the entry's program in the paper's notation (`Accept: text/x-mdle`).
        #[arg(long)]
        notation: bool,
    },
    /// Write the bank (filtered as `mdle bank`) to stdout as JSON Lines.
    Export {
        /// Only entries of this kind.
        #[arg(long, value_enum)]
        kind: Option<KindArg>,
        /// Model name (e.g. `unicycle`).
        #[arg(long)]
        model: Option<String>,
        /// Only entries whose source used this stored alphabet.
        #[arg(long)]
        alphabet_id: Option<i64>,
        /// Only entries whose source ran in this stored world.
        #[arg(long)]
        world_id: Option<i64>,
    },
    /// Import a file written by `mdle bank export` (merged by canonical key).
    Import {
        /// The JSON Lines file.
        file: std::path::PathBuf,
    },
    /// The skills whose situation is nearest (docs/bank.md, "Retrieval by
    /// situation"): `--layout ring:16:6 --situation b,g,r0,...,r15`.
    Skills {
        /// The ring's layout, `ring:<count>:<max_range>`.
        #[arg(long)]
        layout: String,
        /// `goal_bearing,goal_distance,r0,...`: bearing (rad), distance, readings.
        #[arg(long, allow_hyphen_values = true)]
        situation: String,
        /// Model name (e.g. `unicycle`).
        #[arg(long)]
        model: Option<String>,
        /// Only skills within this distance.
        #[arg(long)]
        tolerance: Option<f64>,
        /// Most skills listed.
        #[arg(long, default_value_t = 10)]
        limit: u32,
    },
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum StatusArg {
    Queued,
    Running,
    Succeeded,
    Failed,
    Cancelled,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum KindArg {
    Behavior,
    PartialPlan,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum SortArg {
    /// Lowest Θ first.
    Theta,
    /// Newest first.
    CreatedAt,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum SvgOf {
    Mission,
    Bank,
}

impl From<StatusArg> for MissionStatus {
    fn from(s: StatusArg) -> MissionStatus {
        match s {
            StatusArg::Queued => MissionStatus::Queued,
            StatusArg::Running => MissionStatus::Running,
            StatusArg::Succeeded => MissionStatus::Succeeded,
            StatusArg::Failed => MissionStatus::Failed,
            StatusArg::Cancelled => MissionStatus::Cancelled,
        }
    }
}

impl From<KindArg> for EntryKind {
    fn from(k: KindArg) -> EntryKind {
        match k {
            KindArg::Behavior => EntryKind::Behavior,
            KindArg::PartialPlan => EntryKind::PartialPlan,
        }
    }
}

impl From<SortArg> for BankSort {
    fn from(s: SortArg) -> BankSort {
        match s {
            SortArg::Theta => BankSort::Theta,
            SortArg::CreatedAt => BankSort::CreatedAt,
        }
    }
}

fn parse_switch(v: &str) -> Result<bool, String> {
    match v.to_ascii_lowercase().as_str() {
        "on" | "true" | "1" | "enable" => Ok(true),
        "off" | "false" | "0" | "inhibit" => Ok(false),
        _ => Err(format!("expected on or off, got `{v}`")),
    }
}

/// Most pages `--all` reads (500 items each at most).
const MAX_PAGES: usize = 10_000;

/// What the CLI reports: a client error, or a problem of its own in words.
#[derive(Debug, thiserror::Error)]
enum CliError {
    #[error(transparent)]
    Client(#[from] mdle_client::client::Error),
    #[error("{0}")]
    Local(String),
}

#[tokio::main]
async fn main() -> ExitCode {
    let cli = Cli::parse();
    let client = Client::new(cli.server.clone()).with_token(cli.token.clone());
    match run(&cli, &client).await {
        Ok(code) => code,
        Err(e) => {
            report(&e);
            ExitCode::FAILURE
        }
    }
}

/// Prints an error once: a 422 as its code and then field by field.
fn report(e: &CliError) {
    if let CliError::Client(mdle_client::client::Error::Api {
        status,
        code,
        details,
        ..
    }) = e
    {
        if let Some(items) = details.as_array().filter(|a| !a.is_empty()) {
            eprintln!("mdle: {status} {code}:");
            for d in items {
                let path = d["path"].as_str().unwrap_or("");
                let message = d["message"].as_str().unwrap_or("");
                if path.is_empty() {
                    eprintln!("  {message}");
                } else {
                    eprintln!("  {path}: {message}");
                }
            }
            return;
        }
    }
    eprintln!("mdle: {e}");
}

type Res<T> = Result<T, CliError>;

/// Reads every page (bounded by [`MAX_PAGES`]) or the one asked for.
async fn pages<T, F, Fut>(page: &PageArgs, mut fetch: F) -> Res<Page<T>>
where
    F: FnMut(Option<String>) -> Fut,
    Fut: std::future::Future<Output = Result<Page<T>, mdle_client::client::Error>>,
{
    let mut out = fetch(page.cursor.clone()).await?;
    if page.all {
        for _ in 0..MAX_PAGES {
            let Some(next) = out.next.take() else { break };
            let more = fetch(Some(next)).await?;
            out.items.extend(more.items);
            out.next = more.next;
        }
    }
    Ok(out)
}

/// Runs one subcommand (each in its own function below).
async fn run(cli: &Cli, client: &Client) -> Res<ExitCode> {
    match &cli.command {
        Command::Submit {
            file,
            no_wait,
            idempotency_key,
        } => submit(cli, client, file, *no_wait, idempotency_key.as_deref()).await,
        Command::Missions {
            action: Some(command),
            ..
        } => {
            missions_cli::run(client, command).await?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Missions {
            action: None,
            status,
            page,
        } => missions(cli, client, *status, page).await,
        Command::Mission { id, bank_log } => mission(cli, client, *id, *bank_log).await,
        Command::Watch { id } => {
            let r = follow(cli, client, *id, f64::NAN).await?;
            show(cli, &r, print_result);
            Ok(ExitCode::SUCCESS)
        }
        Command::Cancel { id } => {
            let a = client.cancel(*id).await?;
            show(cli, &a, |a| {
                println!("mission {}: {} ({})", a.id, a.status.as_str(), a.message)
            });
            Ok(ExitCode::SUCCESS)
        }
        Command::Civ {
            id,
            behavior,
            value,
        } => {
            let r = client.civ(*id, behavior, *value).await?;
            show(cli, &r, |r| {
                let v = if *value { "enabled" } else { "inhibited" };
                println!("mission {}: behavior {behavior} {v}", r.id);
            });
            Ok(ExitCode::SUCCESS)
        }
        Command::Svg { what, id, output } => svg(client, *what, *id, output.as_deref()).await,
        Command::Worlds {
            show: Some(ShowCommand::Show { id }),
            ..
        } => {
            println!("{}", to_pretty(&client.world(*id).await?));
            Ok(ExitCode::SUCCESS)
        }
        Command::Worlds { show: None, page } => worlds(cli, client, page).await,
        Command::Alphabets {
            show: Some(ShowCommand::Show { id }),
            ..
        } => {
            println!("{}", to_pretty(&client.alphabet(*id).await?));
            Ok(ExitCode::SUCCESS)
        }
        Command::Alphabets { show: None, page } => alphabets(cli, client, page).await,
        Command::Fmt { file, to } => fmt(file, to.as_deref()),
        Command::Bank {
            show: Some(command),
            ..
        } => bank_command(cli, client, command).await,
        Command::Bank {
            show: None,
            kind,
            model,
            sort,
            page,
            near,
            tolerance,
        } => {
            let filters = BankFilters {
                kind: *kind,
                model: model.clone(),
                sort: *sort,
                near: near.as_deref(),
                tolerance: *tolerance,
            };
            bank(cli, client, filters, page).await
        }
        Command::Replay { id, start } => {
            let req = ReplayRequest {
                start: start.clone(),
                ..Default::default()
            };
            let sub = client.replay(*id, &req, false).await?;
            let result = follow(cli, client, sub.id(), f64::NAN).await?;
            show(cli, &result, print_result);
            Ok(ExitCode::SUCCESS)
        }
        Command::Analyze {
            model,
            alphabet,
            at,
        } => {
            let req = analyze_cli::request(model, alphabet.as_deref(), at.clone())
                .map_err(CliError::Local)?;
            let a = client.analyze_model(&req).await?;
            show(cli, &a, analyze_cli::print);
            Ok(ExitCode::SUCCESS)
        }
        Command::Keys { command } => {
            let shown = keys_cli::run(client, command).await?;
            keys_cli::print(&shown, cli.json);
            Ok(ExitCode::SUCCESS)
        }
        Command::Health => {
            let h = client.health().await?;
            show(cli, &h, |h| {
                println!(
                    "{} (version {}), {} queued of {}, {} workers",
                    h.status, h.version, h.queued, h.queue_capacity, h.workers
                )
            });
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// Prints `v` as JSON with `--json`, else for a person.
fn show<T: serde::Serialize>(cli: &Cli, v: &T, human: impl FnOnce(&T)) {
    if cli.json {
        println!("{}", to_pretty(v));
    } else {
        human(v);
    }
}

/// `mdle submit FILE`: submits a mission (JSON or notation) and, unless
/// `--no-wait`, follows it to its end.
async fn submit(
    cli: &Cli,
    client: &Client,
    file: &std::path::Path,
    no_wait: bool,
    idempotency_key: Option<&str>,
) -> Res<ExitCode> {
    let text = std::fs::read_to_string(file)
        .map_err(|e| CliError::Local(format!("cannot read {}: {e}", file.display())))?;
    let doc: MissionDoc = if notation_cli::is_notation(file) {
        notation_cli::read_mission(file).map_err(CliError::Local)?
    } else {
        serde_json::from_str(&text).map_err(|e| {
            CliError::Local(format!("{} is not a mission document: {e}", file.display()))
        })?
    };
    let sub = client.submit(&doc, false, idempotency_key).await?;
    if no_wait {
        print_submitted(cli, &sub);
        return Ok(ExitCode::SUCCESS);
    }
    let result = follow(cli, client, sub.id(), doc.max_time).await?;
    show(cli, &result, print_result);
    Ok(if result.status == MissionStatus::Succeeded {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// `mdle missions`: lists missions, optionally of one status.
async fn missions(
    cli: &Cli,
    client: &Client,
    status: Option<StatusArg>,
    page: &PageArgs,
) -> Res<ExitCode> {
    let status = status.map(MissionStatus::from);
    let p = pages(page, |c| async move {
        client
            .missions(status, Some(page.limit), c.as_deref())
            .await
    })
    .await?;
    show(cli, &p, |p| {
        print_missions(&p.items);
        more(&p.next);
    });
    Ok(ExitCode::SUCCESS)
}

/// `mdle mission ID`: one mission's result (with `--bank-log`, every decision).
async fn mission(cli: &Cli, client: &Client, id: i64, bank_log: bool) -> Res<ExitCode> {
    let r = client.mission(id).await?;
    let mut log = r.bank_log.clone();
    if bank_log {
        let mut next = r.bank_log_next.clone();
        for _ in 0..MAX_PAGES {
            let Some(c) = next.take() else { break };
            let p = client.bank_log(id, Some(500), Some(&c)).await?;
            log.extend(p.items);
            next = p.next;
        }
    }
    show(cli, &r, |r| {
        print_result(r);
        if bank_log {
            print_bank_log(&log);
        } else if !r.bank_summary.is_empty() {
            println!("  (every decision: mdle mission {id} --bank-log)");
        }
    });
    Ok(ExitCode::SUCCESS)
}

/// `mdle svg mission|bank ID`: writes the picture to a file.
async fn svg(
    client: &Client,
    what: SvgOf,
    id: i64,
    output: Option<&std::path::Path>,
) -> Res<ExitCode> {
    let (svg, name) = match what {
        SvgOf::Mission => (client.mission_svg(id).await?, format!("mission-{id}.svg")),
        SvgOf::Bank => (client.bank_svg(id).await?, format!("bank-{id}.svg")),
    };
    let out = output.map_or_else(|| name.into(), std::path::Path::to_path_buf);
    std::fs::write(&out, svg)
        .map_err(|e| CliError::Local(format!("cannot write {}: {e}", out.display())))?;
    println!("{}", out.display());
    Ok(ExitCode::SUCCESS)
}

/// `mdle worlds`: lists stored worlds.
async fn worlds(cli: &Cli, client: &Client, page: &PageArgs) -> Res<ExitCode> {
    let p = pages(page, |c| async move {
        client.worlds(Some(page.limit), c.as_deref()).await
    })
    .await?;
    show(cli, &p, |p| {
        println!("{:>6}  {:<28}  {:>9}  NAME", "ID", "CREATED", "OBSTACLES");
        for w in &p.items {
            println!(
                "{:>6}  {:<28}  {:>9}  {}",
                w.id,
                w.created_at,
                w.document.obstacles.len(),
                w.name
            );
        }
        more(&p.next);
    });
    Ok(ExitCode::SUCCESS)
}

/// `mdle alphabets`: lists stored alphabets.
async fn alphabets(cli: &Cli, client: &Client, page: &PageArgs) -> Res<ExitCode> {
    let p = pages(page, |c| async move {
        client.alphabets(Some(page.limit), c.as_deref()).await
    })
    .await?;
    show(cli, &p, |p| {
        println!("{:>6}  {:<28}  {:>5}  NAME", "ID", "CREATED", "ATOMS");
        for a in &p.items {
            println!(
                "{:>6}  {:<28}  {:>5}  {}",
                a.id,
                a.created_at,
                a.document.atoms.len(),
                a.name
            );
        }
        more(&p.next);
    });
    Ok(ExitCode::SUCCESS)
}

/// `mdle fmt FILE [--to json|mdle]`: converts between JSON and the notation.
fn fmt(file: &std::path::Path, to: Option<&str>) -> Res<ExitCode> {
    let to = match to {
        None => None,
        Some(t) => Some(
            notation_cli::Form::parse(t)
                .ok_or_else(|| CliError::Local(format!("unknown form {t} (json or mdle)")))?,
        ),
    };
    let out = notation_cli::fmt(file, to).map_err(CliError::Local)?;
    print!("{out}");
    Ok(ExitCode::SUCCESS)
}

/// `mdle bank show|export|import`.
async fn bank_command(cli: &Cli, client: &Client, command: &BankCommand) -> Res<ExitCode> {
    match command {
        BankCommand::Export {
            kind,
            model,
            alphabet_id,
            world_id,
        } => {
            let q = mdle_wire::transfer::ExportQuery {
                kind: kind.map(EntryKind::from),
                model: model.clone(),
                alphabet_id: *alphabet_id,
                world_id: *world_id,
            };
            transfer_cli::export(client, &q).await?;
            Ok(ExitCode::SUCCESS)
        }
        BankCommand::Import { file } => {
            let r = transfer_cli::import(client, file, cli.json).await?;
            show(cli, &r, transfer_cli::print_report);
            Ok(if r.failed == 0 {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            })
        }
        BankCommand::Skills {
            layout,
            situation,
            model,
            tolerance,
            limit,
        } => {
            let s = mdle_wire::skill::parse_query(layout, situation).map_err(CliError::Local)?;
            let items = client
                .bank_situation(model.as_deref(), &s, *tolerance, Some(*limit))
                .await?;
            show(cli, &items, |items| {
                for e in items {
                    let d = e
                        .situation
                        .as_ref()
                        .map_or(f64::NAN, |o| mdle_wire::skill::distance(&s, o));
                    let gain = e.gain.map_or("-".to_string(), |g| format!("{g:.1}"));
                    println!(
                        "{:>6}  {:<28} distance {d:.3}  Θ {:.1}  used {}  gain {gain}",
                        e.id, e.name, e.core.performance.theta, e.times_used
                    );
                }
            });
            Ok(ExitCode::SUCCESS)
        }
        BankCommand::Show { id, notation: true } => {
            print!("{}", client.bank_entry_notation(*id).await?);
            Ok(ExitCode::SUCCESS)
        }
        BankCommand::Show { id, .. } => {
            let e = client.bank_entry(*id).await?;
            show(cli, &e, print_entry);
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// The filters of `mdle bank`.
struct BankFilters<'a> {
    kind: Option<KindArg>,
    model: Option<String>,
    sort: Option<SortArg>,
    near: Option<&'a [f64]>,
    tolerance: Option<f64>,
}

/// `mdle bank`: browses the bank (with `--near`, the nearest entries, one page).
async fn bank(cli: &Cli, client: &Client, f: BankFilters<'_>, page: &PageArgs) -> Res<ExitCode> {
    let near = match f.near {
        None => None,
        Some([dx, dy, dth]) => Some([*dx, *dy, *dth]),
        Some(v) => {
            return Err(CliError::Local(format!(
                "--near needs three numbers dx,dy,dtheta, got {}",
                v.len()
            )))
        }
    };
    let mut q = match near {
        Some([dx, dy, dth]) => BankQuery::near(dx, dy, dth),
        None => BankQuery::default(),
    };
    q.kind = f.kind.map(EntryKind::from);
    q.model = f.model;
    q.sort = f.sort.map(BankSort::from);
    q.limit = Some(page.limit);
    q.tolerance = f.tolerance;
    if let Some(at) = near {
        // One page, nearest first.
        let p = client.bank(&q).await?;
        show(cli, &p, |p| print_near(&p.items, at));
        return Ok(ExitCode::SUCCESS);
    }
    let p = pages(page, |c| {
        let q = BankQuery {
            cursor: c,
            ..q.clone()
        };
        async move { client.bank(&q).await }
    })
    .await?;
    show(cli, &p, |p| {
        print_bank(&p.items);
        more(&p.next);
    });
    Ok(ExitCode::SUCCESS)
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
    // A mission with `machines`: each machine's atom running now, in order of appearance.
    let mut machines: Vec<(String, String)> = Vec::new();
    while let Some(ev) = events.next().await {
        match ev? {
            MissionEvent::Status(s) => bar.set_message(s.status.as_str()),
            MissionEvent::Progress(p) => {
                if p.max_time > 0.0 {
                    bar.set_length(p.max_time.ceil() as u64);
                }
                bar.set_position(p.time.max(0.0) as u64);
                if let Some(m) = &p.machine {
                    match machines.iter_mut().find(|(n, _)| n == m) {
                        Some(slot) => slot.1 = p.atom.clone(),
                        None => machines.push((m.clone(), p.atom.clone())),
                    }
                    let line: Vec<String> =
                        machines.iter().map(|(n, a)| format!("{n}: {a}")).collect();
                    bar.set_message(line.join(" | "));
                }
            }
            MissionEvent::Node(e) if e.machine.is_some() && !machines.is_empty() => {}
            MissionEvent::Node(e) => bar.set_message(format!(
                "{}{} {} ended",
                e.machine
                    .as_ref()
                    .map(|m| format!("{m}: "))
                    .unwrap_or_default(),
                wire(&e.kind),
                e.name
            )),
            MissionEvent::Result(r) => {
                bar.set_position(r.final_time.max(0.0) as u64);
                result = Some(*r);
            }
            MissionEvent::End => break,
            MissionEvent::Shutdown(m) => {
                bar.finish_and_clear();
                eprintln!("mdle: {m}");
                break;
            }
            MissionEvent::Other { .. } => {}
        }
    }
    bar.finish_and_clear();
    match result {
        Some(r) => Ok(r),
        None => Ok(client.mission(id).await?),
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
        "{:>6}  {:<10}  {:<12}  {:>10}  {:<28}  {:>6}  NAME",
        "ID", "STATUS", "OUTCOME", "THETA", "CREATED", "KEY"
    );
    for m in items {
        println!(
            "{:>6}  {:<10}  {:<12}  {:>10}  {:<28}  {:>6}  {}",
            m.id,
            m.status.as_str(),
            opt(&m.outcome),
            m.performance
                .as_ref()
                .map(|p| format!("{:.3}", p.theta))
                .unwrap_or_else(|| "-".into()),
            m.created_at,
            m.submitted_by
                .as_ref()
                .map_or_else(|| "-".into(), |b| b.id.to_string()),
            m.name
        );
    }
}

fn more(next: &Option<String>) {
    if let Some(n) = next {
        println!("(more: --cursor {n}, or --all)");
    }
}

/// `v` rounded to 4 decimals, without a trailing `-0`.
fn num(v: f64) -> String {
    let s = format!("{v:.4}");
    if s == "-0.0000" {
        "0.0000".into()
    } else {
        s
    }
}

/// A pose or state for a person: 4 decimals, a unicycle's heading wrapped
/// into (-π, π].
fn pose(state: &[f64], model: &ModelDoc) -> String {
    let unicycle = model.named() == Some(ModelName::Unicycle);
    let parts: Vec<String> = state
        .iter()
        .enumerate()
        .map(|(i, v)| {
            if unicycle && i == 2 && v.is_finite() {
                num(mdle_wire::angle::wrap(*v))
            } else {
                num(*v)
            }
        })
        .collect();
    format!("({})", parts.join(", "))
}

fn print_bank_log(log: &[mdle_wire::api::BankLogRow]) {
    println!("  bank log:");
    for l in log {
        println!(
            "    {:<13} {:<24} {:<18} {}",
            wire(&l.kind),
            l.name,
            wire(&l.reason),
            l.entry_id.map(|i| format!("entry {i}")).unwrap_or_default()
        );
    }
}

/// One line per machine of a mission with `machines` (§6.3).
fn machine_lines(r: &MissionResult) {
    let models = r.document.machines.as_deref().unwrap_or_default();
    for m in &r.machines {
        let model = models
            .iter()
            .find(|d| d.name == m.name)
            .map(|d| &d.robot.model);
        let state = match model {
            Some(model) => pose(&m.final_state, model),
            None => format!("{:?}", m.final_state),
        };
        println!(
            "  machine  {:<10} {:<12} Θ = {:.4}, switches {}, state {state}",
            m.name,
            opt(&m.outcome),
            m.performance.theta,
            m.performance.switches
        );
    }
}

fn print_result(r: &MissionResult) {
    println!("mission {} ({})", r.id, r.name);
    println!("  status   {}", r.status.as_str());
    println!("  outcome  {}", opt(&r.outcome));
    if let Some(by) = &r.submitted_by {
        println!("  by       key {} ({})", by.id, by.name);
    }
    if let Some(m) = &r.message {
        println!("  message  {m}");
    }
    if let Some(p) = &r.performance {
        println!(
            "  T = {:.4} s, |Γ| = {}, τ = {}, Θ = {:.4}, switches {}",
            p.duration, p.length, p.tau, p.theta, p.switches
        );
    }
    match &r.document.robot {
        Some(robot) => println!(
            "  final    t = {}, state {}",
            num(r.final_time),
            pose(&r.final_state, &robot.model)
        ),
        None => println!("  final    t = {}", num(r.final_time)),
    }
    machine_lines(r);
    println!("  events   {}", r.events.len());
    if !r.bank_summary.is_empty() {
        let parts: Vec<String> = r
            .bank_summary
            .iter()
            .map(|(reason, n)| format!("{n} {}", reason.replace('_', " ")))
            .collect();
        println!("  bank     {}", parts.join(", "));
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
            e.core.model,
            e.core.performance.duration,
            e.core.performance.theta,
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
        let x = &e.core.effect;
        println!(
            "{:>6}  {:<13}  {:<24}  {:>9.3}  {:>9.3}  {:>9.3}  {:>9.4}  {:>10.3}  {:>5}",
            e.id,
            wire(&e.kind),
            e.name,
            x.dx,
            x.dy,
            x.dtheta,
            effect_distance([x.dx, x.dy, x.dtheta], at),
            e.core.performance.theta,
            e.times_seen
        );
    }
}

fn print_entry(e: &BankEntry) {
    println!("bank entry {} ({} {})", e.id, wire(&e.kind), e.name);
    println!("  model    {}", e.core.model);
    println!(
        "  T = {:.4} s, |π| = {}, τ = {}, Θ = {:.4}",
        e.core.performance.duration,
        e.core.performance.length,
        e.core.performance.tau,
        e.core.performance.theta
    );
    println!(
        "  effect   dx = {:.4}, dy = {:.4}, dθ = {:.4}",
        e.core.effect.dx, e.core.effect.dy, e.core.effect.dtheta
    );
    println!(
        "  seen {} times, used {} times; from mission {} at t = {}",
        e.times_seen, e.times_used, e.source_mission, e.core.start_time
    );
    println!("  body:\n{}", to_pretty(&e.core.body));
}

//! `mdle keys create|list|revoke` (docs/http.md, "Keys and scopes"): with an
//! admin bearer (`--token`), make a key (its secret printed once), list them,
//! revoke one.

use clap::{Subcommand, ValueEnum};
use mdle_client::client::{Client, Error};
use mdle_wire::keys::{ApiKey, CreatedKey, Scope};

/// What `mdle keys` does.
#[derive(Subcommand, Debug)]
pub enum KeysCommand {
    /// Make a key; its secret is printed this once (the server keeps only its hash).
    Create {
        /// A name for people (`ci`, `alice`).
        name: String,
        /// What it may do (repeat, or comma-separated): read, submit, admin.
        #[arg(long = "scope", value_enum, value_delimiter = ',', required = true)]
        scopes: Vec<ScopeArg>,
    },
    /// List the keys not revoked (no secrets).
    List {
        /// Read every page.
        #[arg(long)]
        all: bool,
    },
    /// Revoke a key at once (the next request with it is 401).
    Revoke {
        /// Key id.
        id: i64,
    },
}

/// A scope on the command line.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ScopeArg {
    /// Every GET.
    Read,
    /// Read, plus submit, and cancel and steer its own missions.
    Submit,
    /// Everything.
    Admin,
}

impl From<ScopeArg> for Scope {
    fn from(s: ScopeArg) -> Scope {
        match s {
            ScopeArg::Read => Scope::Read,
            ScopeArg::Submit => Scope::Submit,
            ScopeArg::Admin => Scope::Admin,
        }
    }
}

/// Most pages `list --all` reads.
const MAX_PAGES: usize = 1000;

/// What a `mdle keys` command printed, as JSON or for a person.
pub enum Shown {
    /// A new key (with its secret).
    Created(CreatedKey),
    /// The listed keys.
    Listed(Vec<ApiKey>, Option<String>),
    /// A revoked key's id.
    Revoked(i64),
}

/// Runs one `mdle keys` command.
pub async fn run(client: &Client, command: &KeysCommand) -> Result<Shown, Error> {
    match command {
        KeysCommand::Create { name, scopes } => {
            let scopes: Vec<Scope> = scopes.iter().map(|s| Scope::from(*s)).collect();
            Ok(Shown::Created(client.create_key(name, &scopes).await?))
        }
        KeysCommand::List { all } => {
            let mut page = client.keys(Some(500), None).await?;
            if *all {
                for _ in 0..MAX_PAGES {
                    let Some(next) = page.next.take() else { break };
                    let more = client.keys(Some(500), Some(&next)).await?;
                    page.items.extend(more.items);
                    page.next = more.next;
                }
            }
            Ok(Shown::Listed(page.items, page.next))
        }
        KeysCommand::Revoke { id } => {
            client.revoke_key(*id).await?;
            Ok(Shown::Revoked(*id))
        }
    }
}

/// The scopes for a person: `read,submit`.
fn scopes(s: &[Scope]) -> String {
    s.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(",")
}

/// Prints what a command did, as JSON with `json`.
pub fn print(shown: &Shown, json: bool) {
    let out =
        |v: serde_json::Value| println!("{}", serde_json::to_string_pretty(&v).unwrap_or_default());
    match shown {
        Shown::Created(k) if json => out(serde_json::to_value(k).unwrap_or_default()),
        Shown::Created(k) => {
            println!(
                "key {} ({}) made with scopes {}",
                k.id,
                k.name,
                scopes(&k.scopes)
            );
            println!("secret (shown once, keep it now): {}", k.secret);
        }
        Shown::Listed(items, next) if json => {
            out(serde_json::json!({ "items": items, "next": next }))
        }
        Shown::Listed(items, next) => {
            println!(
                "{:>6}  {:<20}  {:<18}  {:<26}  LAST USED",
                "ID", "NAME", "SCOPES", "CREATED"
            );
            for k in items {
                println!(
                    "{:>6}  {:<20}  {:<18}  {:<26}  {}",
                    k.id,
                    k.name,
                    scopes(&k.scopes),
                    k.created_at,
                    k.last_used_at.as_deref().unwrap_or("-")
                );
            }
            if next.is_some() {
                println!("(more: --all)");
            }
        }
        Shown::Revoked(id) if json => out(serde_json::json!({ "revoked": id })),
        Shown::Revoked(id) => println!("key {id} revoked"),
    }
}

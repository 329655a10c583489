//! `mdle missions delete ID...` (docs/limits.md, "Storage").

use mdle_client::client::{Client, Error};

/// What `mdle missions` does besides listing.
#[derive(clap::Subcommand, Debug)]
pub enum MissionsCommand {
    /// Delete ended missions: their results go, the bank entries they
    /// promoted stay (a queued or running one is refused: cancel it first).
    Delete {
        /// Mission ids.
        #[arg(required = true)]
        ids: Vec<i64>,
    },
}

/// Runs a [`MissionsCommand`]; prints one line per mission, stops at the
/// first that cannot be deleted (already deleted ones are reported and skipped).
pub async fn run(client: &Client, command: &MissionsCommand) -> Result<(), Error> {
    match command {
        MissionsCommand::Delete { ids } => {
            for id in ids {
                match client.delete_mission(*id).await {
                    Ok(()) => println!("mission {id}: deleted"),
                    Err(Error::Api { status: 410, .. }) => {
                        println!("mission {id}: deleted before")
                    }
                    Err(e) => return Err(e),
                }
            }
            Ok(())
        }
    }
}

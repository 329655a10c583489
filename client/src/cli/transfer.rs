//! `mdle bank export` and `mdle bank import` (docs/bank.md, "Export and import").

use futures::StreamExt;
use indicatif::{ProgressBar, ProgressStyle};
use mdle_client::client::{Client, Error};
use mdle_wire::transfer::{ExportQuery, ImportReport};
use std::io::Write;
use std::path::Path;

/// Writes the export to stdout as it arrives.
pub async fn export(client: &Client, q: &ExportQuery) -> Result<(), Error> {
    let mut stream = client.bank_export(q).await?;
    let mut out = std::io::stdout().lock();
    while let Some(chunk) = stream.next().await {
        if out.write_all(&chunk?).is_err() {
            // A closed pipe (`| head`) ends the export quietly.
            return Ok(());
        }
    }
    let _ = out.flush();
    Ok(())
}

/// Sends a file with a progress bar of the bytes sent.
pub async fn import(client: &Client, path: &Path, quiet: bool) -> Result<ImportReport, Error> {
    let file = tokio::fs::File::open(path)
        .await
        .map_err(|e| Error::Decode(format!("cannot open {}: {e}", path.display())))?;
    let size = file.metadata().await.map(|m| m.len()).unwrap_or(0);
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(size)
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {bytes}/{total_bytes} {bytes_per_sec} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let b = bar.clone();
    // Chunks of 64 KiB read one after the other; the bar follows what was sent.
    let chunks = futures::stream::unfold(file, |mut f| async move {
        use tokio::io::AsyncReadExt;
        let mut buf = vec![0u8; 64 * 1024];
        match f.read(&mut buf).await {
            Ok(0) => None,
            Ok(n) => {
                buf.truncate(n);
                Some((Ok(buf), f))
            }
            Err(e) => Some((Err(e), f)),
        }
    })
    .inspect(move |c| {
        if let Ok(c) = c {
            b.inc(c.len() as u64);
            if b.position() >= b.length().unwrap_or(u64::MAX) {
                b.set_message("sent; the server is storing the last lines");
            }
        }
    });
    let report = client.bank_import(chunks).await;
    bar.finish_and_clear();
    report
}

/// The report for a human.
pub fn print_report(r: &ImportReport) {
    println!(
        "{} lines: {} inserted, {} merged, {} unchanged, {} refused",
        r.lines, r.inserted, r.merged, r.unchanged, r.failed
    );
    for e in &r.errors {
        match &e.path {
            Some(p) => println!("  line {}: {p}: {}", e.line, e.message),
            None => println!("  line {}: {}", e.line, e.message),
        }
    }
}

//! Export and import of the behavior bank (docs/bank.md, "Export and import"):
//! `GET /v1/bank/export` streams the bank as JSON Lines page by page (never the
//! whole bank in memory); `POST /v1/bank/import` reads such a stream line by
//! line, validates each entry like any document and merges it by canonical key.

use super::error::ApiError;
use super::extract::AppQuery;
use super::AppState;
use crate::engine::{bank, bounds, document};
use crate::store::{push_error, ImportCache};
use axum::body::{Body, Bytes};
use axum::extract::State;
use axum::http::{header, HeaderValue};
use axum::response::{IntoResponse, Response};
use futures::stream::{self, StreamExt};
use mdle_wire::api::ErrorCode;
use mdle_wire::api::{BankEntry, FieldError};
use mdle_wire::doc::{AlphabetDoc, EntryCore, EntryKind, MissionDoc, WorldDoc};
use mdle_wire::limits::{MAX_IMPORT_LINE, MAX_IMPORT_LINES};
use mdle_wire::transfer::{
    ExportEntry, ExportHeader, ExportQuery, ImportError, ImportReport, FORMAT, MEDIA_TYPE, VERSION,
};
use std::collections::{HashMap, HashSet};
use std::sync::{Arc, Mutex};

type ApiResult<T> = Result<T, ApiError>;

/// Entries read per page of an export.
const EXPORT_PAGE: u32 = 200;
/// Lines validated and stored together (one transaction, one savepoint each).
const IMPORT_BATCH: usize = 500;
/// Stored worlds and alphabets kept while exporting, at most.
const EXPORT_CACHE: usize = 256;

fn line(v: &impl serde::Serialize) -> Bytes {
    let mut out = serde_json::to_vec(v).unwrap_or_else(|_| b"null".to_vec());
    out.push(b'\n');
    Bytes::from(out)
}

/// What the export stream carries from one page to the next.
struct ExportState {
    s: AppState,
    q: ExportQuery,
    after: i64,
    done: bool,
    worlds: HashMap<i64, WorldDoc>,
    alphabets: HashMap<i64, AlphabetDoc>,
}

impl ExportState {
    async fn world(&mut self, id: i64) -> ApiResult<WorldDoc> {
        if let Some(w) = self.worlds.get(&id) {
            return Ok(w.clone());
        }
        let w = self.s.store.world(id).await?.document;
        if self.worlds.len() >= EXPORT_CACHE {
            self.worlds.clear();
        }
        self.worlds.insert(id, w.clone());
        Ok(w)
    }

    async fn alphabet(&mut self, id: i64) -> ApiResult<AlphabetDoc> {
        if let Some(a) = self.alphabets.get(&id) {
            return Ok(a.clone());
        }
        let a = self.s.store.alphabet(id).await?.document;
        if self.alphabets.len() >= EXPORT_CACHE {
            self.alphabets.clear();
        }
        self.alphabets.insert(id, a.clone());
        Ok(a)
    }

    /// One entry with what a replay needs elsewhere.
    async fn entry(&mut self, e: BankEntry, source: MissionDoc) -> ApiResult<ExportEntry> {
        let replay = bank::replay_machine_document(
            &source,
            &e.name,
            &e.core.body,
            e.core.start_state.clone(),
            e.core.start_time,
        );
        let world = match replay.world_id {
            Some(id) => Some(self.world(id).await?),
            None => None,
        };
        let alphabet = match e.alphabet_id {
            Some(id) => Some(self.alphabet(id).await?),
            None => None,
        };
        Ok(ExportEntry {
            origin_id: e.id,
            kind: e.kind,
            name: e.name,
            times_seen: e.times_seen,
            times_used: e.times_used,
            created_at: e.created_at,
            replay,
            world,
            alphabet,
            core: EntryCore {
                key: e.core.key,
                model: e.core.model,
                body: e.core.body,
                performance: e.core.performance,
                effect: e.core.effect,
                interrupts: e.core.interrupts,
                start_state: e.core.start_state,
                start_time: e.core.start_time,
                end_state: e.core.end_state,
            },
        })
    }

    /// The next page of lines, `None` at the end.
    async fn next_page(mut self) -> Option<(Result<Bytes, std::io::Error>, ExportState)> {
        if self.done {
            return None;
        }
        let page = match self
            .s
            .store
            .export_page(&self.q, self.after, EXPORT_PAGE)
            .await
        {
            Ok(p) => p,
            Err(e) => {
                self.done = true;
                return Some((Err(std::io::Error::other(e.to_string())), self));
            }
        };
        if (page.len() as u32) < EXPORT_PAGE {
            self.done = true;
        }
        if page.is_empty() {
            return None;
        }
        let mut out = Vec::with_capacity(page.len() * 2048);
        for (e, source) in page {
            self.after = e.id;
            match self.entry(e, source).await {
                Ok(x) => out.extend_from_slice(&line(&x)),
                Err(e) => {
                    self.done = true;
                    return Some((Err(std::io::Error::other(e.to_string())), self));
                }
            }
        }
        Some((Ok(Bytes::from(out)), self))
    }
}

/// `GET /v1/bank/export`: a header line, then one line per entry in id order.
pub async fn export_bank(
    State(s): State<AppState>,
    AppQuery(q): AppQuery<ExportQuery>,
) -> ApiResult<Response> {
    if q.model.as_ref().is_some_and(|m| m.len() > 200) {
        return Err(ApiError::bad_request(
            ErrorCode::InvalidQuery,
            "model too long",
        ));
    }
    let header_line = line(&ExportHeader {
        format: FORMAT.into(),
        version: VERSION,
        origin: s.store.identity().await?,
    });
    let state = ExportState {
        s,
        q,
        after: 0,
        done: false,
        worlds: HashMap::new(),
        alphabets: HashMap::new(),
    };
    let body = stream::once(async move { Ok::<_, std::io::Error>(header_line) })
        .chain(stream::unfold(state, ExportState::next_page).fuse());
    let ct = HeaderValue::from_static(MEDIA_TYPE);
    Ok(([(header::CONTENT_TYPE, ct)], Body::from_stream(body)).into_response())
}

fn line_error(line: usize, prefix: &str, errs: Vec<FieldError>) -> ImportError {
    let first = errs.first();
    ImportError {
        line,
        path: first.map(|f| {
            if f.path.is_empty() {
                prefix.to_string()
            } else if f.path.starts_with('[') {
                format!("{prefix}{}", f.path)
            } else {
                format!("{prefix}.{}", f.path)
            }
        }),
        message: errs
            .iter()
            .map(|f| f.message.clone())
            .collect::<Vec<_>>()
            .join("; "),
    }
}

fn fields(e: document::ValidationErrors) -> Vec<FieldError> {
    e.0.into_iter()
        .map(|v| FieldError {
            path: v.path,
            message: v.message,
        })
        .collect()
}

/// Checks one entry line as the service checks any document: its shape (with
/// the field path), its stored world and alphabet, and its replay document
/// (limits, then `document::prepare`, which compiles the entry's program).
/// `worlds` remembers the worlds already found valid in this import.
fn validate_line(
    line: usize,
    text: &str,
    worlds: &Mutex<HashSet<String>>,
) -> Result<ExportEntry, ImportError> {
    let mut de = serde_json::Deserializer::from_str(text);
    let e: ExportEntry = serde_path_to_error::deserialize(&mut de).map_err(|err| ImportError {
        line,
        path: Some(err.path().to_string()).filter(|p| p != "." && p != "?"),
        message: err.inner().to_string(),
    })?;
    let one = |path: &str, message: &str| ImportError {
        line,
        path: Some(path.into()),
        message: message.into(),
    };
    match e.kind {
        EntryKind::Behavior
            if e.core.body.behavior.is_none() || e.core.body.partial_plan.is_some() =>
        {
            return Err(one("body", "a behavior entry's body holds one `behavior`"));
        }
        EntryKind::PartialPlan
            if e.core.body.partial_plan.is_none() || e.core.body.behavior.is_some() =>
        {
            return Err(one(
                "body",
                "a partial-plan entry's body holds one `partial_plan`",
            ));
        }
        _ => {}
    }
    if !e.core.key.starts_with(&format!("{}|", e.kind.as_str())) || e.core.key.len() > 64 * 1024 {
        return Err(one(
            "key",
            "not a canonical key of this kind (docs/bank.md)",
        ));
    }
    if e.times_seen < 0 || e.times_used < 0 {
        return Err(one("times_seen", "counts are not negative"));
    }
    match (&e.world, e.replay.world_id) {
        (None, Some(_)) => {
            return Err(one("world", "`replay.world_id` needs the stored world"));
        }
        (Some(w), _) => {
            let json = serde_json::to_string(w).unwrap_or_default();
            let known = worlds.lock().map(|k| k.contains(&json)).unwrap_or(false);
            if !known {
                let p = bounds::check_world(w);
                if !p.is_empty() {
                    return Err(line_error(line, "world", p));
                }
                document::validate_world(w).map_err(|v| line_error(line, "world", fields(v)))?;
                if let Ok(mut k) = worlds.lock() {
                    k.insert(json);
                }
            }
        }
        (None, None) => {}
    }
    if let Some(a) = &e.alphabet {
        let p = bounds::check_alphabet(a);
        if !p.is_empty() {
            return Err(line_error(line, "alphabet", p));
        }
        document::validate_alphabet(a).map_err(|v| line_error(line, "alphabet", fields(v)))?;
    }
    let p = bounds::check_mission(&e.replay);
    if !p.is_empty() {
        return Err(line_error(line, "replay", p));
    }
    // The stored world is checked above; the program is compiled against the
    // robot in an empty world (a stored world would be indexed once per line).
    let doc = &e.replay;
    let resolved = document::Resolved {
        world: doc.world_id.map(|_| WorldDoc::empty()),
        ..Default::default()
    };
    document::prepare(doc, &resolved).map_err(|v| line_error(line, "replay", fields(v)))?;
    Ok(e)
}

/// The import in progress: lines read but not yet stored, and the report.
struct Import {
    origin: Option<String>,
    pending: Vec<(usize, String)>,
    report: ImportReport,
    cache: ImportCache,
    /// Worlds found valid so far in this import (shared by the validations in flight).
    worlds: Arc<Mutex<HashSet<String>>>,
    /// The batch being validated while the one before it is stored.
    inflight: Option<tokio::task::JoinHandle<Checked>>,
}

/// Validated lines of one batch, in order.
type Checked = Vec<(usize, Result<ExportEntry, ImportError>)>;

impl Import {
    /// Takes one line of the stream (1-based number `n`).
    async fn line(&mut self, s: &AppState, n: usize, text: &[u8]) -> ApiResult<()> {
        let text = match std::str::from_utf8(text) {
            Ok(t) => t.trim(),
            Err(_) => {
                if self.origin.is_none() {
                    return Err(header_error("line 1 is not UTF-8"));
                }
                self.report.lines += 1;
                push_error(
                    &mut self.report,
                    ImportError {
                        line: n,
                        path: None,
                        message: "not UTF-8".into(),
                    },
                );
                return Ok(());
            }
        };
        if text.is_empty() {
            return Ok(());
        }
        if self.origin.is_none() {
            let h: ExportHeader = serde_json::from_str(text)
                .map_err(|e| header_error(&format!("line {n} is not an export header: {e}")))?;
            if h.format != FORMAT || h.version != VERSION {
                return Err(header_error(&format!(
                    "format {} version {} is not {FORMAT} version {VERSION}",
                    h.format, h.version
                )));
            }
            self.report.version = h.version;
            self.origin = Some(h.origin);
            return Ok(());
        }
        self.pending.push((n, text.to_string()));
        if self.pending.len() >= IMPORT_BATCH {
            self.flush(s).await?;
        }
        Ok(())
    }

    /// Starts validating the pending lines on the blocking pool and stores
    /// the batch validated before them meanwhile (validation and storage of
    /// consecutive batches overlap; batches are stored in order).
    async fn flush(&mut self, s: &AppState) -> ApiResult<()> {
        let next = if self.pending.is_empty() {
            None
        } else {
            let pending = std::mem::take(&mut self.pending);
            let worlds = self.worlds.clone();
            Some(tokio::task::spawn_blocking(move || {
                pending
                    .into_iter()
                    .map(|(n, t)| (n, validate_line(n, &t, &worlds)))
                    .collect::<Checked>()
            }))
        };
        if let Some(prev) = std::mem::replace(&mut self.inflight, next) {
            let checked = prev
                .await
                .map_err(|e| ApiError::Internal(format!("validation task failed: {e}")))?;
            let origin = self.origin.clone().unwrap_or_default();
            s.store
                .import_batch(&origin, checked, &mut self.cache, &mut self.report)
                .await?;
        }
        Ok(())
    }

    /// Stores whatever is pending or in flight.
    async fn finish(&mut self, s: &AppState) -> ApiResult<()> {
        self.flush(s).await?;
        self.flush(s).await
    }

    fn refuse(&mut self, n: usize, message: String) {
        self.report.lines += 1;
        push_error(
            &mut self.report,
            ImportError {
                line: n,
                path: None,
                message,
            },
        );
    }
}

fn header_error(message: &str) -> ApiError {
    ApiError::bad_request(
        ErrorCode::InvalidExport,
        format!("{message} (line 1 must be {{\"format\": \"{FORMAT}\", \"version\": {VERSION}, \"origin\": …}})"),
    )
}

/// One line of the uploaded stream, as the reader hands it out.
enum Line {
    /// Line `n` and its bytes (without the line break).
    Text(usize, Vec<u8>),
    /// Line `n` was longer than the limit (its bytes were dropped).
    TooLong(usize),
}

/// Splits the request body into lines as it arrives, holding one line at most.
struct Lines {
    chunks: axum::body::BodyDataStream,
    /// Bytes of the current line so far, and of the chunk read ahead.
    buf: Vec<u8>,
    ahead: Bytes,
    skipping: bool,
    n: usize,
    ended: bool,
}

impl Lines {
    fn new(body: Body) -> Lines {
        Lines {
            chunks: body.into_data_stream(),
            buf: Vec::new(),
            ahead: Bytes::new(),
            skipping: false,
            n: 0,
            ended: false,
        }
    }

    /// The next line, `None` at the end of the body.
    async fn next(&mut self) -> ApiResult<Option<Line>> {
        loop {
            if !self.ahead.is_empty() {
                let nl = self.ahead.iter().position(|b| *b == b'\n');
                let take = nl.map_or(self.ahead.len(), |i| i + 1);
                let part = self.ahead.split_to(take);
                let part = &part[..nl.map_or(part.len(), |i| i)];
                if !self.skipping {
                    self.buf.extend_from_slice(part);
                    if self.buf.len() > MAX_IMPORT_LINE {
                        self.skipping = true;
                        self.buf = Vec::new();
                    }
                }
                if nl.is_some() {
                    return Ok(Some(self.finish()));
                }
                continue;
            }
            if self.ended {
                if self.skipping || !self.buf.is_empty() {
                    return Ok(Some(self.finish()));
                }
                return Ok(None);
            }
            match self.chunks.next().await {
                Some(Ok(chunk)) => self.ahead = chunk,
                Some(Err(e)) => {
                    return Err(ApiError::bad_request(
                        ErrorCode::BadBody,
                        format!("reading the body: {e}"),
                    ))
                }
                None => self.ended = true,
            }
        }
    }

    fn finish(&mut self) -> Line {
        self.n += 1;
        if std::mem::take(&mut self.skipping) {
            Line::TooLong(self.n)
        } else {
            Line::Text(self.n, std::mem::take(&mut self.buf))
        }
    }
}

impl Import {
    /// Every line after the header, then the last batch; a store error stops
    /// the import (what was stored stays) and is said in the report.
    async fn run(mut self, s: AppState, mut lines: Lines) -> ImportReport {
        let result: ApiResult<()> = async {
            while let Some(l) = lines.next().await? {
                match l {
                    Line::Text(n, _) | Line::TooLong(n) if n > MAX_IMPORT_LINES => {
                        self.refuse(
                            n,
                            format!("more than {MAX_IMPORT_LINES} lines: the rest is not read"),
                        );
                        break;
                    }
                    Line::Text(n, text) => self.line(&s, n, &text).await?,
                    Line::TooLong(n) => {
                        self.refuse(n, format!("longer than {MAX_IMPORT_LINE} bytes"))
                    }
                }
            }
            self.finish(&s).await
        }
        .await;
        if let Err(e) = result {
            self.report.aborted = Some(e.to_string());
        }
        self.report.errors.sort_by_key(|e| e.line);
        self.report
    }
}

/// `POST /v1/bank/import`: a stream written by `GET /v1/bank/export`. Per
/// line: a refused line is reported with its number and changes nothing;
/// every other line is stored. A missing or unknown header refuses the whole
/// stream (400) before anything is stored. Once the header is read the answer
/// starts (200) and its body, the report, comes when every line is applied,
/// so that a long import is not cut by the request timeout.
pub async fn import_bank(State(s): State<AppState>, body: Body) -> ApiResult<Response> {
    let mut im = Import {
        origin: None,
        pending: Vec::new(),
        report: ImportReport::default(),
        cache: ImportCache::default(),
        worlds: Arc::new(Mutex::new(HashSet::new())),
        inflight: None,
    };
    let mut lines = Lines::new(body);
    while im.origin.is_none() {
        match lines.next().await? {
            Some(Line::Text(n, text)) => im.line(&s, n, &text).await?,
            Some(Line::TooLong(_)) => return Err(header_error("line 1 is too long")),
            None => return Err(header_error("the stream is empty")),
        }
    }
    let (tx, rx) = tokio::sync::oneshot::channel();
    tokio::spawn(async move {
        let _ = tx.send(im.run(s, lines).await);
    });
    let report = stream::once(async move {
        match rx.await {
            Ok(r) => Ok(Bytes::from(serde_json::to_vec(&r).unwrap_or_default())),
            Err(_) => Err(std::io::Error::other(
                "the import task ended without a report",
            )),
        }
    });
    let ct = HeaderValue::from_static("application/json");
    Ok(([(header::CONTENT_TYPE, ct)], Body::from_stream(report)).into_response())
}

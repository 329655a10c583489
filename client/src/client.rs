//! A typed async client of the MDLe behavior bank: one method per endpoint of
//! docs/http.md; error bodies are parsed into [`Error::Api`].

use futures::stream::{self, BoxStream, StreamExt};
use mdle_wire::api::{
    BankEntry, BankLogRow, BankQuery, CancelAnswer, CivRequest, ErrorBody, ErrorCode, Health,
    MissionRecord, MissionResult, MissionStatus, Page, Progress, ReplayRequest, ResultPart,
    StatusEvent, StoredAlphabet, StoredWorld,
};
use mdle_wire::doc::{AlphabetDoc, Event, MissionDoc, WorldDoc};
use reqwest::{Method, RequestBuilder, StatusCode};
use serde::de::DeserializeOwned;
use serde::Serialize;

/// What can go wrong talking to the server.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The server answered with an error body.
    #[error("{status} {code}: {message}")]
    Api {
        /// HTTP status.
        status: u16,
        /// The error's `code`.
        code: String,
        /// The error's `message`.
        message: String,
        /// The error's `details`.
        details: serde_json::Value,
        /// `Retry-After` in seconds, if the server sent one.
        retry_after: Option<u64>,
    },
    /// The request could not be sent or the answer not read.
    #[error("{}", describe_http(.0))]
    Http(#[from] reqwest::Error),
    /// The answer was not what the API promises.
    #[error("unexpected answer: {0}")]
    Decode(String),
}

impl Error {
    /// The HTTP status of an API error.
    pub fn status(&self) -> Option<u16> {
        match self {
            Error::Api { status, .. } => Some(*status),
            Error::Http(e) => e.status().map(|s| s.as_u16()),
            Error::Decode(_) => None,
        }
    }
    /// The `code` of an API error.
    pub fn code(&self) -> Option<&str> {
        match self {
            Error::Api { code, .. } => Some(code),
            _ => None,
        }
    }

    /// The `code` of an API error as a type (`None` for another error, or a
    /// code newer than this client).
    pub fn error_code(&self) -> Option<ErrorCode> {
        self.code().and_then(ErrorCode::parse)
    }
}

/// Result of the client.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// A transport error in words a person understands: "connection refused at
/// http://…", "timed out talking to http://…", not reqwest's "error sending
/// request for url".
fn describe_http(e: &reqwest::Error) -> String {
    let at = e
        .url()
        .map(|u| {
            let mut u = u.clone();
            u.set_query(None);
            u.set_path("");
            u.to_string().trim_end_matches('/').to_string()
        })
        .unwrap_or_else(|| "the server".into());
    // The innermost cause (e.g. "Connection refused (os error 111)").
    let mut cause: &dyn std::error::Error = e;
    while let Some(next) = cause.source() {
        cause = next;
    }
    let root = cause.to_string();
    if e.is_connect() {
        if root.to_ascii_lowercase().contains("refused") {
            format!(
                "connection refused at {at} (is the server running? see --server or MDLE_SERVER)"
            )
        } else {
            format!("cannot connect to {at}: {root}")
        }
    } else if e.is_timeout() {
        format!("timed out talking to {at}")
    } else if e.is_decode() || e.is_body() {
        format!("the answer of {at} could not be read: {root}")
    } else {
        format!("talking to {at}: {root}")
    }
}

/// What a submission answered: the finished result (`?wait=true` and it ended
/// in time) or the accepted record.
#[derive(Clone, Debug, PartialEq)]
pub enum Submitted {
    /// 200: the mission ended.
    Finished(Box<MissionResult>),
    /// 202: the mission is queued or running.
    Accepted(Box<MissionRecord>),
}

impl Submitted {
    /// The mission id.
    pub fn id(&self) -> i64 {
        match self {
            Submitted::Finished(r) => r.id,
            Submitted::Accepted(r) => r.id,
        }
    }
    /// The status at the time of the answer.
    pub fn status(&self) -> MissionStatus {
        match self {
            Submitted::Finished(r) => r.status,
            Submitted::Accepted(r) => r.status,
        }
    }
    /// The result, if the mission ended.
    pub fn finished(self) -> Option<MissionResult> {
        match self {
            Submitted::Finished(r) => Some(*r),
            Submitted::Accepted(_) => None,
        }
    }
}

/// One Server-Sent Event of `/v1/missions/{id}/events`.
#[derive(Clone, Debug, PartialEq)]
pub enum MissionEvent {
    /// The status changed.
    Status(StatusEvent),
    /// Simulated time advanced.
    Progress(Progress),
    /// A node ended.
    Node(Box<Event>),
    /// The mission ended: its result.
    Result(Box<MissionResult>),
    /// The stream is over.
    End,
    /// The server is shutting down; the mission runs again after a restart.
    Shutdown(String),
    /// Any other event.
    Other {
        /// Event name.
        event: String,
        /// Its data.
        data: String,
    },
}

/// A raw answer (for requests the typed methods cannot express, e.g. malformed bodies).
#[derive(Clone, Debug)]
pub struct RawResponse {
    /// HTTP status.
    pub status: u16,
    /// `Content-Type`.
    pub content_type: Option<String>,
    /// `Retry-After`.
    pub retry_after: Option<String>,
    /// The body.
    pub body: Vec<u8>,
}

impl RawResponse {
    /// The body as JSON (`null` if it is not JSON).
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_slice(&self.body).unwrap_or(serde_json::Value::Null)
    }
    /// The body parsed as an error body.
    pub fn error(&self) -> Option<ErrorBody> {
        serde_json::from_slice(&self.body).ok()
    }
}

/// A client of one server.
#[derive(Clone, Debug)]
pub struct Client {
    http: reqwest::Client,
    base: String,
    token: Option<String>,
}

impl Client {
    /// A client of the server at `base` (e.g. `http://127.0.0.1:8080`).
    pub fn new(base: impl Into<String>) -> Client {
        Client {
            http: reqwest::Client::new(),
            base: base.into().trim_end_matches('/').to_string(),
            token: None,
        }
    }

    /// Sends `Authorization: Bearer <token>` with every request.
    pub fn with_token(mut self, token: Option<String>) -> Client {
        self.token = token;
        self
    }

    /// The server's base URL.
    pub fn base(&self) -> &str {
        &self.base
    }

    fn request(&self, method: Method, path: &str) -> RequestBuilder {
        let r = self.http.request(method, format!("{}{}", self.base, path));
        match &self.token {
            Some(t) => r.bearer_auth(t),
            None => r,
        }
    }

    async fn error_of(resp: reqwest::Response) -> Error {
        let status = resp.status().as_u16();
        let retry_after = resp
            .headers()
            .get(reqwest::header::RETRY_AFTER)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.parse().ok());
        let bytes = match resp.bytes().await {
            Ok(b) => b,
            Err(e) => return Error::Http(e),
        };
        match serde_json::from_slice::<ErrorBody>(&bytes) {
            Ok(b) => Error::Api {
                status,
                code: b.error.code,
                message: b.error.message,
                details: b.error.details,
                retry_after,
            },
            Err(_) => Error::Decode(format!(
                "status {status} without an error body: {}",
                String::from_utf8_lossy(&bytes[..bytes.len().min(200)])
            )),
        }
    }

    async fn send(&self, r: RequestBuilder) -> Result<reqwest::Response> {
        let resp = r.send().await?;
        if resp.status().is_success() {
            Ok(resp)
        } else {
            Err(Self::error_of(resp).await)
        }
    }

    async fn json<T: DeserializeOwned>(&self, r: RequestBuilder) -> Result<T> {
        let resp = self.send(r).await?;
        let bytes = resp.bytes().await?;
        serde_json::from_slice(&bytes).map_err(|e| Error::Decode(e.to_string()))
    }

    async fn text(&self, r: RequestBuilder) -> Result<String> {
        Ok(self.send(r).await?.text().await?)
    }

    /// Any request with a raw body; the answer is returned whatever its status.
    pub async fn raw(
        &self,
        method: Method,
        path: &str,
        content_type: Option<&str>,
        body: Vec<u8>,
    ) -> Result<RawResponse> {
        let mut r = self.request(method, path).body(body);
        if let Some(ct) = content_type {
            r = r.header(reqwest::header::CONTENT_TYPE, ct);
        }
        let resp = r.send().await?;
        let header = |h| {
            resp.headers()
                .get(h)
                .and_then(|v: &reqwest::header::HeaderValue| v.to_str().ok())
                .map(str::to_string)
        };
        let content_type = header(reqwest::header::CONTENT_TYPE);
        let retry_after = header(reqwest::header::RETRY_AFTER);
        Ok(RawResponse {
            status: resp.status().as_u16(),
            content_type,
            retry_after,
            body: resp.bytes().await?.to_vec(),
        })
    }

    /// `GET /healthz`.
    pub async fn health(&self) -> Result<Health> {
        self.json(self.request(Method::GET, "/healthz")).await
    }

    /// `GET /openapi.yaml`.
    pub async fn openapi(&self) -> Result<String> {
        self.text(self.request(Method::GET, "/openapi.yaml")).await
    }

    /// `POST /v1/alphabets`.
    pub async fn create_alphabet(&self, doc: &AlphabetDoc) -> Result<StoredAlphabet> {
        self.json(self.request(Method::POST, "/v1/alphabets").json(doc))
            .await
    }

    /// `GET /v1/alphabets`.
    pub async fn alphabets(
        &self,
        limit: Option<u32>,
        cursor: Option<&str>,
    ) -> Result<Page<StoredAlphabet>> {
        self.json(
            self.request(Method::GET, "/v1/alphabets")
                .query(&page_query(limit, cursor)),
        )
        .await
    }

    /// `GET /v1/alphabets/{id}`.
    pub async fn alphabet(&self, id: i64) -> Result<StoredAlphabet> {
        self.json(self.request(Method::GET, &format!("/v1/alphabets/{id}")))
            .await
    }

    /// `POST /v1/worlds`.
    pub async fn create_world(&self, doc: &WorldDoc) -> Result<StoredWorld> {
        self.json(self.request(Method::POST, "/v1/worlds").json(doc))
            .await
    }

    /// `GET /v1/worlds`.
    pub async fn worlds(
        &self,
        limit: Option<u32>,
        cursor: Option<&str>,
    ) -> Result<Page<StoredWorld>> {
        self.json(
            self.request(Method::GET, "/v1/worlds")
                .query(&page_query(limit, cursor)),
        )
        .await
    }

    /// `GET /v1/worlds/{id}`.
    pub async fn world(&self, id: i64) -> Result<StoredWorld> {
        self.json(self.request(Method::GET, &format!("/v1/worlds/{id}")))
            .await
    }

    async fn submitted(&self, r: RequestBuilder) -> Result<Submitted> {
        let resp = self.send(r).await?;
        let status = resp.status();
        let bytes = resp.bytes().await?;
        let decode = |e: serde_json::Error| Error::Decode(e.to_string());
        if status == StatusCode::OK {
            Ok(Submitted::Finished(Box::new(
                serde_json::from_slice(&bytes).map_err(decode)?,
            )))
        } else {
            Ok(Submitted::Accepted(Box::new(
                serde_json::from_slice(&bytes).map_err(decode)?,
            )))
        }
    }

    /// `POST /v1/missions`: queues a mission (202), or with `wait` answers with
    /// its result once it ended (200; 202 if it did not end within the server's
    /// wait timeout). An idempotency key makes a retry return the first submission.
    pub async fn submit(
        &self,
        doc: &MissionDoc,
        wait: bool,
        idempotency_key: Option<&str>,
    ) -> Result<Submitted> {
        let mut r = self.request(Method::POST, "/v1/missions").json(doc);
        if wait {
            r = r.query(&[("wait", "true")]);
        }
        if let Some(k) = idempotency_key {
            r = r.header("Idempotency-Key", k);
        }
        self.submitted(r).await
    }

    /// `GET /v1/missions`, newest first.
    pub async fn missions(
        &self,
        status: Option<MissionStatus>,
        limit: Option<u32>,
        cursor: Option<&str>,
    ) -> Result<Page<MissionRecord>> {
        let mut q = page_query(limit, cursor);
        if let Some(s) = status {
            q.push(("status", s.as_str().to_string()));
        }
        self.json(self.request(Method::GET, "/v1/missions").query(&q))
            .await
    }

    /// `GET /v1/missions/{id}`.
    pub async fn mission(&self, id: i64) -> Result<MissionResult> {
        self.json(self.request(Method::GET, &format!("/v1/missions/{id}")))
            .await
    }

    /// `GET /v1/missions/{id}?include=…`: only the named heavy parts
    /// ([`ResultPart`]); the others come back empty.
    pub async fn mission_with(&self, id: i64, include: &[ResultPart]) -> Result<MissionResult> {
        self.json(
            self.request(Method::GET, &format!("/v1/missions/{id}"))
                .query(&[("include", ResultPart::include(include))]),
        )
        .await
    }

    /// `GET /v1/missions/{id}/bank_log`: one page of the bank log.
    pub async fn bank_log(
        &self,
        id: i64,
        limit: Option<u32>,
        cursor: Option<&str>,
    ) -> Result<Page<BankLogRow>> {
        self.json(
            self.request(Method::GET, &format!("/v1/missions/{id}/bank_log"))
                .query(&page_query(limit, cursor)),
        )
        .await
    }

    /// `GET /v1/missions/{id}/events` as a stream of typed events.
    pub async fn events(&self, id: i64) -> Result<BoxStream<'static, Result<MissionEvent>>> {
        self.events_after(id, None).await
    }

    /// `GET /v1/missions/{id}/events` resuming after node `last_event_id`
    /// (`Last-Event-ID`).
    pub async fn events_after(
        &self,
        id: i64,
        last_event_id: Option<u64>,
    ) -> Result<BoxStream<'static, Result<MissionEvent>>> {
        let mut r = self
            .request(Method::GET, &format!("/v1/missions/{id}/events"))
            .header(reqwest::header::ACCEPT, "text/event-stream");
        if let Some(k) = last_event_id {
            r = r.header("Last-Event-ID", k.to_string());
        }
        let resp = self.send(r).await?;
        let bytes = resp.bytes_stream();
        let parser = SseParser::default();
        let s = stream::unfold(
            (bytes.boxed(), parser, false),
            |(mut bytes, mut parser, done)| async move {
                if done {
                    return None;
                }
                loop {
                    if let Some((event, data)) = parser.next_event() {
                        let ev = typed_event(event, data);
                        let end = matches!(ev, Ok(MissionEvent::End | MissionEvent::Shutdown(_)));
                        return Some((ev, (bytes, parser, end)));
                    }
                    match bytes.next().await {
                        Some(Ok(chunk)) => parser.push(&chunk),
                        Some(Err(e)) => return Some((Err(Error::Http(e)), (bytes, parser, true))),
                        None => return None,
                    }
                }
            },
        );
        Ok(s.boxed())
    }

    /// `POST /v1/missions/{id}/civ`: sets a behavior's control interrupt vector entry.
    pub async fn civ(&self, id: i64, behavior: &str, value: bool) -> Result<MissionRecord> {
        let body = CivRequest {
            behavior: behavior.to_string(),
            value,
        };
        self.json(
            self.request(Method::POST, &format!("/v1/missions/{id}/civ"))
                .json(&body),
        )
        .await
    }

    /// `POST /v1/missions/{id}/cancel`: `cancelled` (it was queued) or
    /// `cancelling` (its worker stops it).
    pub async fn cancel(&self, id: i64) -> Result<CancelAnswer> {
        self.json(self.request(Method::POST, &format!("/v1/missions/{id}/cancel")))
            .await
    }

    /// `GET /v1/missions/{id}/trajectory.svg`.
    pub async fn mission_svg(&self, id: i64) -> Result<String> {
        self.text(self.request(Method::GET, &format!("/v1/missions/{id}/trajectory.svg")))
            .await
    }

    /// `GET /v1/bank`.
    pub async fn bank(&self, query: &BankQuery) -> Result<Page<BankEntry>> {
        self.json(self.request(Method::GET, "/v1/bank").query(query))
            .await
    }

    /// `GET /v1/bank?near=dx,dy,dtheta` (with `model`, a `tolerance`, a
    /// `limit`): the entries whose effect is nearest `near`, nearest first
    /// (one page, docs/bank.md).
    pub async fn bank_near(
        &self,
        model: Option<&str>,
        near: [f64; 3],
        tolerance: Option<f64>,
        limit: Option<u32>,
    ) -> Result<Vec<BankEntry>> {
        let mut q = BankQuery::near(near[0], near[1], near[2]);
        q.model = model.map(str::to_string);
        q.tolerance = tolerance;
        q.limit = limit;
        Ok(self.bank(&q).await?.items)
    }

    /// `GET /v1/bank/{id}`.
    pub async fn bank_entry(&self, id: i64) -> Result<BankEntry> {
        self.json(self.request(Method::GET, &format!("/v1/bank/{id}")))
            .await
    }

    /// `POST /v1/bank/{id}/replay`.
    pub async fn replay(&self, id: i64, req: &ReplayRequest, wait: bool) -> Result<Submitted> {
        let mut r = self
            .request(Method::POST, &format!("/v1/bank/{id}/replay"))
            .json(req);
        if wait {
            r = r.query(&[("wait", "true")]);
        }
        self.submitted(r).await
    }

    /// `GET /v1/bank/{id}/trajectory.svg`.
    pub async fn bank_svg(&self, id: i64) -> Result<String> {
        self.text(self.request(Method::GET, &format!("/v1/bank/{id}/trajectory.svg")))
            .await
    }
}

fn page_query(limit: Option<u32>, cursor: Option<&str>) -> Vec<(&'static str, String)> {
    let mut q = Vec::new();
    if let Some(l) = limit {
        q.push(("limit", l.to_string()));
    }
    if let Some(c) = cursor {
        q.push(("cursor", c.to_string()));
    }
    q
}

fn typed_event(event: String, data: String) -> Result<MissionEvent> {
    fn parse<T: DeserializeOwned>(d: &str) -> Result<T> {
        serde_json::from_str(d).map_err(|e| Error::Decode(format!("event data: {e}")))
    }
    Ok(match event.as_str() {
        "status" => MissionEvent::Status(parse(&data)?),
        "progress" => MissionEvent::Progress(parse(&data)?),
        "node" => MissionEvent::Node(Box::new(parse(&data)?)),
        "result" => MissionEvent::Result(Box::new(parse(&data)?)),
        "end" => MissionEvent::End,
        "shutdown" => MissionEvent::Shutdown(
            serde_json::from_str::<serde_json::Value>(&data)
                .ok()
                .and_then(|v| v["message"].as_str().map(str::to_string))
                .unwrap_or(data),
        ),
        _ => MissionEvent::Other { event, data },
    })
}

/// An incremental parser of `text/event-stream` (the WHATWG rules): lines end
/// with LF, CRLF or CR, also when a CRLF is split across two chunks; a blank
/// line ends an event; `id:` is remembered as [`SseParser::last_id`].
#[derive(Debug, Default)]
pub struct SseParser {
    buf: String,
    pending: Vec<u8>,
    /// The last byte pushed was a CR: a LF starting the next chunk belongs to it.
    after_cr: bool,
    last_id: Option<String>,
}

impl SseParser {
    /// Adds received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        self.pending.extend_from_slice(bytes);
        // Keep an incomplete UTF-8 sequence for the next chunk.
        let valid = match std::str::from_utf8(&self.pending) {
            Ok(_) => self.pending.len(),
            Err(e) if e.error_len().is_none() => e.valid_up_to(),
            Err(_) => self.pending.len(),
        };
        let text = String::from_utf8_lossy(&self.pending[..valid]).into_owned();
        self.pending.drain(..valid);
        for c in text.chars() {
            match c {
                '\n' if self.after_cr => self.after_cr = false,
                '\r' => {
                    self.buf.push('\n');
                    self.after_cr = true;
                }
                c => {
                    self.buf.push(c);
                    self.after_cr = false;
                }
            }
        }
    }

    /// The `id:` of the last event read (for `Last-Event-ID`).
    pub fn last_id(&self) -> Option<&str> {
        self.last_id.as_deref()
    }

    /// The next complete event `(name, data)`, if one was received.
    pub fn next_event(&mut self) -> Option<(String, String)> {
        loop {
            let end = self.buf.find("\n\n")?;
            let block: String = self.buf.drain(..end + 2).collect();
            let mut event = String::from("message");
            let mut data: Vec<&str> = Vec::new();
            for line in block.split('\n') {
                if line.is_empty() || line.starts_with(':') {
                    continue;
                }
                let (field, value) = line.split_once(':').unwrap_or((line, ""));
                let value = value.strip_prefix(' ').unwrap_or(value);
                match field {
                    "event" => event = value.to_string(),
                    "data" => data.push(value),
                    "id" if !value.contains('\0') => self.last_id = Some(value.to_string()),
                    _ => {}
                }
            }
            if !data.is_empty() {
                return Some((event, data.join("\n")));
            }
        }
    }
}

/// Serializes a value for display (`--json`).
pub fn to_pretty<T: Serialize>(v: &T) -> String {
    serde_json::to_string_pretty(v).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::SseParser;

    #[test]
    fn sse_events_split_across_chunks() {
        let mut p = SseParser::default();
        p.push(b"event: progress\ndata: {\"a\"");
        assert!(p.next_event().is_none());
        p.push(b":1}\n\n: keep-alive\n\nevent: end\r\ndata: {}\r\n\r\n");
        assert_eq!(
            p.next_event(),
            Some(("progress".into(), "{\"a\":1}".into()))
        );
        assert_eq!(p.next_event(), Some(("end".into(), "{}".into())));
        assert_eq!(p.next_event(), None);
    }

    /// A CRLF split between two chunks is one line end, not a line end and
    /// an empty line (which would end the event early and lose its data).
    #[test]
    fn crlf_split_across_chunks_is_one_line_end() {
        let mut p = SseParser::default();
        p.push(b"event: node\r");
        p.push(b"\nid: 7\r");
        p.push(b"\ndata: {\"k\":1}\r");
        assert_eq!(p.next_event(), None, "no event before the blank line");
        p.push(b"\n\r\n");
        assert_eq!(p.next_event(), Some(("node".into(), "{\"k\":1}".into())));
        assert_eq!(p.last_id(), Some("7"));
        // The blank line's CRLF split: the event is complete after the LF.
        p.push(b"event: a\r\ndata: 1\r\n\r");
        p.push(b"\n");
        assert_eq!(p.next_event(), Some(("a".into(), "1".into())));
        // A lone CR ends a line too.
        p.push(b"event: end\rdata: {}\r\r");
        assert_eq!(p.next_event(), Some(("end".into(), "{}".into())));
    }

    /// A multi-byte character split between chunks is kept whole.
    #[test]
    fn utf8_split_across_chunks() {
        let mut p = SseParser::default();
        let text = "data: Θ\n\n".as_bytes();
        let cut = text.iter().position(|b| *b >= 0x80).unwrap() + 1;
        p.push(&text[..cut]);
        p.push(&text[cut..]);
        assert_eq!(p.next_event(), Some(("message".into(), "Θ".into())));
    }
}
mod analyze;
mod keys;
mod skills;
mod transfer;
mod upkeep;

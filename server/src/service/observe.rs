//! Observability (docs/http.md, "Operations"): a request id on every request,
//! one access-log line per request, and the counters behind `GET /metrics`
//! (Prometheus text format).

use super::AppState;
use axum::extract::{MatchedPath, Request, State};
use axum::http::{header, HeaderValue};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;
use tracing::Instrument;

/// The request id header, set by the client or generated, echoed in every answer.
pub const REQUEST_ID: &str = "x-request-id";

/// Upper bounds (s) of the latency histogram buckets.
const BUCKETS: [f64; 14] = [
    0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0,
];

/// Requests of one (method, route, status): count, latency sum and histogram.
#[derive(Clone, Debug, Default)]
struct RouteStats {
    count: u64,
    sum: f64,
    buckets: [u64; BUCKETS.len()],
}

/// Counters of the service, read by `GET /metrics`.
#[derive(Debug, Default)]
pub struct Metrics {
    requests: Mutex<BTreeMap<(String, String, u16), RouteStats>>,
    /// Open connections.
    pub connections: AtomicUsize,
    /// Connections refused over the cap.
    pub refused_connections: AtomicU64,
    /// Workers simulating a mission now.
    pub busy_workers: AtomicUsize,
    /// Integration steps of `dt` simulated, over every mission ended (`(T_end - t_0) / dt`).
    pub simulated_steps: AtomicU64,
    /// Simulated seconds, in milliseconds, over every mission ended.
    pub simulated_millis: AtomicU64,
    /// Wall-clock time spent simulating, in milliseconds.
    pub simulation_wall_millis: AtomicU64,
    /// Writes of a mission's end that failed and were retried.
    pub finish_retries: AtomicU64,
    /// Missions marked failed because their end could not be stored.
    pub finish_abandoned: AtomicU64,
}

impl Metrics {
    fn observe(&self, method: &str, route: &str, status: u16, secs: f64) {
        let mut map = self.requests.lock().unwrap_or_else(|e| e.into_inner());
        let s = map
            .entry((route.to_string(), method.to_string(), status))
            .or_default();
        s.count += 1;
        s.sum += secs;
        for (i, b) in BUCKETS.iter().enumerate() {
            if secs <= *b {
                s.buckets[i] += 1;
            }
        }
    }

    /// The request counters and histograms, Prometheus text format.
    pub fn render_requests(&self, out: &mut String) {
        let map = self
            .requests
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone();
        out.push_str("# HELP mdle_http_requests_total Requests answered, by route and status.\n");
        out.push_str("# TYPE mdle_http_requests_total counter\n");
        for ((route, method, status), s) in &map {
            let _ = writeln!(
                out,
                "mdle_http_requests_total{{method=\"{method}\",route=\"{}\",status=\"{status}\"}} {}",
                escape(route),
                s.count
            );
        }
        out.push_str(
            "# HELP mdle_http_request_duration_seconds Time until the response head, by route.\n",
        );
        out.push_str("# TYPE mdle_http_request_duration_seconds histogram\n");
        // The histogram is per (method, route); statuses are summed.
        let mut by_route: BTreeMap<(&str, &str), RouteStats> = BTreeMap::new();
        for ((route, method, _), s) in &map {
            let r = by_route.entry((route, method)).or_default();
            r.count += s.count;
            r.sum += s.sum;
            for (a, b) in r.buckets.iter_mut().zip(s.buckets.iter()) {
                *a += b;
            }
        }
        for ((route, method), s) in &by_route {
            let labels = format!("method=\"{method}\",route=\"{}\"", escape(route));
            for (i, b) in BUCKETS.iter().enumerate() {
                let _ = writeln!(
                    out,
                    "mdle_http_request_duration_seconds_bucket{{{labels},le=\"{b}\"}} {}",
                    s.buckets[i]
                );
            }
            let _ = writeln!(
                out,
                "mdle_http_request_duration_seconds_bucket{{{labels},le=\"+Inf\"}} {}",
                s.count
            );
            let _ = writeln!(
                out,
                "mdle_http_request_duration_seconds_sum{{{labels}}} {}",
                s.sum
            );
            let _ = writeln!(
                out,
                "mdle_http_request_duration_seconds_count{{{labels}}} {}",
                s.count
            );
        }
    }
}

/// A label value with `\`, `"` and newlines escaped.
pub fn escape(v: &str) -> String {
    v.replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}

/// A request id given by the client: 1 to 200 visible ASCII characters.
fn given_id(req: &Request) -> Option<String> {
    let v = req.headers().get(REQUEST_ID)?.to_str().ok()?;
    let ok = !v.is_empty() && v.len() <= 200 && v.bytes().all(|b| b.is_ascii_graphic());
    ok.then(|| v.to_string())
}

/// A new request id: the process start (s, hex) and a counter, unique in a
/// process and across restarts of it.
fn new_id() -> String {
    static NEXT: AtomicU64 = AtomicU64::new(1);
    static START: std::sync::OnceLock<u64> = std::sync::OnceLock::new();
    let start = START.get_or_init(|| {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0)
    });
    format!("{start:x}-{:x}", NEXT.fetch_add(1, Ordering::Relaxed))
}

/// The mission a request is about: the `{id}` of a mission route, or the
/// mission a submission or replay created (its `Location`).
fn mission_of(route: &str, path: &str, response: &Response) -> Option<i64> {
    if route.starts_with("/v1/missions/{id}") {
        return path.split('/').nth(3).and_then(|s| s.parse().ok());
    }
    response
        .headers()
        .get(header::LOCATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|l| l.strip_prefix("/v1/missions/"))
        .and_then(|s| s.parse().ok())
}

/// The outermost layer: gives the request an id (the client's `x-request-id`
/// or a new one), runs it inside a span carrying that id, method and route
/// (so every log line of the request names them), echoes the id in the
/// answer, counts it for `/metrics` and logs one line: method, route, status,
/// latency, mission id where there is one, request id. Server errors are
/// logged at `error`, unavailability (503, 507) at `warn`, the rest at `info`.
pub async fn request_context(State(state): State<AppState>, req: Request, next: Next) -> Response {
    let start = Instant::now();
    let id = given_id(&req).unwrap_or_else(new_id);
    let method = req.method().to_string();
    let path = req.uri().path().to_string();
    let route = req
        .extensions()
        .get::<MatchedPath>()
        .map(|m| m.as_str().to_string())
        .unwrap_or_else(|| "(unrouted)".into());
    let span = tracing::info_span!("request", request_id = %id, method = %method, route = %route, key = tracing::field::Empty);
    let mut response = next.run(req).instrument(span.clone()).await;
    // The API key's id (never its secret), when one was presented and known.
    if let Some(k) = response.extensions().get::<super::auth::AnsweredFor>() {
        span.record("key", k.0);
    }
    let secs = start.elapsed().as_secs_f64();
    let status = response.status().as_u16();
    state.metrics.observe(&method, &route, status, secs);
    let mission = mission_of(&route, &path, &response);
    let latency_ms = (secs * 1e6).round() / 1e3;
    span.in_scope(|| match status {
        500..=502 | 504..=506 | 508.. => {
            tracing::error!(target: "mdle::access", status, latency_ms, mission, "request")
        }
        503 | 507 => tracing::warn!(target: "mdle::access", status, latency_ms, mission, "request"),
        _ => tracing::info!(target: "mdle::access", status, latency_ms, mission, "request"),
    });
    if let Ok(v) = HeaderValue::from_str(&id) {
        response.headers_mut().insert(REQUEST_ID, v);
    }
    response
}

/// A metric of one value: name, help, Prometheus type, and how it is read.
struct Scalar {
    name: &'static str,
    help: &'static str,
    kind: &'static str,
    read: fn(&AppState) -> String,
}

fn counter(c: &AtomicU64) -> String {
    c.load(Ordering::Relaxed).to_string()
}

/// Milliseconds counted, written as seconds.
fn millis_as_secs(c: &AtomicU64) -> String {
    (c.load(Ordering::Relaxed) as f64 / 1e3).to_string()
}

/// Every metric of one value `/metrics` serves, in order.
const SCALARS: &[Scalar] = &[
    Scalar {
        name: "mdle_queue_depth",
        help: "Missions waiting for a worker.",
        kind: "gauge",
        read: |s| s.runner.queued().to_string(),
    },
    Scalar {
        name: "mdle_queue_capacity",
        help: "Capacity of the mission queue.",
        kind: "gauge",
        read: |s| s.runner.queue_capacity().to_string(),
    },
    Scalar {
        name: "mdle_workers",
        help: "Simulation workers.",
        kind: "gauge",
        read: |s| s.runner.workers().to_string(),
    },
    Scalar {
        name: "mdle_workers_busy",
        help: "Workers simulating a mission now.",
        kind: "gauge",
        read: |s| s.metrics.busy_workers.load(Ordering::Relaxed).to_string(),
    },
    Scalar {
        name: "mdle_simulated_steps_total",
        help: "Integration steps of dt simulated by ended missions; rate() gives steps per second.",
        kind: "counter",
        read: |s| counter(&s.metrics.simulated_steps),
    },
    Scalar {
        name: "mdle_simulated_seconds_total",
        help: "Simulated mission time of ended missions, s.",
        kind: "counter",
        read: |s| millis_as_secs(&s.metrics.simulated_millis),
    },
    Scalar {
        name: "mdle_simulation_wall_seconds_total",
        help: "Wall-clock time spent simulating, s.",
        kind: "counter",
        read: |s| millis_as_secs(&s.metrics.simulation_wall_millis),
    },
    Scalar {
        name: "mdle_connections",
        help: "Open HTTP connections.",
        kind: "gauge",
        read: |s| s.metrics.connections.load(Ordering::Relaxed).to_string(),
    },
    Scalar {
        name: "mdle_connections_refused_total",
        help: "Connections refused over the connection cap.",
        kind: "counter",
        read: |s| counter(&s.metrics.refused_connections),
    },
    Scalar {
        name: "mdle_finish_retries_total",
        help: "Failed writes of a mission's end, retried.",
        kind: "counter",
        read: |s| counter(&s.metrics.finish_retries),
    },
];

/// One metric of one value.
fn scalar(out: &mut String, name: &str, help: &str, kind: &str, v: &str) {
    let _ = writeln!(
        out,
        "# HELP {name} {help}\n# TYPE {name} {kind}\n{name} {v}"
    );
}

/// A metric with one label, one line per value.
fn labelled<'a>(
    out: &mut String,
    (name, help, kind): (&str, &str, &str),
    rows: impl Iterator<Item = (String, &'a i64)>,
) {
    let _ = writeln!(out, "# HELP {name} {help}\n# TYPE {name} {kind}");
    for (labels, n) in rows {
        let _ = writeln!(out, "{name}{{{labels}}} {n}");
    }
}

/// `GET /metrics`: Prometheus text format (version 0.0.4).
pub async fn metrics(State(s): State<AppState>) -> Response {
    let mut out = String::with_capacity(8192);
    s.metrics.render_requests(&mut out);
    s.keys.render(&mut out);
    for m in SCALARS {
        scalar(&mut out, m.name, m.help, m.kind, &(m.read)(&s));
    }
    let up = match s.store.stats().await {
        Ok(st) => {
            labelled(
                &mut out,
                ("mdle_missions", "Missions by status and outcome.", "gauge"),
                st.missions.iter().map(|(status, outcome, n)| {
                    let outcome = escape(outcome.as_deref().unwrap_or(""));
                    (
                        format!("status=\"{}\",outcome=\"{outcome}\"", escape(status)),
                        n,
                    )
                }),
            );
            labelled(
                &mut out,
                ("mdle_bank_entries", "Bank entries by kind.", "gauge"),
                st.bank
                    .iter()
                    .map(|(kind, n)| (format!("kind=\"{}\"", escape(kind)), n)),
            );
            labelled(
                &mut out,
                (
                    "mdle_bank_decisions_total",
                    "Decisions of the bank rule by reason (promoted, duplicate, refusals).",
                    "counter",
                ),
                st.decisions
                    .iter()
                    .map(|(reason, n)| (format!("reason=\"{}\"", escape(reason)), n)),
            );
            "1"
        }
        Err(e) => {
            tracing::warn!(error = %e, "metrics: the database does not answer");
            "0"
        }
    };
    super::upkeep::render_metrics(&s, &mut out).await;
    let help = "Whether the database answered this scrape.";
    scalar(&mut out, "mdle_database_up", help, "gauge", up);
    (
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("text/plain; version=0.0.4; charset=utf-8"),
        )],
        out,
    )
        .into_response()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_buckets_are_cumulative() {
        let m = Metrics::default();
        m.observe("GET", "/healthz", 200, 0.003);
        m.observe("GET", "/healthz", 200, 0.2);
        m.observe("GET", "/healthz", 503, 40.0);
        let mut out = String::new();
        m.render_requests(&mut out);
        assert!(out.contains(
            "mdle_http_requests_total{method=\"GET\",route=\"/healthz\",status=\"200\"} 2"
        ));
        assert!(out.contains(
            "mdle_http_requests_total{method=\"GET\",route=\"/healthz\",status=\"503\"} 1"
        ));
        // 0.003 s is in every bucket from 0.005 up; 0.2 s from 0.25 up; 40 s only in +Inf.
        let b = |le: &str| {
            format!("mdle_http_request_duration_seconds_bucket{{method=\"GET\",route=\"/healthz\",le=\"{le}\"}} ")
        };
        assert!(out.contains(&format!("{}0\n", b("0.0025"))), "{out}");
        assert!(out.contains(&format!("{}1\n", b("0.005"))), "{out}");
        assert!(out.contains(&format!("{}2\n", b("0.25"))), "{out}");
        assert!(out.contains(&format!("{}2\n", b("30"))), "{out}");
        assert!(out.contains(&format!("{}3\n", b("+Inf"))), "{out}");
    }

    #[test]
    fn request_ids_are_unique_and_client_ids_are_checked() {
        let a = new_id();
        let b = new_id();
        assert_ne!(a, b);
        let req = |v: &str| {
            Request::builder()
                .header(REQUEST_ID, v)
                .body(axum::body::Body::empty())
                .unwrap()
        };
        assert_eq!(given_id(&req("abc-1")).as_deref(), Some("abc-1"));
        assert_eq!(given_id(&req("has space")), None);
        assert_eq!(given_id(&req(&"x".repeat(201))), None);
    }
}

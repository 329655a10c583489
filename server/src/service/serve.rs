//! The connection loop of the service (docs/limits.md, "Connections"): a cap on
//! open connections, a header-read timeout, an idle timeout, graceful draining.
//!
//! `axum::serve` gives hyper no timer, so a client sending its headers one byte
//! a second, or one that connects and says nothing, holds its connection (and a
//! file descriptor) forever. Here every connection runs under
//! [`ConnLimits`]:
//! - at most `max_connections` are served at once; one more is answered
//!   `503 too_many_connections` (with `Retry-After`) and closed, and beyond a
//!   few dozen such refusals in flight new connections are closed at once, so
//!   descriptors stay bounded and `/healthz` keeps answering once a slot frees;
//! - hyper's header-read timeout: from the moment the server waits for a
//!   request head (a new connection, or a kept-alive one after its last
//!   response) the whole head must arrive within `header_timeout`;
//! - an idle timeout: a connection on which no handler runs and no byte moved
//!   in either direction for `idle_timeout` is closed (a client that stops
//!   reading a response, a silent connection when the header timeout is
//!   longer);
//! - the request-body timeout is a layer of the router (see `router`).

use super::observe::Metrics;
use axum::body::Body;
use axum::Router;
use hyper::body::Incoming;
use hyper_util::rt::{TokioExecutor, TokioIo, TokioTimer};
use hyper_util::server::conn::auto::Builder;
use std::future::Future;
use std::io;
use std::pin::Pin;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::{Duration, Instant};
use tokio::io::{AsyncRead, AsyncWrite, AsyncWriteExt, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{watch, Semaphore};
use tower::ServiceExt;

/// Limits of the connections (all configurable, see `mdle-server serve --help`).
#[derive(Clone, Copy, Debug)]
pub struct ConnLimits {
    /// Open connections served at once.
    pub max_connections: usize,
    /// Time to receive a complete request head once the server waits for one.
    pub header_timeout: Duration,
    /// A connection with no handler running and no byte moved this long is closed.
    pub idle_timeout: Duration,
}

/// Refusals (`503 too_many_connections`) being written at once; beyond, a new
/// connection over the cap is closed without an answer.
const MAX_REFUSING: usize = 64;

/// Serves `app` on `listener` until `shutdown` resolves, then stops accepting,
/// lets every connection finish its current request and waits for them (at
/// most `drain`).
pub async fn serve(
    listener: TcpListener,
    app: Router,
    limits: ConnLimits,
    metrics: Arc<Metrics>,
    shutdown: impl Future<Output = ()> + Send + 'static,
    drain: Duration,
) -> io::Result<()> {
    let slots = Arc::new(Semaphore::new(limits.max_connections.max(1)));
    let refusing = Arc::new(Semaphore::new(MAX_REFUSING));
    // Connections watch `stop_rx`; `done` closes once every connection dropped its receiver.
    let (stop_tx, stop_rx) = watch::channel(false);
    let mut shutdown = std::pin::pin!(shutdown);
    loop {
        let accepted = tokio::select! {
            _ = &mut shutdown => break,
            a = listener.accept() => a,
        };
        let (stream, _addr) = match accepted {
            Ok(a) => a,
            Err(e) => {
                // EMFILE and the like: back off instead of spinning.
                tracing::warn!(error = %e, "accept failed");
                tokio::time::sleep(Duration::from_millis(50)).await;
                continue;
            }
        };
        let _ = stream.set_nodelay(true);
        match slots.clone().try_acquire_owned() {
            Ok(permit) => {
                let app = app.clone();
                let stop = stop_rx.clone();
                let metrics = metrics.clone();
                tokio::spawn(async move {
                    metrics.connections.fetch_add(1, Ordering::Relaxed);
                    serve_connection(stream, app, limits, stop).await;
                    metrics.connections.fetch_sub(1, Ordering::Relaxed);
                    drop(permit);
                });
            }
            Err(_) => {
                metrics.refused_connections.fetch_add(1, Ordering::Relaxed);
                if let Ok(permit) = refusing.clone().try_acquire_owned() {
                    tokio::spawn(async move {
                        refuse(stream).await;
                        drop(permit);
                    });
                }
                // else: dropped, closed at once.
            }
        }
    }
    drop(listener);
    stop_tx.send_replace(true);
    drop(stop_rx);
    let _ = tokio::time::timeout(drain, stop_tx.closed()).await;
    Ok(())
}

/// Answers a connection over the cap with a 503 in our error format and closes it.
async fn refuse(mut stream: TcpStream) {
    let body = serde_json::to_string(&mdle_wire::api::ErrorBody {
        error: mdle_wire::api::ErrorDetail {
            code: mdle_wire::api::ErrorCode::TooManyConnections.to_string(),
            message: "too many open connections; retry later".into(),
            details: serde_json::Value::Null,
        },
    })
    .unwrap_or_default();
    let answer = format!(
        "HTTP/1.1 503 Service Unavailable\r\ncontent-type: application/json\r\n\
         retry-after: 1\r\nconnection: close\r\ncontent-length: {}\r\n\r\n{body}",
        body.len()
    );
    let _ = tokio::time::timeout(Duration::from_secs(1), async {
        stream.write_all(answer.as_bytes()).await?;
        stream.shutdown().await
    })
    .await;
}

/// Milliseconds since `epoch`, for the activity clock of a connection.
fn millis(epoch: Instant) -> u64 {
    u64::try_from(epoch.elapsed().as_millis()).unwrap_or(u64::MAX)
}

async fn serve_connection(
    stream: TcpStream,
    app: Router,
    limits: ConnLimits,
    mut stop: watch::Receiver<bool>,
) {
    let epoch = Instant::now();
    let activity = Arc::new(Activity {
        epoch,
        last: AtomicU64::new(0),
        handlers: AtomicUsize::new(0),
    });
    let io = TokioIo::new(ActiveIo {
        inner: stream,
        activity: activity.clone(),
    });
    let counted = activity.clone();
    let service = hyper::service::service_fn(move |req: hyper::Request<Incoming>| {
        let app = app.clone();
        let activity = counted.clone();
        activity.handlers.fetch_add(1, Ordering::Relaxed);
        async move {
            let r = app.oneshot(req.map(Body::new)).await;
            activity.touch();
            activity.handlers.fetch_sub(1, Ordering::Relaxed);
            r
        }
    });
    let mut builder = Builder::new(TokioExecutor::new());
    builder
        .http1()
        .timer(TokioTimer::new())
        .header_read_timeout(limits.header_timeout);
    let conn = builder.serve_connection_with_upgrades(io, service);
    let mut conn = std::pin::pin!(conn);
    let tick = (limits.idle_timeout / 4).clamp(Duration::from_millis(20), Duration::from_secs(1));
    let mut ticker = tokio::time::interval(tick);
    let mut draining = *stop.borrow();
    if draining {
        conn.as_mut().graceful_shutdown();
    }
    let idle_ms = u64::try_from(limits.idle_timeout.as_millis()).unwrap_or(u64::MAX);
    // Ends with the connection: hyper ends it (client gone, header timeout,
    // drained), or the idle check drops it.
    loop {
        tokio::select! {
            r = conn.as_mut() => {
                if let Err(e) = r {
                    tracing::debug!(error = %e, "connection ended with an error");
                }
                break;
            }
            changed = stop.changed(), if !draining => {
                if changed.is_err() || *stop.borrow() {
                    draining = true;
                    conn.as_mut().graceful_shutdown();
                }
            }
            _ = ticker.tick() => {
                let quiet = millis(epoch).saturating_sub(activity.last.load(Ordering::Relaxed));
                if activity.handlers.load(Ordering::Relaxed) == 0 && quiet >= idle_ms {
                    tracing::debug!(quiet_ms = quiet, "closing an idle connection");
                    break;
                }
            }
        }
    }
}

/// When a connection last moved a byte, and how many handlers run on it.
#[derive(Debug)]
struct Activity {
    epoch: Instant,
    last: AtomicU64,
    handlers: AtomicUsize,
}

impl Activity {
    fn touch(&self) {
        self.last.store(millis(self.epoch), Ordering::Relaxed);
    }
}

/// A stream that records the instant of its last read or written byte.
struct ActiveIo {
    inner: TcpStream,
    activity: Arc<Activity>,
}

impl AsyncRead for ActiveIo {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let before = buf.filled().len();
        let r = Pin::new(&mut self.inner).poll_read(cx, buf);
        if buf.filled().len() > before {
            self.activity.touch();
        }
        r
    }
}

impl AsyncWrite for ActiveIo {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        let r = Pin::new(&mut self.inner).poll_write(cx, buf);
        if matches!(r, Poll::Ready(Ok(n)) if n > 0) {
            self.activity.touch();
        }
        r
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_shutdown(cx)
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        let r = Pin::new(&mut self.inner).poll_write_vectored(cx, bufs);
        if matches!(r, Poll::Ready(Ok(n)) if n > 0) {
            self.activity.touch();
        }
        r
    }

    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }
}

//! The server's edge: accepting connections and serving HTTP/1.1 on them with limits, so that slow
//! or idle clients are closed without affecting the others.
//!
//! - at most [`Edge::max_connections`] connections at a time: further ones wait in the listen
//!   queue until one ends;
//! - a client has [`Edge::header_read_timeout`] to send a request's headers (hyper's timer; it runs
//!   from the moment the connection waits for a request, so it also bounds a silent new
//!   connection);
//! - a connection on which nothing is read or written for [`Edge::idle_timeout`] is closed
//!   (a body trickled a byte at a time, a client that stops reading its answer, a keep-alive
//!   connection left open);
//! - a request's handling (body included) gets the request timeout, then a 408
//!   ([`request_timeout`], a layer in `startup::router`; raw-log uploads are exempt).
//!
//! hyper answers some malformed requests itself (414 URI too long, 431 headers too large) before
//! any request reaches the router: `HeadersOnOwnAnswers` adds the security headers to those.

use axum::Router;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use std::io;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::task::{Context, Poll};
use std::time::{Duration, Instant};
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::Semaphore;

/// The limits of [`serve`] (from `Settings`).
#[derive(Clone, Copy, Debug)]
pub struct Edge {
    /// Time to send a request's headers.
    pub header_read_timeout: Duration,
    /// Time without any bytes in either direction after which a connection is closed.
    pub idle_timeout: Duration,
    /// Connections served at once.
    pub max_connections: usize,
    /// Whether the HSTS header is sent (on the HTTP layer's own answers too).
    pub secure_cookies: bool,
}

/// Serves `router` on `listener` until `shutdown` completes (then stops accepting and lets the
/// open connections finish their requests).
pub async fn serve(
    listener: TcpListener,
    router: Router,
    edge: Edge,
    shutdown: impl std::future::Future<Output = ()> + Send,
) -> io::Result<()> {
    let slots = Arc::new(Semaphore::new(edge.max_connections.max(1)));
    let extra_headers: Arc<[u8]> =
        crate::web::security_headers::raw_lines(edge.secure_cookies).into();
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    tokio::pin!(shutdown);
    loop {
        // A slot first: beyond the limit, connections wait in the kernel's queue.
        let permit = tokio::select! {
            p = slots.clone().acquire_owned() => p.expect("the semaphore is never closed"),
            () = &mut shutdown => break,
        };
        let (stream, addr) = tokio::select! {
            a = listener.accept() => match a {
                Ok(a) => a,
                Err(e) => {
                    // Out of file descriptors and the like: wait a moment instead of spinning.
                    tracing::warn!(error = %e, "accepting a connection failed");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
            () = &mut shutdown => break,
        };
        let svc = router.clone();
        let extra = extra_headers.clone();
        let mut stop = stop_rx.clone();
        tokio::spawn(async move {
            let _permit = permit;
            serve_connection(stream, addr, svc, edge, extra, &mut stop).await;
        });
    }
    let _ = stop_tx.send(true);
    // Wait (bounded) for the connections in progress to finish.
    let all = u32::try_from(edge.max_connections.max(1)).unwrap_or(u32::MAX);
    let _ = tokio::time::timeout(Duration::from_secs(10), slots.acquire_many(all)).await;
    Ok(())
}

async fn serve_connection(
    stream: TcpStream,
    addr: SocketAddr,
    svc: Router,
    edge: Edge,
    extra_headers: Arc<[u8]>,
    stop: &mut tokio::sync::watch::Receiver<bool>,
) {
    let _ = stream.set_nodelay(true);
    let activity = Arc::new(AtomicU64::new(0));
    let started = Instant::now();
    let io = HeadersOnOwnAnswers {
        inner: stream,
        extra: extra_headers,
        activity: activity.clone(),
        started,
    };
    let mut builder = hyper::server::conn::http1::Builder::new();
    builder
        .timer(TokioTimer::new())
        .header_read_timeout(edge.header_read_timeout)
        .keep_alive(true);
    // Requests in progress: a handler working (or waiting for the database) is not idle.
    let busy = Arc::new(AtomicUsize::new(0));
    let counted = {
        let busy = busy.clone();
        tower::service_fn(
            move |mut req: axum::extract::Request<hyper::body::Incoming>| {
                let guard = Busy::new(busy.clone());
                // The client address for `ClientIp`, as axum's `into_make_service_with_connect_info`.
                req.extensions_mut()
                    .insert(axum::extract::ConnectInfo(addr));
                let fut = tower::ServiceExt::oneshot(svc.clone(), req);
                async move {
                    let r = fut.await;
                    drop(guard);
                    r
                }
            },
        )
    };
    let conn = builder.serve_connection(TokioIo::new(io), TowerToHyperService::new(counted));
    tokio::pin!(conn);
    let idle_ms = edge.idle_timeout.as_millis() as u64;
    let mut tick = tokio::time::interval(Duration::from_millis((idle_ms / 4).clamp(10, 1000)));
    let mut stopping = false;
    loop {
        tokio::select! {
            _ = conn.as_mut() => return,
            _ = tick.tick() => {
                let now = started.elapsed().as_millis() as u64;
                if busy.load(Ordering::Relaxed) > 0 {
                    activity.store(now, Ordering::Relaxed);
                } else if now.saturating_sub(activity.load(Ordering::Relaxed)) >= idle_ms {
                    // Dropping the connection closes the socket.
                    tracing::debug!("closing an idle connection");
                    return;
                }
            }
            r = stop.changed(), if !stopping => {
                stopping = true;
                if r.is_ok() {
                    conn.as_mut().graceful_shutdown();
                }
            }
        }
    }
}

/// Counts a request in progress while it lives.
struct Busy(Arc<AtomicUsize>);

impl Busy {
    fn new(n: Arc<AtomicUsize>) -> Busy {
        n.fetch_add(1, Ordering::Relaxed);
        Busy(n)
    }
}

impl Drop for Busy {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::Relaxed);
    }
}

/// Answers 408 when handling a request (reading its body included) takes longer than the
/// request timeout. A raw-log upload is the exception: a 6-hour recording over a slow hospital
/// link may take longer than any fixed bound, and cutting it would lose the upload every time;
/// the idle timeout still closes one that stops sending.
pub async fn request_timeout(
    axum::extract::State(limit): axum::extract::State<Duration>,
    req: axum::extract::Request,
    next: axum::middleware::Next,
) -> axum::response::Response {
    use axum::response::IntoResponse as _;
    if is_raw_log_upload(&req) {
        return next.run(req).await;
    }
    match tokio::time::timeout(limit, next.run(req)).await {
        Ok(r) => r,
        Err(_) => (
            axum::http::StatusCode::REQUEST_TIMEOUT,
            "The request took too long and was stopped. Try again.",
        )
            .into_response(),
    }
}

/// `PUT /api/v1/evaluations/{uuid}/raw-log`.
fn is_raw_log_upload(req: &axum::extract::Request) -> bool {
    req.method() == axum::http::Method::PUT
        && req
            .uri()
            .path()
            .strip_prefix(bioglove_wire::API_PREFIX)
            .is_some_and(|p| p.starts_with("/evaluations/") && p.ends_with("/raw-log"))
}

/// The connection's socket, recording when bytes last moved (for the idle timeout) and adding
/// the security headers to the answers hyper writes on its own.
struct HeadersOnOwnAnswers {
    inner: TcpStream,
    extra: Arc<[u8]>,
    activity: Arc<AtomicU64>,
    started: Instant,
}

impl HeadersOnOwnAnswers {
    fn touch(&self) {
        self.activity
            .store(self.started.elapsed().as_millis() as u64, Ordering::Relaxed);
    }
}

/// True for the head of an answer hyper wrote itself: a 414 or 431 without a body and without
/// the headers the router adds to every answer of its own.
fn is_own_answer(buf: &[u8]) -> bool {
    (buf.starts_with(b"HTTP/1.1 414 ") || buf.starts_with(b"HTTP/1.1 431 "))
        && buf.ends_with(b"\r\n\r\n")
        && !buf
            .windows(b"x-content-type-options".len())
            .any(|w| w.eq_ignore_ascii_case(b"x-content-type-options"))
}

/// `head` with `extra` header lines after its status line.
fn with_headers(head: &[u8], extra: &[u8]) -> Vec<u8> {
    let split = head
        .windows(2)
        .position(|w| w == b"\r\n")
        .map_or(head.len(), |i| i + 2);
    let mut out = Vec::with_capacity(head.len() + extra.len());
    out.extend_from_slice(&head[..split]);
    out.extend_from_slice(extra);
    out.extend_from_slice(&head[split..]);
    out
}

impl AsyncRead for HeadersOnOwnAnswers {
    fn poll_read(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let this = self.get_mut();
        let before = buf.filled().len();
        let r = Pin::new(&mut this.inner).poll_read(cx, buf);
        if matches!(r, Poll::Ready(Ok(()))) && buf.filled().len() > before {
            this.touch();
        }
        r
    }
}

impl AsyncWrite for HeadersOnOwnAnswers {
    fn poll_write(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        let this = self.get_mut();
        if is_own_answer(buf) {
            // Such an answer ends the connection: write it whole, with the headers, then report
            // the original length as written.
            let full = with_headers(buf, &this.extra);
            let mut written = 0;
            while written < full.len() {
                match Pin::new(&mut this.inner).poll_write(cx, &full[written..]) {
                    Poll::Ready(Ok(0)) => return Poll::Ready(Err(io::ErrorKind::WriteZero.into())),
                    Poll::Ready(Ok(n)) => written += n,
                    Poll::Ready(Err(e)) => return Poll::Ready(Err(e)),
                    // A short error answer fits the socket's buffer; if not, give up on it.
                    Poll::Pending => return Poll::Ready(Err(io::ErrorKind::WouldBlock.into())),
                }
            }
            this.touch();
            return Poll::Ready(Ok(buf.len()));
        }
        let r = Pin::new(&mut this.inner).poll_write(cx, buf);
        if matches!(r, Poll::Ready(Ok(n)) if n > 0) {
            this.touch();
        }
        r
    }

    fn poll_flush(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().inner).poll_flush(cx)
    }

    fn poll_shutdown(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().inner).poll_shutdown(cx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_http_layers_own_answers_get_headers() {
        let own =
            b"HTTP/1.1 431 Request Header Fields Too Large\r\ncontent-length: 0\r\ndate: x\r\n\r\n";
        assert!(is_own_answer(own));
        let out = with_headers(own, b"x-frame-options: DENY\r\n");
        assert!(out.starts_with(
            b"HTTP/1.1 431 Request Header Fields Too Large\r\nx-frame-options: DENY\r\ncontent-length: 0"
        ));
        assert!(!is_own_answer(
            b"HTTP/1.1 414 URI Too Long\r\nx-content-type-options: nosniff\r\n\r\n"
        ));
        assert!(!is_own_answer(
            b"HTTP/1.1 200 OK\r\ncontent-length: 0\r\n\r\n"
        ));
        assert!(!is_own_answer(b"HTTP/1.1 431 partial head"));
    }
}

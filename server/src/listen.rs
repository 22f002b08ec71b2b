//! The HTTP listener: hyper's HTTP/1 connections under three limits, so that slow or
//! idle clients cannot hold the server's sockets (and file descriptors) for long:
//! - a header-read timeout: a request's head must arrive within it (hyper's timer also
//!   runs while a keep-alive connection waits for its next request, so it closes idle
//!   connections too);
//! - an idle timeout: a connection with a request open but no byte moving either way
//!   (a client that stopped reading or sending) is closed;
//! - a connection limit: when it is reached, or when the process runs out of file
//!   descriptors, the connection idle longest (no request open) is closed to make room.
//!
//! Requests still pass the application's own 30 s timeout; a live stream (SSE) is a
//! request open for as long as the client listens, kept alive by its own comments.

use std::collections::HashMap;
use std::future::Future;
use std::io;
use std::pin::Pin;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};
use std::time::{Duration, Instant};

use axum::body::{Body, Bytes};
use axum::Router;
use hyper::body::{Frame, Incoming, SizeHint};
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::server::graceful::GracefulShutdown;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{Notify, Semaphore};
use tower::ServiceExt;

#[derive(Clone, Copy, Debug)]
pub struct Limits {
    pub max_connections: usize,
    pub header_timeout: Duration,
    pub idle_timeout: Duration,
}

/// File descriptors kept free of connections: the database (a file, its WAL and shm
/// per pooled connection), static files being served, standard streams.
const RESERVED_FDS: u64 = 64;
/// How long a new connection waits for a free slot when every connection is busy.
const FULL_WAIT: Duration = Duration::from_secs(1);
/// How long shutdown waits for open requests (live streams never end by themselves).
const SHUTDOWN_GRACE: Duration = Duration::from_secs(5);

/// The connection limit that the open-file limit allows, at most `wanted`.
pub fn connection_limit(wanted: usize) -> usize {
    let soft = rustix::process::getrlimit(rustix::process::Resource::Nofile).current;
    match soft {
        Some(n) => wanted.min(n.saturating_sub(RESERVED_FDS).max(8) as usize),
        None => wanted,
    }
}

/// Serves `app` on `listener` until `shutdown` resolves, then lets open requests finish
/// for a few seconds.
pub async fn serve(
    listener: TcpListener,
    app: Router,
    limits: Limits,
    shutdown: impl Future<Output = ()>,
) {
    let registry = Arc::new(Registry::new());
    let slots = Arc::new(Semaphore::new(limits.max_connections.max(1)));
    let graceful = GracefulShutdown::new();
    let mut http = hyper::server::conn::http1::Builder::new();
    http.timer(TokioTimer::new()).header_read_timeout(limits.header_timeout);
    tokio::pin!(shutdown);
    loop {
        let stream = tokio::select! {
            _ = &mut shutdown => break,
            accepted = listener.accept() => match accepted {
                Ok((stream, _peer)) => stream,
                Err(e) => {
                    if is_out_of_descriptors(&e) {
                        registry.close_longest_idle();
                        tracing::warn!("accept: {e}; closed the connection idle longest");
                        tokio::time::sleep(Duration::from_millis(20)).await;
                    } else if !is_connection_error(&e) {
                        tracing::error!("accept: {e}");
                        tokio::time::sleep(Duration::from_millis(100)).await;
                    }
                    continue;
                }
            },
        };
        let slot = match slots.clone().try_acquire_owned() {
            Ok(slot) => slot,
            Err(_) => {
                registry.close_longest_idle();
                match tokio::time::timeout(FULL_WAIT, slots.clone().acquire_owned()).await {
                    Ok(Ok(slot)) => slot,
                    _ => {
                        tracing::warn!(
                            "{} connections, all with a request open: refused one",
                            limits.max_connections
                        );
                        continue;
                    }
                }
            }
        };
        let _ = stream.set_nodelay(true);
        let (id, conn) = registry.add();
        let service = hyper::service::service_fn({
            let app = app.clone();
            let conn = conn.clone();
            move |req: hyper::Request<Incoming>| {
                let open = OpenRequest::start(conn.clone());
                let app = app.clone();
                async move {
                    let response = app.oneshot(req.map(Body::new)).await?;
                    Ok::<_, std::convert::Infallible>(
                        response.map(|body| TrackedBody { inner: body, _open: open }),
                    )
                }
            }
        });
        let io = TokioIo::new(Metered { inner: stream, conn: conn.clone() });
        let connection = graceful.watch(http.serve_connection(io, service));
        let registry = registry.clone();
        let idle_timeout = limits.idle_timeout;
        tokio::spawn(async move {
            tokio::pin!(connection);
            let check = idle_timeout.min(Duration::from_secs(1));
            loop {
                tokio::select! {
                    result = &mut connection => {
                        if let Err(e) = result {
                            tracing::debug!("connection closed: {e}");
                        }
                        break;
                    }
                    _ = conn.close.notified() => break,
                    _ = tokio::time::sleep(check) => {
                        if conn.open_requests.load(Ordering::Acquire) > 0
                            && conn.since_io() >= idle_timeout
                        {
                            tracing::debug!("closing a connection idle for {idle_timeout:?}");
                            break;
                        }
                    }
                }
            }
            registry.remove(id);
            drop(slot);
        });
    }
    drop(listener);
    if tokio::time::timeout(SHUTDOWN_GRACE, graceful.shutdown()).await.is_err() {
        tracing::info!("closing the connections still open after {SHUTDOWN_GRACE:?}");
    }
}

/// An error of the one connection being accepted, not of the listener.
fn is_connection_error(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::ConnectionRefused
            | io::ErrorKind::ConnectionAborted
            | io::ErrorKind::ConnectionReset
    )
}

fn is_out_of_descriptors(e: &io::Error) -> bool {
    // EMFILE (the process's limit), ENFILE (the system's), ENOBUFS, ENOMEM.
    matches!(e.raw_os_error(), Some(24 | 23 | 105 | 12))
}

/// One open connection, as the accept loop sees it.
struct Conn {
    epoch: Instant,
    /// Requests whose response has not been sent in full (a live stream stays open).
    open_requests: AtomicUsize,
    /// Milliseconds after `epoch` when the last request ended (or the connection opened).
    idle_since_ms: AtomicU64,
    /// Milliseconds after `epoch` when a byte last moved either way.
    last_io_ms: AtomicU64,
    close: Notify,
}

impl Conn {
    fn now_ms(&self) -> u64 {
        self.epoch.elapsed().as_millis() as u64
    }
    fn since_io(&self) -> Duration {
        Duration::from_millis(self.now_ms().saturating_sub(self.last_io_ms.load(Ordering::Relaxed)))
    }
}

struct Registry {
    epoch: Instant,
    next_id: AtomicU64,
    conns: Mutex<HashMap<u64, Arc<Conn>>>,
}

impl Registry {
    fn new() -> Self {
        Registry { epoch: Instant::now(), next_id: AtomicU64::new(0), conns: Mutex::default() }
    }

    fn add(&self) -> (u64, Arc<Conn>) {
        let now = self.epoch.elapsed().as_millis() as u64;
        let conn = Arc::new(Conn {
            epoch: self.epoch,
            open_requests: AtomicUsize::new(0),
            idle_since_ms: AtomicU64::new(now),
            last_io_ms: AtomicU64::new(now),
            close: Notify::new(),
        });
        let id = self.next_id.fetch_add(1, Ordering::Relaxed);
        self.conns.lock().unwrap_or_else(|p| p.into_inner()).insert(id, conn.clone());
        (id, conn)
    }

    fn remove(&self, id: u64) {
        self.conns.lock().unwrap_or_else(|p| p.into_inner()).remove(&id);
    }

    /// Closes the connection with no request open that has been so longest; false if
    /// every connection has a request open. Closing one loses nothing: it has sent no
    /// request, or no more than part of a request's head.
    fn close_longest_idle(&self) -> bool {
        let mut conns = self.conns.lock().unwrap_or_else(|p| p.into_inner());
        let longest = conns
            .iter()
            .filter(|(_, c)| c.open_requests.load(Ordering::Acquire) == 0)
            .min_by_key(|(_, c)| c.idle_since_ms.load(Ordering::Relaxed))
            .map(|(id, _)| *id);
        match longest.and_then(|id| conns.remove(&id)) {
            Some(conn) => {
                conn.close.notify_one();
                true
            }
            None => false,
        }
    }
}

/// A request of a connection, from its head until its response body is sent or dropped.
struct OpenRequest(Arc<Conn>);

impl OpenRequest {
    fn start(conn: Arc<Conn>) -> Self {
        conn.open_requests.fetch_add(1, Ordering::AcqRel);
        OpenRequest(conn)
    }
}

impl Drop for OpenRequest {
    fn drop(&mut self) {
        self.0.idle_since_ms.store(self.0.now_ms(), Ordering::Relaxed);
        self.0.open_requests.fetch_sub(1, Ordering::AcqRel);
    }
}

/// A response body that keeps its request open until it is sent or dropped.
struct TrackedBody {
    inner: Body,
    _open: OpenRequest,
}

impl hyper::body::Body for TrackedBody {
    type Data = Bytes;
    type Error = axum::Error;

    fn poll_frame(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Bytes>, axum::Error>>> {
        Pin::new(&mut self.get_mut().inner).poll_frame(cx)
    }
    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }
    fn size_hint(&self) -> SizeHint {
        self.inner.size_hint()
    }
}

/// A socket that notes when a byte last moved, for the idle timeout.
struct Metered {
    inner: TcpStream,
    conn: Arc<Conn>,
}

impl Metered {
    fn moved<T>(&self, poll: &Poll<io::Result<T>>, moved: impl FnOnce(&T) -> bool) {
        if let Poll::Ready(Ok(v)) = poll {
            if moved(v) {
                self.conn.last_io_ms.store(self.conn.now_ms(), Ordering::Relaxed);
            }
        }
    }
}

impl AsyncRead for Metered {
    fn poll_read(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let this = self.get_mut();
        let before = buf.filled().len();
        let poll = Pin::new(&mut this.inner).poll_read(cx, buf);
        let after = buf.filled().len();
        this.moved(&poll, |_| after > before);
        poll
    }
}

impl AsyncWrite for Metered {
    fn poll_write(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        let this = self.get_mut();
        let poll = Pin::new(&mut this.inner).poll_write(cx, buf);
        this.moved(&poll, |n| *n > 0);
        poll
    }
    fn poll_write_vectored(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        let this = self.get_mut();
        let poll = Pin::new(&mut this.inner).poll_write_vectored(cx, bufs);
        this.moved(&poll, |n| *n > 0);
        poll
    }
    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }
    fn poll_flush(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().inner).poll_flush(cx)
    }
    fn poll_shutdown(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().inner).poll_shutdown(cx)
    }
}

//! Shared state and the whole HTTP application: API, OpenAPI document,
//! static dashboard, and the layers every request passes (the access checks of
//! [`guard`], body limit, timeout, panic catcher).
//!
//! Access: the server answers only to its own name (on a loopback address: `Host` is
//! `localhost`, `127.0.0.1`, `[::1]` or the bound address, with the server's port or
//! none, so a page on another name that resolves to 127.0.0.1 reads nothing: DNS
//! rebinding). A mutating request (POST, PUT, PATCH, DELETE) with a body must say
//! `Content-Type: application/json`, which a cross-site form cannot send (one without a
//! body, such as a cancel, may say none, but never another type), and, unless it carries
//! the server's token, an `Origin` (sent by every browser) naming the same host as
//! `Host`; a request without `Origin` is not from a browser page. With `--token`, a
//! mutating request must carry it. Other methods (TRACE, CONNECT, ...) reach the router,
//! which answers 405.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use axum::extract::{DefaultBodyLimit, Request, State};
use axum::http::{header, HeaderMap, Method, StatusCode, Uri};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{any, get};
use axum::{Json, Router};
use landing_db::Db;
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::services::{ServeDir, ServeFile};
use tower_http::timeout::TimeoutLayer;

use crate::api;
use crate::api::error::ApiError;
use crate::jobs::Jobs;
use crate::studies::Studies;
use crate::token::AccessToken;

/// Largest accepted request body.
pub const MAX_BODY_BYTES: usize = 1 << 20;
/// Longest accepted request path; longer is a 414.
pub const MAX_PATH_BYTES: usize = 2048;
/// Longest path segment: no file or resource has a longer name (the file systems' limit
/// is 255 bytes), so a longer one is a 404 without a look.
pub const MAX_SEGMENT_BYTES: usize = 255;
/// Every request but the live streams (whose response starts at once) must answer within this.
pub const REQUEST_TIMEOUT: Duration = Duration::from_secs(30);

#[derive(Clone)]
pub struct AppState {
    pub db: Db,
    pub jobs: Jobs,
    pub studies: Studies,
    pub web_dir: PathBuf,
    pub token: Option<AccessToken>,
    /// The address the server listens on (the port chosen, when 0 was asked for).
    pub listen_addr: SocketAddr,
}

pub fn build(state: AppState) -> Router {
    let (api_router, openapi) = api::router();
    let openapi = Arc::new(openapi);
    // The wasm build ships a `.gz` next to the module (scripts/build-wasm.sh): 4.3 MB -> 1.3 MB on the wire.
    let static_files = ServeDir::new(&state.web_dir)
        .precompressed_gzip()
        .not_found_service(ServeFile::new(state.web_dir.join("index.html")));
    // A shared replay link: the page re-simulates the recording named in its path.
    let replay_page = ServeFile::new(state.web_dir.join("replay.html"));
    Router::new()
        .merge(api_router)
        .route_service("/replay/{id}", replay_page)
        .route("/api/openapi.json", get(move || async move { Json(openapi.as_ref().clone()) }))
        .route("/api/{*rest}", any(api_not_found))
        .fallback_service(static_files)
        .layer(middleware::from_fn_with_state(state.clone(), guard))
        .layer(DefaultBodyLimit::max(MAX_BODY_BYTES))
        .layer(TimeoutLayer::with_status_code(StatusCode::REQUEST_TIMEOUT, REQUEST_TIMEOUT))
        .layer(CatchPanicLayer::custom(|_| {
            tracing::error!("a request handler panicked");
            ApiError::Internal(anyhow::anyhow!("handler panicked")).into_response()
        }))
        .with_state(state)
}

async fn api_not_found() -> ApiError {
    ApiError::NotFound("API endpoint".into())
}

/// The access checks of every request (see the module's documentation), in the order:
/// path length, `Host`, token, `Origin`, `Content-Type`.
async fn guard(State(s): State<AppState>, req: Request, next: Next) -> Response {
    match check(&s, req.method(), req.uri(), req.headers()) {
        Ok(()) => next.run(req).await,
        Err(e) => e.into_response(),
    }
}

fn check(s: &AppState, method: &Method, uri: &Uri, headers: &HeaderMap) -> Result<(), ApiError> {
    let path = uri.path();
    if path.len() > MAX_PATH_BYTES {
        return Err(ApiError::UriTooLong { limit_bytes: MAX_PATH_BYTES });
    }
    if path.split('/').any(|segment| segment.len() > MAX_SEGMENT_BYTES) {
        return Err(ApiError::NotFound("path with a segment over 255 bytes".into()));
    }
    let host = headers.get(header::HOST).and_then(|v| v.to_str().ok());
    if s.listen_addr.ip().is_loopback() {
        if let Some(host) = host.filter(|h| !is_own_loopback_name(h, s.listen_addr)) {
            return Err(ApiError::MisdirectedRequest(format!(
                "Host `{host}` is not this server; open it as http://{}",
                s.listen_addr
            )));
        }
    }
    if !matches!(*method, Method::POST | Method::PUT | Method::PATCH | Method::DELETE) {
        return Ok(());
    }
    let token_given = match &s.token {
        None => false,
        Some(token) => {
            if !bearer_matches(headers, token) {
                return Err(ApiError::Unauthorized);
            }
            true
        }
    };
    if !token_given {
        if let Some(origin) = headers.get(header::ORIGIN) {
            let same = origin.to_str().ok().zip(host).is_some_and(|(o, h)| same_origin(o, h));
            if !same {
                return Err(ApiError::Forbidden(format!(
                    "a request from another site (Origin {}) cannot change anything here",
                    origin.to_str().unwrap_or("not text")
                )));
            }
        }
    }
    let typed = headers.contains_key(header::CONTENT_TYPE);
    if (typed || has_body(headers)) && !api::extract::is_json_content_type(headers) {
        return Err(api::extract::not_json());
    }
    Ok(())
}

/// Whether the request carries a body: a non-zero `Content-Length`, or any
/// `Transfer-Encoding` (a chunked body may be empty, but then it had no reason to be sent).
fn has_body(headers: &HeaderMap) -> bool {
    headers.contains_key(header::TRANSFER_ENCODING)
        || headers
            .get(header::CONTENT_LENGTH)
            .is_some_and(|v| v.to_str().ok().and_then(|v| v.trim().parse::<u64>().ok()) != Some(0))
}

/// Whether `Authorization` is `Bearer <token>` (the scheme in any case), the token
/// compared in constant time (its length aside).
fn bearer_matches(headers: &HeaderMap, token: &AccessToken) -> bool {
    headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.split_once(' '))
        .filter(|(scheme, _)| scheme.eq_ignore_ascii_case("bearer"))
        .is_some_and(|(_, given)| token.matches(given))
}

/// A `Host` (name and optional port) split into its name, lower-cased, and port.
fn split_host(host: &str) -> Option<(String, Option<u16>)> {
    let authority: axum::http::uri::Authority = host.parse().ok()?;
    if authority.as_str().contains('@') {
        return None;
    }
    Some((authority.host().to_ascii_lowercase(), authority.port_u16()))
}

/// Whether `host` names this loopback server: a loopback name or the bound address,
/// with the server's port or none.
fn is_own_loopback_name(host: &str, listen: SocketAddr) -> bool {
    let Some((name, port)) = split_host(host) else { return false };
    let bound = match listen {
        SocketAddr::V4(a) => a.ip().to_string(),
        SocketAddr::V6(a) => format!("[{}]", a.ip()),
    };
    let name_ok = matches!(name.as_str(), "localhost" | "127.0.0.1" | "[::1]") || name == bound;
    name_ok && port.is_none_or(|p| p == listen.port())
}

/// Whether `origin` (`scheme://name[:port]`) names the host that `host` does; a `Host`
/// without a port stands for the origin scheme's default (a proxy in front may speak https).
fn same_origin(origin: &str, host: &str) -> bool {
    let Ok(origin) = origin.parse::<Uri>() else { return false };
    let default_port = match origin.scheme_str() {
        Some("http") => 80,
        Some("https") => 443,
        _ => return false,
    };
    let Some(authority) = origin.authority() else { return false };
    if origin.path() != "/" && !origin.path().is_empty() {
        return false;
    }
    let Some((host_name, host_port)) = split_host(host) else { return false };
    authority.host().eq_ignore_ascii_case(&host_name)
        && authority.port_u16().unwrap_or(default_port) == host_port.unwrap_or(default_port)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loopback_names_with_the_servers_port_or_none() {
        let listen: SocketAddr = "127.0.0.1:8080".parse().unwrap();
        for ok in ["localhost", "localhost:8080", "LOCALHOST:8080", "127.0.0.1:8080", "[::1]:8080"]
        {
            assert!(is_own_loopback_name(ok, listen), "{ok}");
        }
        for bad in [
            "evil.example",
            "evil.example:8080",
            "localhost:8081",
            "127.0.0.2:8080",
            "",
            "a@localhost:8080",
        ] {
            assert!(!is_own_loopback_name(bad, listen), "{bad}");
        }
    }

    #[test]
    fn an_origin_is_the_same_when_it_names_the_host() {
        assert!(same_origin("http://127.0.0.1:8080", "127.0.0.1:8080"));
        assert!(same_origin("http://LocalHost:8080", "localhost:8080"));
        assert!(same_origin("https://lab.example", "lab.example"));
        assert!(same_origin("http://lab.example:80", "lab.example"));
        assert!(!same_origin("http://evil.example", "127.0.0.1:8080"));
        assert!(!same_origin("http://localhost:8081", "localhost:8080"));
        assert!(!same_origin("null", "localhost:8080"));
        assert!(!same_origin("file://", "localhost:8080"));
    }

    #[test]
    fn the_bearer_token_must_match_exactly() {
        let token = AccessToken::parse("secret-token").unwrap();
        let mut h = HeaderMap::new();
        assert!(!bearer_matches(&h, &token));
        h.insert(header::AUTHORIZATION, "Bearer secret-token".parse().unwrap());
        assert!(bearer_matches(&h, &token));
        h.insert(header::AUTHORIZATION, "bearer secret-token".parse().unwrap());
        assert!(bearer_matches(&h, &token));
        h.insert(header::AUTHORIZATION, "Bearer secret-token2".parse().unwrap());
        assert!(!bearer_matches(&h, &token));
        h.insert(header::AUTHORIZATION, "Bearer secret-toke".parse().unwrap());
        assert!(!bearer_matches(&h, &token));
        h.insert(header::AUTHORIZATION, "Basic secret-token".parse().unwrap());
        assert!(!bearer_matches(&h, &token));
    }
}

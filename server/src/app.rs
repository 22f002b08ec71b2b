//! Shared state and the whole HTTP application: API, OpenAPI document,
//! static dashboard, and the layers every request passes (auth for mutating
//! requests, body limit, timeout, panic catcher).

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use axum::extract::{DefaultBodyLimit, Request, State};
use axum::http::{Method, StatusCode};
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

/// Largest accepted request body.
pub const MAX_BODY_BYTES: usize = 1 << 20;
/// Every request but the live streams (whose response starts at once) must answer within this.
pub const REQUEST_TIMEOUT: Duration = Duration::from_secs(30);

#[derive(Clone)]
pub struct AppState {
    pub db: Db,
    pub jobs: Jobs,
    pub web_dir: PathBuf,
    pub token: Option<Arc<str>>,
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
        .layer(middleware::from_fn_with_state(state.clone(), require_token))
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

/// With a token configured, every mutating request must carry it.
async fn require_token(State(s): State<AppState>, req: Request, next: Next) -> Response {
    let mutating = !matches!(*req.method(), Method::GET | Method::HEAD | Method::OPTIONS);
    if let (true, Some(token)) = (mutating, s.token.as_deref()) {
        let ok = req
            .headers()
            .get(axum::http::header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.strip_prefix("Bearer "))
            .is_some_and(|given| given == token);
        if !ok {
            return ApiError::Unauthorized.into_response();
        }
    }
    next.run(req).await
}

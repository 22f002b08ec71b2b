//! `landing-lab serve`: the HTTP server. Only this crate knows HTTP and JSON
//! transport; it serves the dashboard (static files and the wasm build) and a
//! small JSON API.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{bail, Context};
use axum::extract::State;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use landing_sim::SimConfig;
use serde_json::json;
use tower_http::services::{ServeDir, ServeFile};
use tower_http::timeout::TimeoutLayer;

use crate::cli::ServeArgs;

#[derive(Clone)]
struct AppState {
    web_dir: PathBuf,
}

pub fn run(args: ServeArgs) -> anyhow::Result<()> {
    let index = args.web_dir.join("index.html");
    if !index.is_file() {
        bail!("--web-dir {}: no index.html there (run from the repository root, or pass --web-dir)", args.web_dir.display());
    }
    if !args.web_dir.join("pkg").is_dir() {
        eprintln!("warning: {}/pkg is missing: build the wasm first (scripts/build-wasm.sh); the page cannot run without it", args.web_dir.display());
    }
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()))
        .with_writer(std::io::stderr)
        .init();
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    rt.block_on(serve(args))
}

async fn serve(args: ServeArgs) -> anyhow::Result<()> {
    let state = AppState { web_dir: args.web_dir.clone() };
    let app = router(state);
    let listener = tokio::net::TcpListener::bind(SocketAddr::new(args.host, args.port))
        .await
        .with_context(|| format!("cannot bind {}:{}", args.host, args.port))?;
    let addr = listener.local_addr()?;
    // Tests and scripts read this line to find the port.
    println!("listening on http://{addr}");
    use std::io::Write;
    std::io::stdout().flush().ok();
    axum::serve(listener, app).with_graceful_shutdown(shutdown_signal()).await?;
    Ok(())
}

fn router(state: AppState) -> Router {
    let static_files = ServeDir::new(&state.web_dir).not_found_service(ServeFile::new(state.web_dir.join("index.html")));
    Router::new()
        .route("/api/health", get(health))
        .route("/api/sim/default-config", get(default_config))
        .route("/api/{*rest}", get(api_not_found).post(api_not_found))
        .with_state(state)
        .fallback_service(static_files)
        .layer(TimeoutLayer::with_status_code(StatusCode::REQUEST_TIMEOUT, Duration::from_secs(30)))
}

async fn health(State(state): State<AppState>) -> Json<serde_json::Value> {
    Json(json!({
        "status": "ok",
        "version": env!("CARGO_PKG_VERSION"),
        "wasm_built": state.web_dir.join("pkg").is_dir(),
    }))
}

/// The simulator's default configuration, so clients can start from it.
async fn default_config() -> Json<serde_json::Value> {
    Json(json!({
        "default": SimConfig::default(),
        "scenario_a": SimConfig::scenario_a(),
        "scenario_b": SimConfig::scenario_b(),
        "test_speeds_mps": [0.0, 0.2, 0.5, 1.0],
    }))
}

async fn api_not_found() -> Response {
    (StatusCode::NOT_FOUND, Json(json!({"error": "no such API endpoint"}))).into_response()
}

async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        if let Ok(mut s) = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            s.recv().await;
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! { _ = ctrl_c => {}, _ = term => {} }
}

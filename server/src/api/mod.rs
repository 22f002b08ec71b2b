//! The JSON API under `/api`: routes and their OpenAPI document, built from
//! the same annotations (utoipa-axum), so the document cannot drift from the
//! routes.

pub mod compare;
pub mod error;
pub mod evaluations;
pub mod extract;
pub mod meta;
pub mod recordings;
pub mod replay;
pub mod runs;

use utoipa::OpenApi;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use crate::app::AppState;

#[derive(OpenApi)]
#[openapi(
    info(title = "Landing Lab API", description = "Launch, watch, compare and keep UAV landing training runs."),
    tags((name = "runs"), (name = "evaluations"), (name = "recordings"), (name = "meta")),
    components(schemas(error::ErrorBody))
)]
struct ApiDoc;

/// The API router and its OpenAPI document.
pub fn router() -> (axum::Router<AppState>, utoipa::openapi::OpenApi) {
    OpenApiRouter::with_openapi(ApiDoc::openapi())
        .routes(routes!(runs::create_run, runs::list_runs))
        .routes(routes!(runs::get_run, runs::delete_run))
        .routes(routes!(runs::list_episodes))
        .routes(routes!(runs::list_checkpoints))
        .routes(routes!(runs::get_checkpoint))
        .routes(routes!(runs::cancel_run))
        .routes(routes!(runs::run_events))
        .routes(routes!(evaluations::start_evaluation, evaluations::list_run_evaluations))
        .routes(routes!(evaluations::get_evaluation))
        .routes(routes!(evaluations::list_evaluation_recordings))
        .routes(routes!(compare::compare))
        .routes(routes!(recordings::create_recording))
        .routes(routes!(recordings::get_recording))
        .routes(routes!(recordings::submit_advice, recordings::advice_counts))
        .routes(routes!(meta::health))
        .routes(routes!(meta::default_config))
        .split_for_parts()
}

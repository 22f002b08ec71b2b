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
    info(title = "Landing Lab API", description = "Launch, watch, compare and keep UAV landing training runs. \
        A mutating request (POST, DELETE) needs `Content-Type: application/json`, and either the server's \
        bearer token or, from a browser, an `Origin` of the server's own host; with `--token`, the token."),
    tags((name = "runs"), (name = "evaluations"), (name = "recordings"), (name = "meta")),
    components(schemas(error::ErrorBody))
)]
struct ApiDoc;

/// Declares the bearer scheme and, on every mutating operation, what app.rs's access
/// checks answer: the token is optional (needed when the server was started with one).
/// Applied once the routes are in the document.
struct MutatingRequests;

impl utoipa::Modify for MutatingRequests {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        use utoipa::openapi::security::{
            Http, HttpAuthScheme, SecurityRequirement, SecurityScheme,
        };
        use utoipa::openapi::{ContentBuilder, Ref, ResponseBuilder};
        let components = openapi.components.get_or_insert_with(Default::default);
        components
            .add_security_scheme("bearer", SecurityScheme::Http(Http::new(HttpAuthScheme::Bearer)));
        let answers = [
            ("401", "The server has a token and the request does not carry it"),
            ("403", "A browser request from another origin"),
            ("413", "The body is over 1 MiB"),
            ("415", "Content-Type is not application/json"),
        ];
        for item in openapi.paths.paths.values_mut() {
            for op in [&mut item.post, &mut item.delete, &mut item.put, &mut item.patch]
                .into_iter()
                .flatten()
            {
                op.security = Some(vec![
                    SecurityRequirement::default(),
                    SecurityRequirement::new("bearer", Vec::<String>::new()),
                ]);
                for (code, text) in answers {
                    let body = ContentBuilder::new()
                        .schema(Some(Ref::from_schema_name("ErrorBody")))
                        .build();
                    op.responses.responses.entry(code.to_string()).or_insert_with(|| {
                        ResponseBuilder::new()
                            .description(text)
                            .content("application/json", body)
                            .build()
                            .into()
                    });
                }
            }
        }
    }
}

/// The API router and its OpenAPI document.
pub fn router() -> (axum::Router<AppState>, utoipa::openapi::OpenApi) {
    let (router, mut openapi) = OpenApiRouter::with_openapi(ApiDoc::openapi())
        .routes(routes!(runs::create_run, runs::list_runs))
        .routes(routes!(runs::get_run, runs::delete_run))
        .routes(routes!(runs::list_episodes))
        .routes(routes!(runs::list_checkpoints))
        .routes(routes!(runs::get_checkpoint))
        .routes(routes!(runs::cancel_run))
        .routes(routes!(runs::resume_run))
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
        .split_for_parts();
    utoipa::Modify::modify(&MutatingRequests, &mut openapi);
    (router, openapi)
}

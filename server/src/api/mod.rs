//! The JSON API under `/api`: routes and their OpenAPI document, built from
//! the same annotations (utoipa-axum), so the document cannot drift from the
//! routes.

pub mod compare;
pub mod error;
pub mod evaluations;
pub mod exports;
pub mod extract;
pub mod meta;
pub mod recordings;
pub mod replay;
pub mod runs;
pub mod schemas;
pub mod studies;

use utoipa::OpenApi;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use crate::app::AppState;

#[derive(OpenApi)]
#[openapi(
    info(title = "Landing Lab API", description = "Launch, watch, compare and keep UAV landing training runs. \
        A mutating request (POST, PATCH, DELETE) needs `Content-Type: application/json`, and either the server's \
        bearer token or, from a browser, an `Origin` of the server's own host; with `--token`, the token."),
    tags((name = "runs"), (name = "evaluations"), (name = "studies"), (name = "recordings"), (name = "meta")),
    components(schemas(error::ErrorBody, landing_learn::Algo, landing_learn::Scenario, landing_vision::config::DetectorKind, landing_vision::config::DepthKind, landing_vision::config::VelocityKind))
)]
struct ApiDoc;

/// What app.rs's checks and the extractors answer on every operation, declared once the
/// routes are in the document: the bearer scheme and 401/403/413/415 on mutating
/// operations (the token is optional: needed when the server was started with one), 400
/// where a parameter or body can be malformed, 414/421 everywhere, 503 where the store is
/// read or written.
struct CommonAnswers;

impl utoipa::Modify for CommonAnswers {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        use utoipa::openapi::security::{
            Http, HttpAuthScheme, SecurityRequirement, SecurityScheme,
        };
        use utoipa::openapi::{ContentBuilder, Ref, ResponseBuilder};
        let components = openapi.components.get_or_insert_with(Default::default);
        components
            .add_security_scheme("bearer", SecurityScheme::Http(Http::new(HttpAuthScheme::Bearer)));
        const MUTATING: [(&str, &str); 4] = [
            ("401", "The server has a token and the request does not carry it"),
            ("403", "A browser request from another origin"),
            ("413", "The body is over 1 MiB"),
            ("415", "Content-Type is not application/json (a request without a body may omit it)"),
        ];
        const EVERY: [(&str, &str); 2] = [
            ("414", "The path is over 2048 bytes"),
            ("421", "`Host` names another server than this one (DNS rebinding)"),
        ];
        const MALFORMED: (&str, &str) = (
            "400",
            "A path or query parameter not of its type or range, or a body that is not JSON",
        );
        const STORE: (&str, &str) =
            ("503", "The store cannot be read or written now (disk full or failing)");
        for (path, item) in openapi.paths.paths.iter_mut() {
            let touches_store = !(path == "/api/health" || path.starts_with("/api/sim/"));
            let ops = [
                (false, &mut item.get),
                (false, &mut item.head),
                (true, &mut item.post),
                (true, &mut item.delete),
                (true, &mut item.put),
                (true, &mut item.patch),
            ];
            for (mutating, op) in ops {
                let Some(op) = op.as_mut() else { continue };
                let mut answers: Vec<(&str, &str)> = EVERY.to_vec();
                if mutating {
                    op.security = Some(vec![
                        SecurityRequirement::default(),
                        SecurityRequirement::new("bearer", Vec::<String>::new()),
                    ]);
                    answers.extend(MUTATING);
                }
                if op.parameters.as_ref().is_some_and(|p| !p.is_empty())
                    || op.request_body.is_some()
                {
                    answers.push(MALFORMED);
                }
                if touches_store {
                    answers.push(STORE);
                }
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
        .routes(routes!(runs::get_run, runs::update_run, runs::delete_run))
        .routes(routes!(runs::list_episodes))
        .routes(routes!(runs::list_checkpoints))
        .routes(routes!(exports::run_config))
        .routes(routes!(exports::run_metrics_csv))
        .routes(routes!(exports::run_metrics_jsonl))
        .routes(routes!(runs::get_checkpoint))
        .routes(routes!(runs::cancel_run))
        .routes(routes!(runs::resume_run))
        .routes(routes!(runs::run_events))
        .routes(routes!(evaluations::start_evaluation, evaluations::list_run_evaluations))
        .routes(routes!(evaluations::get_evaluation))
        .routes(routes!(evaluations::list_evaluation_recordings))
        .routes(routes!(studies::create_study, studies::list_studies))
        .routes(routes!(studies::get_study, studies::delete_study))
        .routes(routes!(studies::list_cells))
        .routes(routes!(studies::cancel_study))
        .routes(routes!(studies::report_json))
        .routes(routes!(studies::report_markdown))
        .routes(routes!(studies::report_html))
        .routes(routes!(compare::compare))
        .routes(routes!(recordings::create_recording))
        .routes(routes!(recordings::get_recording))
        .routes(routes!(recordings::submit_advice, recordings::advice_counts))
        .routes(routes!(meta::health))
        .routes(routes!(meta::default_config))
        .split_for_parts();
    utoipa::Modify::modify(&CommonAnswers, &mut openapi);
    (router, openapi)
}

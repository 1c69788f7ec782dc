//! The routes, declared with utoipa's `OpenApiRouter` so that the OpenAPI document cannot
//! drift from the code, the middleware around them, and the document itself.

use axum::extract::{DefaultBodyLimit, Request};
use axum::http::{HeaderName, HeaderValue, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};

use axum::{Extension, Router};
use tower_http::request_id::{MakeRequestUuid, PropagateRequestIdLayer, SetRequestIdLayer};
use tower_http::trace::{DefaultOnResponse, TraceLayer};
use utoipa::OpenApi;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;
use utoipa_swagger_ui::SwaggerUi;

use super::auth::{Tokens, cors, require_token};
use super::bodies::{BodyBudget, bound_bodies};
use super::deadline::bound_time;
use super::error::{ApiError, Code, PROBLEM_JSON};
use super::extract::JsonLimit;
use super::slot::{Places, bound_concurrency};
use super::{
    AppState, ServiceConfig, cascades, diagnoses, health, jobs, machines, measurements, metrics,
    plots, presets, recordings, simulations, waveforms,
};

#[derive(OpenApi)]
#[openapi(
    info(
        title = "rotordiag",
        description = "Rub-impact diagnosis for dual-rotor machines: simulations of the dual-rotor model as jobs, diagnoses of measured signals, spectra labelled with combination frequencies m·N1 + n·N2. SI units inside rotor systems; speeds in rpm and frequencies in Hz carry the unit in the field name. Errors are application/problem+json.",
        license(name = "MIT OR Apache-2.0")
    ),
    // Query parameters refer to these; parameters do not register their schemas themselves.
    components(schemas(crate::plot::AmplitudeScale, crate::plot::CascadeStyle)),
    tags(
        (name = "simulations", description = "Simulations of a rotor system, at fixed speeds or as spectrum cascades over speed, run as jobs"),
        (name = "jobs", description = "The jobs: state, progress, results, cancellation"),
        (name = "diagnoses", description = "Diagnoses of measured signals"),
        (name = "machines", description = "Machines the service remembers: their measurements, each diagnosed against the machine's model and healthy references, and their health"),
        (name = "presets", description = "Preset rotor systems"),
        (name = "health", description = "Liveness, readiness, metrics"),
    )
)]
struct ApiDoc;

/// The routes with their OpenAPI description.
fn documented() -> OpenApiRouter<AppState> {
    OpenApiRouter::with_openapi(ApiDoc::openapi())
        .routes(routes!(presets::list_presets))
        .routes(routes!(presets::get_preset))
        .routes(routes!(simulations::submit_simulation))
        .routes(routes!(cascades::submit_cascade))
        .routes(routes!(jobs::list_jobs))
        .routes(routes!(jobs::get_job, jobs::delete_job))
        .routes(routes!(jobs::cancel_job))
        .routes(routes!(plots::get_plot))
        .routes(routes!(waveforms::get_waveform))
        .routes(routes!(diagnoses::create_diagnosis))
        .routes(routes!(recordings::list_channels))
        .routes(routes!(machines::create_machine, machines::list_machines))
        .routes(routes!(machines::get_fleet_health))
        .routes(routes!(
            machines::get_machine,
            machines::patch_machine,
            machines::delete_machine
        ))
        .routes(routes!(machines::get_machine_health))
        .routes(routes!(
            measurements::create_measurement,
            measurements::list_measurements
        ))
        .routes(routes!(measurements::get_measurement))
        .routes(routes!(measurements::rediagnose_measurement))
        .routes(routes!(
            measurements::mark_reference,
            measurements::unmark_reference
        ))
        .routes(routes!(measurements::measurement_plot))
        .routes(routes!(health::healthz))
        .routes(routes!(health::readyz))
        .routes(routes!(health::metrics))
}

/// The OpenAPI document of a service with these settings.
fn openapi_document(api: &utoipa::openapi::OpenApi, config: &ServiceConfig) -> serde_json::Value {
    let api = serde_json::to_value(api).expect("the OpenAPI document serialises");
    super::contract::document(api, config)
}

/// The OpenAPI document of a service on its default settings, as pretty JSON (what
/// `openapi/openapi.json` holds).
pub fn openapi_json() -> String {
    let (_, api) = documented().split_for_parts();
    let defaults = ServiceConfig::new(([127, 0, 0, 1], 8080).into(), "rotordiag.db");
    serde_json::to_string_pretty(&openapi_document(&api, &defaults))
        .expect("the OpenAPI document serialises")
        + "\n"
}

/// The API page's policy: Swagger UI's own script and styles from this origin (its styles
/// also inline, as React sets them), its icons as data URLs, the document fetched from here.
pub const DOCS_CONTENT_SECURITY_POLICY: &str = "default-src 'none'; script-src 'self'; \
    style-src 'self' 'unsafe-inline'; img-src 'self' data:; font-src 'self' data:; \
    connect-src 'self'; form-action 'none'; frame-ancestors 'none'; base-uri 'none'";

/// `/docs`, the Swagger UI page of `document`, under its own Content-Security-Policy.
fn docs(document: serde_json::Value) -> Router {
    Router::from(SwaggerUi::new("/docs").external_url_unchecked("/openapi.json", document)).layer(
        middleware::map_response(|mut response: Response| async move {
            let headers = response.headers_mut();
            headers.insert(
                header::CONTENT_SECURITY_POLICY,
                HeaderValue::from_static(DOCS_CONTENT_SECURITY_POLICY),
            );
            headers.insert(
                header::X_CONTENT_TYPE_OPTIONS,
                HeaderValue::from_static("nosniff"),
            );
            response
        }),
    )
}

/// The request id header.
const REQUEST_ID: HeaderName = HeaderName::from_static("x-request-id");

pub(super) fn routes(state: AppState) -> Result<Router, String> {
    let config = state.config.clone();
    let tokens = Tokens::from_config(&config)?;
    match tokens.count() {
        0 => tracing::info!("auth off: /v1/* takes requests without a token"),
        count => tracing::info!(tokens = count, "auth on: /v1/* needs a bearer token"),
    }
    let in_flight = Places::new(
        config.max_concurrent_requests,
        config.max_requests_per_client(),
        tokens.count() > 0,
    );
    let bodies = BodyBudget::new(
        config.body_bytes_in_flight,
        config.upload_body_limit,
        config.body_read_timeout(),
    );
    let cors = cors(&config)?;
    let (router, api) = documented().with_state(state).split_for_parts();
    let document = openapi_document(&api, &config);
    // No body may exceed the upload limit; JSON bodies are held to the JSON limit besides.
    let body_limit = config.upload_body_limit;
    let timeout = config.request_timeout();
    let router = router
        .merge(docs(document))
        .merge(super::web::routes())
        .fallback(|| async { ApiError::not_found("no such resource") })
        .layer(middleware::from_fn(move |request, next| {
            require_token(tokens.clone(), request, next)
        }))
        .layer(middleware::from_fn(move |request, next| {
            bound_concurrency(in_flight.clone(), request, next)
        }))
        .layer(DefaultBodyLimit::max(body_limit))
        .layer(Extension(JsonLimit(config.json_body_limit)))
        .layer(middleware::from_fn(move |request, next| {
            bound_time(timeout, request, next)
        }))
        // Outside the timeout, so that its 408 gets a problem body and is counted.
        .layer(middleware::from_fn(problem_for_bare_errors))
        .layer(middleware::from_fn(metrics::track))
        .layer(PropagateRequestIdLayer::new(REQUEST_ID))
        .layer(
            TraceLayer::new_for_http().make_span_with(|request: &Request| {
                let id = request
                    .headers()
                    .get(&REQUEST_ID)
                    .and_then(|v| v.to_str().ok())
                    .unwrap_or("-");
                tracing::info_span!("request", id, method = %request.method(), uri = %request.uri())
            })
            .on_response(DefaultOnResponse::new().level(tracing::Level::INFO)),
        )
        .layer(SetRequestIdLayer::new(REQUEST_ID, MakeRequestUuid))
        .layer(middleware::from_fn(move |request, next| {
            bound_bodies(bodies.clone(), request, next)
        }))
        .layer(middleware::from_fn(move |request, next| {
            refuse_oversized_early(body_limit, request, next)
        }))
        .layer(middleware::map_request(drop_unfit_request_id));
    Ok(match cors {
        Some(layer) => router.layer(layer),
        None => router,
    })
}

/// Longest `x-request-id` taken from a client; a longer one is replaced by a new UUID.
pub const MAX_REQUEST_ID_BYTES: usize = 128;

/// Drops a client's `x-request-id` that is too long, or not printable ASCII, so that a fresh
/// one is made: ids are echoed and logged, and must stay small.
async fn drop_unfit_request_id(mut request: Request) -> Request {
    let unfit = request.headers().get(&REQUEST_ID).is_some_and(|id| {
        id.len() > MAX_REQUEST_ID_BYTES || !id.as_bytes().iter().all(|b| b.is_ascii_graphic())
    });
    if unfit {
        request.headers_mut().remove(&REQUEST_ID);
    }
    request
}

/// The body length a request declares (`Content-Length`), bytes.
fn declared_length(request: &Request) -> Option<u64> {
    request
        .headers()
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok())
}

/// Answers 413 to a body whose declared length is over the largest any route takes, before
/// it is read, so that a client waiting on `Expect: 100-continue` gets its answer instead of
/// a `100 Continue`.
async fn refuse_oversized_early(limit: usize, request: Request, next: Next) -> Response {
    match declared_length(&request) {
        Some(length) if length > limit as u64 => ApiError::new(
            Code::PayloadTooLarge,
            format!("the body declares {length} bytes; this service takes at most {limit}"),
        )
        .into_response(),
        _ => next.run(request).await,
    }
}

/// Gives an error answered without a problem body (a timeout, a method not allowed, a body
/// limit hit before a handler ran) the problem body every other error has.
async fn problem_for_bare_errors(request: Request, next: Next) -> Response {
    let response = next.run(request).await;
    let status = response.status();
    let is_problem = response
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with(PROBLEM_JSON));
    if !(status.is_client_error() || status.is_server_error()) || is_problem {
        return response;
    }
    let error = match status {
        StatusCode::REQUEST_TIMEOUT => ApiError::new(
            Code::Timeout,
            "the request took longer than the service's timeout",
        ),
        StatusCode::METHOD_NOT_ALLOWED => ApiError::new(
            Code::MethodNotAllowed,
            "this resource does not take that method",
        ),
        StatusCode::PAYLOAD_TOO_LARGE => ApiError::new(
            Code::PayloadTooLarge,
            "the request body is larger than this route's limit",
        ),
        _ if status.is_server_error() => ApiError::internal(format!("a bare {status} answer")),
        _ => ApiError::refused(status, "the request could not be answered"),
    };
    let mut answer = error.into_response();
    if let Some(allow) = response.headers().get(header::ALLOW) {
        answer.headers_mut().insert(header::ALLOW, allow.clone());
    }
    answer
}

//! Optional bearer-token authentication on `/v1/*`, and CORS for browser dashboards.
//!
//! With tokens configured (a file of one token per line, or a comma-separated variable), every
//! `/v1/*` request needs `Authorization: Bearer <token>` (the scheme's name in any case); tokens
//! are compared in constant time, against every configured token. `/metrics` then needs one of
//! them too, or the metrics token, which opens `/metrics` alone (and guards it without API
//! tokens). `/healthz`, `/readyz`, `/openapi.json` and `/docs` stay open. CORS is off unless
//! origins are configured.
//!
//! Auth never fails open: in the file, blank lines and lines starting with `#` are ignored, and
//! when the file or the variable is given but yields no token, the service refuses to start.

use std::sync::Arc;

use axum::extract::Request;
use axum::http::{HeaderValue, Method, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use subtle::ConstantTimeEq;
use tower_http::cors::{AllowOrigin, Any, CorsLayer};

use super::config::ServiceConfig;
use super::error::{ApiError, Code};

/// A set of accepted tokens.
#[derive(Clone, Default)]
struct TokenSet(Arc<Vec<Vec<u8>>>);

impl TokenSet {
    /// Whether `presented` is one of the tokens; every token is compared, in constant time.
    fn accepts(&self, presented: &[u8]) -> bool {
        self.0
            .iter()
            .fold(subtle::Choice::from(0), |found, token| {
                found | token.as_slice().ct_eq(presented)
            })
            .into()
    }
}

/// The accepted tokens: the API's, for `/v1/*`, and `/metrics`'s (the API's and the metrics
/// token).
#[derive(Clone, Default)]
pub struct Tokens {
    api: TokenSet,
    metrics: TokenSet,
}

impl Tokens {
    /// The tokens the settings give: the file's lines (blank and `#` lines ignored), the
    /// variable's items (blank items ignored) and the metrics token. Auth configured but
    /// yielding no token is an error, never an open service.
    pub fn from_config(config: &ServiceConfig) -> Result<Self, String> {
        let mut api = from_file(config)?;
        api.extend(from_list(config)?);
        let mut metrics = api.clone();
        if let Some(token) = &config.metrics_token {
            let token = token.trim();
            if token.is_empty() {
                return Err(
                    "--metrics-token: is blank; refusing to start with /metrics open".to_owned(),
                );
            }
            metrics.push(token.as_bytes().to_vec());
        }
        Ok(Self {
            api: TokenSet(Arc::new(api)),
            metrics: TokenSet(Arc::new(metrics)),
        })
    }

    /// How many API tokens are accepted.
    pub fn count(&self) -> usize {
        self.api.0.len()
    }

    /// The tokens that guard `path`, if any do: `/v1/*` the API's, `/metrics` its own.
    fn guarding(&self, path: &str) -> Option<&TokenSet> {
        let set = if path.starts_with("/v1/") {
            &self.api
        } else if path == "/metrics" {
            &self.metrics
        } else {
            return None;
        };
        (!set.0.is_empty()).then_some(set)
    }
}

/// The tokens of `--auth-tokens-file`, if given: blank and `#` lines ignored, at least one.
fn from_file(config: &ServiceConfig) -> Result<Vec<Vec<u8>>, String> {
    let Some(path) = &config.auth_tokens_file else {
        return Ok(Vec::new());
    };
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{}: cannot read the token file: {e}", path.display()))?;
    let tokens: Vec<Vec<u8>> = text
        .lines()
        .map(str::trim)
        .filter(|t| !t.is_empty() && !t.starts_with('#'))
        .map(|t| t.as_bytes().to_vec())
        .collect();
    if tokens.is_empty() {
        return Err(format!(
            "--auth-tokens-file: {} holds no token (only blank or # lines); refusing to start with /v1 open",
            path.display()
        ));
    }
    Ok(tokens)
}

/// The tokens of `--auth-tokens`, if given: blank items ignored, at least one.
fn from_list(config: &ServiceConfig) -> Result<Vec<Vec<u8>>, String> {
    let Some(list) = &config.auth_tokens else {
        return Ok(Vec::new());
    };
    let tokens: Vec<Vec<u8>> = list
        .split(',')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .map(|t| t.as_bytes().to_vec())
        .collect();
    if tokens.is_empty() {
        return Err(
            "--auth-tokens: holds no token (only commas or blanks); refusing to start with /v1 open"
                .to_owned(),
        );
    }
    Ok(tokens)
}

/// Refuses a `/v1/*` request without a valid API token, when API tokens are configured, and a
/// `/metrics` request without an API or metrics token, when either is configured.
pub async fn require_token(tokens: Tokens, request: Request, next: Next) -> Response {
    let guard = tokens.guarding(request.uri().path());
    let Some(set) = guard.filter(|_| request.method() != Method::OPTIONS) else {
        return next.run(request).await;
    };
    let presented = request
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(bearer_token);
    match presented {
        Some(token) if set.accepts(token.as_bytes()) => next.run(request).await,
        Some(_) => unauthorized("the bearer token is not valid"),
        None => unauthorized("this service needs an Authorization: Bearer <token> header"),
    }
}

/// The token of an `Authorization` value in the bearer scheme, whose name is matched without
/// regard to case (RFC 7235: `Bearer`, `bearer` and `BEARER` are one scheme).
fn bearer_token(value: &str) -> Option<&str> {
    let (scheme, token) = value.trim_start().split_once(' ')?;
    scheme.eq_ignore_ascii_case("bearer").then(|| token.trim())
}

fn unauthorized(detail: &str) -> Response {
    let mut response = ApiError::new(Code::Unauthorized, detail).into_response();
    response
        .headers_mut()
        .insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
    response
}

/// The CORS layer for the configured origins (`*` for any), or none.
pub fn cors(config: &ServiceConfig) -> Result<Option<CorsLayer>, String> {
    let origins: Vec<&str> = config
        .cors_origins
        .as_deref()
        .unwrap_or_default()
        .split(',')
        .map(str::trim)
        .filter(|o| !o.is_empty())
        .collect();
    if origins.is_empty() {
        return Ok(None);
    }
    let allow = if origins.contains(&"*") {
        AllowOrigin::from(Any)
    } else {
        let values = origins
            .iter()
            .map(|o| {
                HeaderValue::from_str(o)
                    .map_err(|_| format!("cors origins: {o:?} is not a valid origin"))
            })
            .collect::<Result<Vec<_>, _>>()?;
        AllowOrigin::list(values)
    };
    Ok(Some(
        CorsLayer::new()
            .allow_origin(allow)
            .allow_methods([
                Method::GET,
                Method::POST,
                Method::PUT,
                Method::PATCH,
                Method::DELETE,
            ])
            .allow_headers([
                header::CONTENT_TYPE,
                header::AUTHORIZATION,
                header::IF_MATCH,
            ])
            .expose_headers([header::LOCATION, header::RETRY_AFTER, header::ETAG]),
    ))
}

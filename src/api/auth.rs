//! Optional bearer-token authentication on `/v1/*`, and CORS for browser dashboards.
//!
//! With tokens configured (a file of one token per line, or a comma-separated variable), every
//! `/v1/*` request needs `Authorization: Bearer <token>`; tokens are compared in constant time,
//! against every configured token. `/healthz`, `/readyz`, `/metrics`, `/openapi.json` and
//! `/docs` stay open. CORS is off unless origins are configured.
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

/// The accepted tokens.
#[derive(Clone, Default)]
pub struct Tokens(Arc<Vec<Vec<u8>>>);

impl Tokens {
    /// The tokens the settings give: the file's lines (blank and `#` lines ignored) and the
    /// variable's items (blank items ignored). Auth configured but yielding no token is an
    /// error, never an open service.
    pub fn from_config(config: &ServiceConfig) -> Result<Self, String> {
        let mut tokens: Vec<Vec<u8>> = Vec::new();
        if let Some(path) = &config.auth_tokens_file {
            let text = std::fs::read_to_string(path)
                .map_err(|e| format!("{}: cannot read the token file: {e}", path.display()))?;
            let before = tokens.len();
            tokens.extend(
                text.lines()
                    .map(str::trim)
                    .filter(|t| !t.is_empty() && !t.starts_with('#'))
                    .map(|t| t.as_bytes().to_vec()),
            );
            if tokens.len() == before {
                return Err(format!(
                    "--auth-tokens-file: {} holds no token (only blank or # lines); refusing to start with /v1 open",
                    path.display()
                ));
            }
        }
        if let Some(list) = &config.auth_tokens {
            let before = tokens.len();
            tokens.extend(
                list.split(',')
                    .map(str::trim)
                    .filter(|t| !t.is_empty())
                    .map(|t| t.as_bytes().to_vec()),
            );
            if tokens.len() == before {
                return Err(
                    "--auth-tokens: holds no token (only commas or blanks); refusing to start with /v1 open"
                        .to_owned(),
                );
            }
        }
        Ok(Self(Arc::new(tokens)))
    }

    /// How many tokens are accepted.
    pub fn count(&self) -> usize {
        self.0.len()
    }

    pub fn is_enabled(&self) -> bool {
        !self.0.is_empty()
    }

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

/// Paths that never need a token.
fn is_open(path: &str) -> bool {
    !path.starts_with("/v1/")
}

/// Refuses `/v1/*` requests without a valid bearer token, when tokens are configured.
pub async fn require_token(tokens: Tokens, request: Request, next: Next) -> Response {
    if !tokens.is_enabled() || is_open(request.uri().path()) || request.method() == Method::OPTIONS
    {
        return next.run(request).await;
    }
    let presented = request
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
        .map(str::trim);
    match presented {
        Some(token) if tokens.accepts(token.as_bytes()) => next.run(request).await,
        Some(_) => unauthorized("the bearer token is not valid"),
        None => unauthorized("this service needs an Authorization: Bearer <token> header"),
    }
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

//! Request extraction that answers every rejection as a problem: JSON bodies with the path of
//! the offending field, body limits, media types.

use axum::Json;
use axum::body::Bytes;
use axum::extract::multipart::MultipartError;
use axum::extract::{FromRequest, FromRequestParts, Query, Request};
use axum::http::request::Parts;
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use serde::de::DeserializeOwned;

use super::bodies::BodyCut;
use super::error::{ApiError, Code};

/// A JSON body's bytes, its media type and size checked; [`JsonBody::parse`] parses them
/// with the path of any bad field. Parsing a large body is work: do it off the runtime, as
/// [`off_runtime`] does.
pub struct JsonBody(pub Bytes);

impl JsonBody {
    pub fn parse<T: DeserializeOwned>(&self) -> Result<T, ApiError> {
        parse_json(&self.0)
    }
}

/// Runs `work` on the blocking pool: anything beyond O(n) in the size of a request (parsing,
/// laying out a system, spectra) goes there, so that the runtime keeps answering.
pub async fn off_runtime<T: Send + 'static>(
    work: impl FnOnce() -> Result<T, ApiError> + Send + 'static,
) -> Result<T, ApiError> {
    tokio::task::spawn_blocking(work)
        .await
        .map_err(ApiError::internal)?
}

/// The largest JSON body, set on the router as a request extension.
#[derive(Debug, Clone, Copy)]
pub struct JsonLimit(pub usize);

/// Whether the request says its body is JSON.
pub fn is_json(headers: &HeaderMap) -> bool {
    media_type(headers).is_some_and(|m| m == "application/json" || m.ends_with("+json"))
}

/// The request's media type, lower-cased, without parameters.
pub fn media_type(headers: &HeaderMap) -> Option<String> {
    let value = headers.get(header::CONTENT_TYPE)?.to_str().ok()?;
    Some(value.split(';').next()?.trim().to_ascii_lowercase())
}

/// The body's bytes, a body over the route's limit answered as 413 (and one cut off by the
/// body bounds as the cut says: 408 stalled, 503 over the budget).
pub async fn body_bytes<S: Send + Sync>(request: Request, state: &S) -> Result<Bytes, ApiError> {
    Bytes::from_request(request, state)
        .await
        .map_err(|rejection| {
            if let Some(cut) = BodyCut::in_chain(&rejection) {
                cut.answer()
            } else if rejection.status() == StatusCode::PAYLOAD_TOO_LARGE {
                ApiError::new(
                    Code::PayloadTooLarge,
                    "the request body is larger than this route's limit",
                )
            } else {
                ApiError::new(Code::UnreadableBody, rejection.body_text())
            }
        })
}

/// A JSON body's bytes, read no further than `limit`: a body that declares more is answered
/// 413 before it is read, and one that sends more is cut off at the limit.
pub async fn json_bytes(request: Request, limit: usize) -> Result<Bytes, ApiError> {
    let declared = request
        .headers()
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if declared.is_some_and(|length| length > limit as u64) {
        return Err(ApiError::payload_too_large(limit));
    }
    axum::body::to_bytes(request.into_body(), limit)
        .await
        .map_err(|error| {
            let source: &(dyn std::error::Error + 'static) = &error;
            if let Some(cut) = BodyCut::in_chain(source) {
                return cut.answer();
            }
            let mut next = Some(source);
            while let Some(error) = next {
                if error.is::<http_body_util::LengthLimitError>() {
                    return ApiError::payload_too_large(limit);
                }
                next = error.source();
            }
            ApiError::new(Code::UnreadableBody, error.to_string())
        })
}

/// An upload's multipart failure as its answer: the body bounds' cut, 413, or 400.
pub fn multipart_error(error: MultipartError) -> ApiError {
    if let Some(cut) = BodyCut::in_chain(&error) {
        return cut.answer();
    }
    if error.status() == StatusCode::PAYLOAD_TOO_LARGE {
        ApiError::new(Code::PayloadTooLarge, error.body_text())
    } else {
        ApiError::new(Code::MalformedMultipart, error.body_text())
    }
}

/// Parses JSON: a syntax error is 400 with its line and column; a well-formed body that does
/// not fit the type is 422 naming the field.
pub fn parse_json<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, ApiError> {
    let mut deserializer = serde_json::Deserializer::from_slice(bytes);
    serde_path_to_error::deserialize(&mut deserializer).map_err(|error| {
        let path = error.path().to_string();
        let inner = error.into_inner();
        if inner.is_syntax() || inner.is_eof() {
            ApiError::new(
                Code::MalformedJson,
                format!("the body is not valid JSON: {inner}"),
            )
        } else {
            let api = ApiError::unprocessable(format!("{path}: {inner}"));
            if path == "." {
                api
            } else {
                api.with_field(path)
            }
        }
    })
}

impl<S: Send + Sync> FromRequest<S> for JsonBody {
    type Rejection = ApiError;

    async fn from_request(request: Request, state: &S) -> Result<Self, Self::Rejection> {
        if !is_json(request.headers()) {
            return Err(ApiError::unsupported_media_type(
                "the body must be application/json",
            ));
        }
        match request.extensions().get::<JsonLimit>().map(|l| l.0) {
            Some(limit) => Ok(JsonBody(json_bytes(request, limit).await?)),
            None => Ok(JsonBody(body_bytes(request, state).await?)),
        }
    }
}

/// A query string as `T`; one that does not parse is 400 `bad_query` with the parser's words.
pub struct ApiQuery<T>(pub T);

impl<T: DeserializeOwned, S: Send + Sync> FromRequestParts<S> for ApiQuery<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, Self::Rejection> {
        Query::<T>::from_request_parts(parts, state)
            .await
            .map(|Query(query)| ApiQuery(query))
            .map_err(|e| ApiError::new(Code::BadQuery, e.body_text()))
    }
}

/// `body` as JSON with `status` and a `Location` of `location`.
pub fn located(
    status: StatusCode,
    location: &str,
    body: impl Serialize,
) -> Result<Response, ApiError> {
    let location = HeaderValue::from_str(location).map_err(ApiError::internal)?;
    Ok((status, [(header::LOCATION, location)], Json(body)).into_response())
}

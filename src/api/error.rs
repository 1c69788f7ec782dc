//! The one API error type and its `application/problem+json` body (RFC 9457).
//!
//! Every core error maps to a status here, in one place; a 5xx body says nothing internal
//! (the detail goes to the log).

use crate::assessment::AssessmentError;
use axum::http::{HeaderValue, StatusCode, header};

pub use super::code::Code;
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use utoipa::ToSchema;

use crate::app::AppError;
use crate::diagnosis::DiagnosisError;
use crate::jobs::RunnerError;
use crate::plot::PlotError;
use crate::signal::readers::ReadError;
use crate::simulation::{CascadeError, SimulationError};
use crate::store::StoreError;

/// A problem report (RFC 9457).
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct Problem {
    /// A URI naming the kind of problem: `urn:rotordiag:problem:<code>`.
    #[serde(rename = "type")]
    pub kind: String,
    /// The code's title.
    pub title: String,
    /// The HTTP status code.
    pub status: u16,
    /// What went wrong, for a person, with the numbers.
    pub detail: String,
    /// A stable, machine-readable code; each has one status.
    pub code: Code,
    /// The offending request field, as a JSON path, when there is one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
}

/// An error answered to a client.
#[derive(Debug, Clone, PartialEq)]
pub struct ApiError {
    pub code: Code,
    /// The code's status, except for [`Code::RequestRefused`], which keeps the transport's.
    pub status: StatusCode,
    pub detail: String,
    pub field: Option<String>,
    /// Seconds to wait before retrying (503).
    pub retry_after: Option<u64>,
}

impl ApiError {
    pub fn new(code: Code, detail: impl Into<String>) -> Self {
        Self {
            code,
            status: code.status(),
            detail: detail.into(),
            field: None,
            retry_after: None,
        }
    }

    /// A request the transport refused with `status` (a 4xx), given a problem body.
    pub fn refused(status: StatusCode, detail: impl Into<String>) -> Self {
        Self {
            status,
            ..Self::new(Code::RequestRefused, detail)
        }
    }

    pub fn with_field(mut self, field: impl Into<String>) -> Self {
        self.field = Some(field.into());
        self
    }

    pub fn not_found(detail: impl Into<String>) -> Self {
        Self::new(Code::NotFound, detail)
    }

    pub fn unprocessable(detail: impl Into<String>) -> Self {
        Self::new(Code::ValidationFailed, detail)
    }

    pub fn payload_too_large(limit: usize) -> Self {
        Self::new(
            Code::PayloadTooLarge,
            format!("the request body is larger than the {limit}-byte limit for its kind"),
        )
    }

    pub fn unsupported_media_type(detail: impl Into<String>) -> Self {
        Self::new(Code::UnsupportedMediaType, detail)
    }

    pub fn unavailable(code: Code, detail: impl Into<String>, retry_after: u64) -> Self {
        Self {
            retry_after: Some(retry_after),
            ..Self::new(code, detail)
        }
    }

    /// An internal failure: the client learns only that it happened; the log gets `detail`.
    pub fn internal(detail: impl std::fmt::Display) -> Self {
        tracing::error!(error = %detail, "internal error");
        Self::new(
            Code::InternalError,
            "the service failed to answer; the failure is logged",
        )
    }

    /// The problem body.
    pub fn problem(&self) -> Problem {
        Problem {
            kind: format!("urn:rotordiag:problem:{}", self.code.name()),
            title: self.code.title().to_owned(),
            status: self.status.as_u16(),
            detail: cut(&self.detail, MAX_DETAIL_BYTES),
            code: self.code,
            field: self.field.as_deref().map(|f| cut(f, MAX_FIELD_BYTES)),
        }
    }
}

/// Longest `detail` of a problem, bytes: a detail may echo a value the client sent (a 60 MB
/// preset name, say), and only its start is worth sending back.
pub const MAX_DETAIL_BYTES: usize = 512;
/// Longest `field` of a problem, bytes.
pub const MAX_FIELD_BYTES: usize = 256;

/// `text` cut to at most about `limit` bytes on a character boundary, saying how much went.
fn cut(text: &str, limit: usize) -> String {
    if text.len() <= limit {
        return text.to_owned();
    }
    let mut end = limit;
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    format!("{}… ({} bytes cut)", &text[..end], text.len() - end)
}

/// The media type of problem bodies.
pub const PROBLEM_JSON: &str = "application/problem+json";

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let body = serde_json::to_vec(&self.problem()).expect("problems serialise");
        let mut response = (self.status, body).into_response();
        let headers = response.headers_mut();
        headers.insert(header::CONTENT_TYPE, HeaderValue::from_static(PROBLEM_JSON));
        if let Some(seconds) = self.retry_after {
            headers.insert(header::RETRY_AFTER, HeaderValue::from(seconds));
        }
        response
    }
}

impl From<SimulationError> for ApiError {
    fn from(error: SimulationError) -> Self {
        let field = error.field();
        let api = Self::unprocessable(error.to_string());
        match field {
            Some(f) => api.with_field(f),
            None => api,
        }
    }
}

impl From<CascadeError> for ApiError {
    fn from(error: CascadeError) -> Self {
        match error {
            CascadeError::Simulation(e) => e.into(),
            other => {
                let field = other.field();
                let api = Self::unprocessable(other.to_string());
                match field {
                    Some(f) => api.with_field(f),
                    None => api,
                }
            }
        }
    }
}

impl From<PlotError> for ApiError {
    fn from(error: PlotError) -> Self {
        let code = match error {
            PlotError::UnknownKind { .. } | PlotError::BadOption { .. } => Code::BadPlot,
            PlotError::UnknownChannel { .. }
            | PlotError::NoOrbit { .. }
            | PlotError::NoSuchPoint { .. }
            | PlotError::FailedPoint { .. } => Code::NotFound,
            PlotError::WrongResult { .. } | PlotError::NoWaveforms { .. } => Code::PlotUnavailable,
            _ => return Self::internal(error),
        };
        Self::new(code, error.to_string()).with_field(error.field())
    }
}

impl From<ReadError> for ApiError {
    fn from(error: ReadError) -> Self {
        match error {
            ReadError::TooLong { .. } => Self::new(Code::SignalTooLong, error.to_string()),
            _ => Self::unprocessable(error.to_string()).with_field(error.field()),
        }
    }
}

impl From<AssessmentError> for ApiError {
    fn from(error: AssessmentError) -> Self {
        match error {
            AssessmentError::Simulation(e) => e.into(),
            other => {
                let api = Self::unprocessable(other.to_string());
                match other.field() {
                    Some(f) => api.with_field(f),
                    None => api,
                }
            }
        }
    }
}

impl From<DiagnosisError> for ApiError {
    fn from(error: DiagnosisError) -> Self {
        Self::unprocessable(error.to_string()).with_field(error.field())
    }
}

impl From<AppError> for ApiError {
    fn from(error: AppError) -> Self {
        match error {
            AppError::Refused { field, message } => Self::unprocessable(message).with_field(field),
            AppError::NotFound(message) => Self::not_found(message),
            AppError::SamplesExpired => Self::new(Code::SamplesExpired, error.to_string()),
            AppError::Abandoned => Self::new(Code::Timeout, error.to_string()),
            AppError::TooLikeRub { .. } => Self::unprocessable(error.to_string()),
            AppError::Diagnosis(e) => e.into(),
            AppError::Assessment(e) => e.into(),
            AppError::Simulation(e) => e.into(),
            AppError::Cascade(e) => e.into(),
            AppError::Store(e) => e.into(),
        }
    }
}

impl From<StoreError> for ApiError {
    fn from(error: StoreError) -> Self {
        match &error {
            StoreError::Conflict(reason) => {
                return Self::new(Code::NameTaken, format!("name: {reason}")).with_field("name");
            }
            // Its message names the row (the job, the machine); a retry reads it again.
            StoreError::Corrupt(_) => {
                tracing::error!(%error, "a stored row does not decode");
                return Self::new(
                    Code::StoreCorrupt,
                    "a stored row this request needs does not decode; the failure is logged",
                );
            }
            _ => {}
        }
        // The client learns that the store refused (a full disk, say), not its internals.
        tracing::error!(%error, "job store failure");
        Self::unavailable(
            Code::StoreUnavailable,
            "the job store cannot take the request now (its database may be full or unwritable)",
            30,
        )
    }
}

impl From<RunnerError> for ApiError {
    fn from(error: RunnerError) -> Self {
        match error {
            RunnerError::QueueFull { .. } => {
                Self::unavailable(Code::QueueFull, error.to_string(), 5)
            }
            RunnerError::ShuttingDown => {
                Self::unavailable(Code::ShuttingDown, error.to_string(), 10)
            }
            RunnerError::NotFound { .. } => Self::not_found(error.to_string()),
            RunnerError::AlreadyEnded { .. } => Self::new(Code::JobEnded, error.to_string()),
            RunnerError::Store(e) => e.into(),
            other => Self::internal(other),
        }
    }
}

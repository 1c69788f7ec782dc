//! Every problem the service answers, in one table: its stable code, HTTP status and title.

use axum::http::StatusCode;
use serde::Serialize;
use utoipa::ToSchema;

/// A problem's stable, machine-readable code. Each code has one HTTP status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Code {
    /// 400: a query parameter is malformed or out of range.
    BadQuery,
    /// 400: the JSON body does not parse, or does not fit the request's schema.
    MalformedJson,
    /// 400: the multipart body does not parse.
    MalformedMultipart,
    /// 400: the body could not be read.
    UnreadableBody,
    /// 400: a multipart part this upload does not take.
    UnknownPart,
    /// 400: a multipart part given twice that is taken once.
    DuplicatePart,
    /// 400: no such plot, or no such plot option.
    BadPlot,
    /// 400: a request the transport refused (answered with its own 4xx status).
    RequestRefused,
    /// 401: `/v1/*` needs a bearer token, and this one is missing or unknown.
    Unauthorized,
    /// 404: no such job, preset, route, channel or point.
    NotFound,
    /// 405: this resource does not take that method.
    MethodNotAllowed,
    /// 408: the request took longer than the service's timeout.
    Timeout,
    /// 409: the job has already ended.
    JobEnded,
    /// 409: the job has not succeeded, so it has no result to draw.
    JobNotSucceeded,
    /// 409: this plot is not drawn from this job's kind or record.
    PlotUnavailable,
    /// 409: another machine already has this name.
    NameTaken,
    /// 409: the machine kept changing under the request: concurrent changes won every one of
    /// its attempts. Sending it again applies it to the machine as it is then.
    EditConflict,
    /// 409: the measurement's raw samples are past their retention, so it cannot be drawn or
    /// diagnosed again.
    SamplesExpired,
    /// 409 (`field` `Idempotency-Key`): a request with this key is under way on some replica
    /// (send it again once that one is answered), or the resource it made has been deleted
    /// since (a new request needs a new key).
    IdempotencyConflict,
    /// 412: `If-Match` names a version of the machine other than its current one (`field`
    /// `If-Match`; the detail gives both): another change came first.
    VersionMismatch,
    /// 413: the body is larger than this route's limit.
    PayloadTooLarge,
    /// 413: the signal has more samples than the service takes.
    SignalTooLong,
    /// 415: neither JSON nor multipart.
    UnsupportedMediaType,
    /// 422: the request is well formed but not valid (`field` says where).
    ValidationFailed,
    /// 503: the service handles as many requests as it takes at once.
    TooManyRequests,
    /// 503: the job queue is full.
    QueueFull,
    /// 503: the service is shutting down.
    ShuttingDown,
    /// 503: the job store cannot take the request now.
    StoreUnavailable,
    /// 500: a stored row does not decode (a damaged database); a retry cannot help.
    StoreCorrupt,
    /// 500: the service failed; the failure is logged.
    InternalError,
}

impl Code {
    /// The HTTP status and the title of the code.
    const fn entry(self) -> (StatusCode, &'static str) {
        match self {
            Self::BadQuery => (StatusCode::BAD_REQUEST, "Bad query parameter"),
            Self::MalformedJson => (StatusCode::BAD_REQUEST, "Malformed JSON body"),
            Self::MalformedMultipart => (StatusCode::BAD_REQUEST, "Malformed multipart body"),
            Self::UnreadableBody => (StatusCode::BAD_REQUEST, "Unreadable body"),
            Self::UnknownPart => (StatusCode::BAD_REQUEST, "Unknown multipart part"),
            Self::DuplicatePart => (StatusCode::BAD_REQUEST, "Duplicate multipart part"),
            Self::BadPlot => (StatusCode::BAD_REQUEST, "No such plot or option"),
            Self::RequestRefused => (StatusCode::BAD_REQUEST, "Request refused"),
            Self::Unauthorized => (StatusCode::UNAUTHORIZED, "Bearer token needed"),
            Self::NotFound => (StatusCode::NOT_FOUND, "Not found"),
            Self::MethodNotAllowed => (StatusCode::METHOD_NOT_ALLOWED, "Method not allowed"),
            Self::Timeout => (StatusCode::REQUEST_TIMEOUT, "Request timed out"),
            Self::JobEnded => (StatusCode::CONFLICT, "Job already ended"),
            Self::JobNotSucceeded => (StatusCode::CONFLICT, "Job has no result"),
            Self::PlotUnavailable => (StatusCode::CONFLICT, "Plot not drawn from this job"),
            Self::NameTaken => (StatusCode::CONFLICT, "Name already taken"),
            Self::EditConflict => (StatusCode::CONFLICT, "Changed by concurrent requests"),
            Self::SamplesExpired => (StatusCode::CONFLICT, "Raw samples no longer kept"),
            Self::IdempotencyConflict => (StatusCode::CONFLICT, "Idempotency-Key conflict"),
            Self::VersionMismatch => (StatusCode::PRECONDITION_FAILED, "Version mismatch"),
            Self::PayloadTooLarge => (StatusCode::PAYLOAD_TOO_LARGE, "Body too large"),
            Self::SignalTooLong => (StatusCode::PAYLOAD_TOO_LARGE, "Signal too long"),
            Self::UnsupportedMediaType => {
                (StatusCode::UNSUPPORTED_MEDIA_TYPE, "Unsupported media type")
            }
            Self::ValidationFailed => (StatusCode::UNPROCESSABLE_ENTITY, "Invalid request"),
            Self::TooManyRequests => (StatusCode::SERVICE_UNAVAILABLE, "Too many requests"),
            Self::QueueFull => (StatusCode::SERVICE_UNAVAILABLE, "Job queue full"),
            Self::ShuttingDown => (StatusCode::SERVICE_UNAVAILABLE, "Shutting down"),
            Self::StoreUnavailable => (StatusCode::SERVICE_UNAVAILABLE, "Job store unavailable"),
            Self::StoreCorrupt => (StatusCode::INTERNAL_SERVER_ERROR, "Stored data unreadable"),
            Self::InternalError => (StatusCode::INTERNAL_SERVER_ERROR, "Internal error"),
        }
    }

    pub const fn status(self) -> StatusCode {
        self.entry().0
    }

    pub const fn title(self) -> &'static str {
        self.entry().1
    }

    /// The code as it is written in a problem body.
    pub fn name(self) -> String {
        serde_json::to_value(self)
            .ok()
            .and_then(|v| v.as_str().map(str::to_owned))
            .expect("codes serialise as strings")
    }
}

//! The use cases, above the core and the stores and below the service and the command line:
//! each takes a typed request and returns a typed report, so that an API handler parses,
//! calls one function and answers, and a command of the command line does the same.
//!
//! - [`diagnose`]: a measured signal diagnosed at once by the index verdict, or against its
//!   machine's physics (the model-based verdict);
//! - [`simulate`]: a simulation at fixed speeds, run now or checked into a job;
//! - [`sweep`]: a spectrum cascade over speed, run now or checked into a job;
//! - [`runup`]: a measured run-up as a cascade, and the model's cascade over its speeds;
//! - [`measure`]: a machine's measurements, diagnosed against the machine and its healthy
//!   references, stored, re-diagnosed, marked as references;
//! - [`limits`]: what a request may ask for (a system's size, a simulation's length and
//!   memory, a job's estimated cost), and the rotor system a request names.
//!
//! No HTTP here: a refusal is an [`AppError`] naming its field, which the service answers
//! with its problem codes and the command line prints.

pub mod diagnose;
pub mod limits;
pub mod measure;
pub mod runup;
pub mod simulate;
pub mod sweep;

use crate::assessment::AssessmentError;
use crate::diagnosis::runup::RecordError;
use crate::diagnosis::{DiagnosisError, Reading};
use crate::model::ModelError;
use crate::simulation::{CascadeError, SimulationError};
use crate::store::StoreError;

/// Why a use case refused its request or could not finish it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum AppError {
    /// A value of the request is refused; `field` is its JSON path, and `message` starts
    /// with it.
    #[error("{message}")]
    Refused { field: String, message: String },
    /// What the request names is not (or no longer) there.
    #[error("{0}")]
    NotFound(String),
    /// A measurement's raw samples are past their retention: only its report is kept.
    #[error(
        "the measurement's raw samples are past the service's --raw-retention-days; only its report is kept"
    )]
    SamplesExpired,
    /// A healthy reference refused: the measurement reads like rub, or unlike the model.
    #[error(
        "the measurement reads {}{}, too like rub (or unlike the model) for a healthy reference; nothing was stored",
        reading.as_str(),
        probability.map_or(String::new(), |p| format!(", probability of rub {p:.2}"))
    )]
    TooLikeRub {
        reading: Reading,
        probability: Option<f64>,
    },
    /// The request that asked for a write was abandoned (its deadline passed, or its client
    /// went) before the write: nothing was stored.
    #[error(
        "the request was abandoned before its write (a timeout, or its client went); nothing was stored"
    )]
    Abandoned,
    #[error(transparent)]
    Diagnosis(#[from] DiagnosisError),
    #[error(transparent)]
    Assessment(#[from] AssessmentError),
    #[error(transparent)]
    Simulation(#[from] SimulationError),
    #[error(transparent)]
    Cascade(#[from] CascadeError),
    #[error(transparent)]
    Store(#[from] StoreError),
}

impl AppError {
    /// A refusal of `field`: the message is `field: reason`.
    pub fn refused(field: impl Into<String>, reason: impl std::fmt::Display) -> Self {
        let field = field.into();
        Self::Refused {
            message: format!("{field}: {reason}"),
            field,
        }
    }

    /// A rotor system that does not validate, its field under `system.`.
    pub fn system(error: &ModelError) -> Self {
        Self::Refused {
            field: format!("system.{}", error.field()),
            message: format!("system.{error}"),
        }
    }
}

impl From<RecordError> for AppError {
    /// The diagnosis's own refusal, or the tach's or the run-up's, naming its field.
    fn from(error: RecordError) -> Self {
        let field = match &error {
            RecordError::Diagnosis(e) => return Self::Diagnosis(e.clone()),
            RecordError::Tach(e) => e.field().to_owned(),
            RecordError::TachLength { .. } => "tach".to_owned(),
            _ => "runup".to_owned(),
        };
        Self::Refused {
            field,
            message: error.to_string(),
        }
    }
}

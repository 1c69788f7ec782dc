//! Why a job failed, as a job keeps it: a stable code, the request field at fault where there
//! is one, the detail with its numbers, and what the integrator had done when it stopped.

use serde::{Deserialize, Serialize};

use crate::assessment::AssessmentError;
use crate::simulation::{CascadeError, SimulationError};
use crate::solver::SolverStatistics;

/// The kind of a job's failure. (Answers to requests have their own codes, with HTTP statuses;
/// these are states a job ends in.)
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum FailureCode {
    /// The integrator stopped: the step size collapsed, the solution blew up, or the step
    /// budget ran out.
    SolverStopped,
    /// The static equilibrium was not found.
    EquilibriumFailed,
    /// The stored request no longer passes the checks (it was accepted by an older version).
    InvalidRequest,
    /// Every speed of a cascade failed.
    NoSpeedSucceeded,
    /// The job ran past the service's wall-clock limit per job (`--max-job-seconds`).
    TimeLimit,
    /// Restarts interrupted the job as many times as a job may start.
    Interrupted,
    /// The result, counted as it was written, is over the service's cap (`--max-job-memory`).
    ResultTooLarge,
    /// The result could not be saved (a full disk, say).
    ResultNotSaved,
    /// The service failed while running the job; the failure is logged.
    Internal,
    /// A failure recorded before failures had codes: the detail is all there is.
    Unclassified,
}

/// Why a job failed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct JobFailure {
    pub code: FailureCode,
    /// The request field at fault, as a JSON path, when there is one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
    /// What went wrong, with the numbers.
    pub detail: String,
    /// What the integrator had done when it stopped, for a solver failure.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solver: Option<SolverStatistics>,
}

impl JobFailure {
    pub fn new(code: FailureCode, detail: impl Into<String>) -> Self {
        Self {
            code,
            field: None,
            detail: detail.into(),
            solver: None,
        }
    }

    /// A failure as the store keeps it, or as an older version kept it (plain text).
    pub fn from_stored(text: &str) -> Self {
        serde_json::from_str(text).unwrap_or_else(|_| Self::new(FailureCode::Unclassified, text))
    }
}

impl From<&SimulationError> for JobFailure {
    fn from(error: &SimulationError) -> Self {
        let code = match error {
            SimulationError::Solver(_) => FailureCode::SolverStopped,
            SimulationError::Equilibrium(_) => FailureCode::EquilibriumFailed,
            SimulationError::Diagnosis(_) => FailureCode::Internal,
            _ => FailureCode::InvalidRequest,
        };
        Self {
            field: error.field(),
            solver: match error {
                SimulationError::Solver(e) => Some(e.statistics),
                _ => None,
            },
            ..Self::new(code, error.to_string())
        }
    }
}

impl From<&CascadeError> for JobFailure {
    fn from(error: &CascadeError) -> Self {
        match error {
            CascadeError::Simulation(e) => e.into(),
            CascadeError::NoSpeedSucceeded { .. } => {
                Self::new(FailureCode::NoSpeedSucceeded, error.to_string())
            }
            other => Self {
                field: other.field(),
                ..Self::new(FailureCode::InvalidRequest, other.to_string())
            },
        }
    }
}

impl From<&AssessmentError> for JobFailure {
    fn from(error: &AssessmentError) -> Self {
        match error {
            AssessmentError::Simulation(e) => e.into(),
            other => Self {
                field: other.field(),
                ..Self::new(FailureCode::InvalidRequest, other.to_string())
            },
        }
    }
}

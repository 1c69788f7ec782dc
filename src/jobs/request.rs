//! What a job does, as stored: everything needed to run it again after a restart, and the
//! machine time it simulates.

use serde::{Deserialize, Serialize};

use crate::assessment::{DEFAULT_RIGS, ModelDiagnosis, PopulationSettings};
use crate::model::RotorSystem;
use crate::simulation::{CascadeRequest, CascadeResult, SimulationRequest, SolverSettings, cost};

/// What a job does, as stored: everything needed to run it again after a restart.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum JobRequest {
    /// One simulation at fixed speeds.
    Simulation {
        system: RotorSystem,
        simulation: SimulationRequest,
    },
    /// A spectrum cascade: one simulation per speed, run in parallel; with `measured`, over
    /// a measured run-up's speeds, the run-up's cascade put beside it in the result.
    Cascade {
        system: RotorSystem,
        cascade: CascadeRequest,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        measured: Option<Box<CascadeResult>>,
    },
    /// A measured run-up's cascade alone, analysed when it was submitted: nothing to simulate.
    MeasuredCascade { measured: Box<CascadeResult> },
    /// A measured signal diagnosed against its machine's simulated family.
    Diagnosis {
        system: RotorSystem,
        diagnosis: ModelDiagnosis,
        /// Rigs in its population, as the service that accepted it was set
        /// (`--population-rigs`); the default for jobs stored before it was kept.
        #[serde(default = "default_rigs")]
        rigs: usize,
    },
}

fn default_rigs() -> usize {
    DEFAULT_RIGS
}

impl JobRequest {
    pub(super) fn kind(&self) -> &'static str {
        match self {
            Self::Simulation { .. } => "simulation",
            Self::Cascade { .. } | Self::MeasuredCascade { .. } => "cascade",
            Self::Diagnosis { .. } => "diagnosis",
        }
    }

    /// Speeds simulated one after another or side by side: 1, or a cascade's points.
    pub(super) fn points(&self) -> usize {
        match self {
            Self::Simulation { .. } | Self::Diagnosis { .. } | Self::MeasuredCascade { .. } => 1,
            Self::Cascade {
                system, cascade, ..
            } => cascade.points(system).map_or(1, |p| p.len()),
        }
    }

    /// The rotor system the job simulates; none for a measured run-up alone.
    pub fn system(&self) -> Option<&RotorSystem> {
        match self {
            Self::Simulation { system, .. }
            | Self::Cascade { system, .. }
            | Self::Diagnosis { system, .. } => Some(system),
            Self::MeasuredCascade { .. } => None,
        }
    }

    /// Seconds of machine time the job simulates.
    pub fn simulated_seconds(&self) -> f64 {
        match self {
            Self::Simulation { simulation, .. } => {
                simulation.transient_time + simulation.record_time
            }
            Self::Cascade { cascade, .. } => {
                self.points() as f64 * (cascade.transient_time + cascade.record_time)
            }
            Self::MeasuredCascade { .. } => 0.0,
            Self::Diagnosis {
                diagnosis, rigs, ..
            } => diagnosis.simulated_seconds(*rigs, PopulationSettings::default().transient_time),
        }
    }

    /// The estimated wall time of the job on `threads` threads, s (the cost model of
    /// [`crate::simulation::cost`]).
    pub fn estimated_seconds(&self, threads: usize) -> f64 {
        self.estimate(threads).wall_seconds
    }

    /// The estimated cost of the job on `threads` threads, with what bounds its steps (the
    /// cost model of [`crate::simulation::cost`]).
    pub fn estimate(&self, threads: usize) -> cost::Estimate {
        let (system, solver, parallel) = match self {
            Self::Simulation { system, simulation } => (system, &simulation.solver, 1),
            Self::Cascade {
                system, cascade, ..
            } => (system, &cascade.solver, threads),
            Self::Diagnosis { system, .. } => (system, &SolverSettings::default(), threads),
            // Analysed when it arrived: nothing left to simulate.
            Self::MeasuredCascade { .. } => {
                return cost::Estimate {
                    wall_seconds: 0.0,
                    evaluations_per_second: 0.0,
                    evaluation_seconds: 0.0,
                    bound: cost::StepBound::Tolerance,
                    stiffest: None,
                };
            }
        };
        cost::estimate(system, solver, self.simulated_seconds(), parallel)
    }
}

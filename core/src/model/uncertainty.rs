//! A machine's declared uncertainty: how a real rig of this design may differ from its model
//! (docs/model.md §6). Every factor is independent and uniform within its range; a sampled
//! rig is the declared system with each factor drawn once.

use std::f64::consts::TAU;

use serde::{Deserialize, Serialize};

use super::error::ModelError;

/// A factor's range: each value is drawn uniformly in [low, high] and multiplies the declared
/// value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct FactorRange {
    /// Smallest factor, dimensionless, > 0.
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0, maximum = 10.0))]
    pub low: f64,
    /// Largest factor, dimensionless, ≥ `low`.
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0, maximum = 10.0))]
    pub high: f64,
}

impl FactorRange {
    pub(super) const fn new(low: f64, high: f64) -> Self {
        Self { low, high }
    }

    /// Largest factor a range may reach.
    pub const MAX: f64 = 10.0;

    fn check(&self, field: &str) -> Result<(), ModelError> {
        for (end, value) in [("low", self.low), ("high", self.high)] {
            if !(value.is_finite() && value > 0.0 && value <= Self::MAX) {
                return Err(ModelError::OutOfRange {
                    field: format!("{field}.{end}"),
                    value,
                    min: 0.0,
                    max: Self::MAX,
                });
            }
        }
        if self.low > self.high {
            return Err(ModelError::OutOfRange {
                field: format!("{field}.high"),
                value: self.high,
                min: self.low,
                max: Self::MAX,
            });
        }
        Ok(())
    }
}

/// How a real machine of this design may differ from its model. Every field has the
/// documented default, which is the preset's declared family.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields, default)]
pub struct Uncertainty {
    /// Each unbalance's eccentricity factor (default 0.6–1.5).
    pub eccentricity: FactorRange,
    /// Each unbalance's phase is shifted by a uniform angle in [0, phase_spread), rad
    /// (default 2π: anywhere).
    #[cfg_attr(feature = "openapi", schema(minimum = 0.0, maximum = 6.3))]
    pub phase_spread: f64,
    /// Each node's damping factor (default 0.7–1.4).
    pub damping: FactorRange,
    /// Each shaft segment's stiffness factor (default 0.93–1.07).
    pub shaft_stiffness: FactorRange,
    /// Each pedestal's stiffness factor (default 0.8–1.2).
    pub pedestal_stiffness: FactorRange,
    /// Each ball bearing's contact stiffness factor (default 0.8–1.2).
    pub bearing_contact_stiffness: FactorRange,
    /// Each ball bearing's radial clearance factor (default 0.6–1.6).
    pub bearing_clearance: FactorRange,
    /// Each rub limiter's clearance factor (default 6/7–9/7: 60–90 µm on the preset's 70 µm).
    pub rub_clearance: FactorRange,
    /// White sensor noise, as a fraction of the signal's RMS (default 0.01), 0 to 1.
    #[cfg_attr(feature = "openapi", schema(minimum = 0.0, maximum = 1.0))]
    pub noise: f64,
}

impl Default for Uncertainty {
    fn default() -> Self {
        Self {
            eccentricity: FactorRange::new(0.6, 1.5),
            phase_spread: TAU,
            damping: FactorRange::new(0.7, 1.4),
            shaft_stiffness: FactorRange::new(0.93, 1.07),
            pedestal_stiffness: FactorRange::new(0.8, 1.2),
            bearing_contact_stiffness: FactorRange::new(0.8, 1.2),
            bearing_clearance: FactorRange::new(0.6, 1.6),
            rub_clearance: FactorRange::new(6.0 / 7.0, 9.0 / 7.0),
            noise: 0.01,
        }
    }
}

impl Uncertainty {
    /// Checks every range, naming the field under `path` (`system.uncertainty`).
    pub fn check(&self, path: &str) -> Result<(), ModelError> {
        let ranges = [
            ("eccentricity", &self.eccentricity),
            ("damping", &self.damping),
            ("shaft_stiffness", &self.shaft_stiffness),
            ("pedestal_stiffness", &self.pedestal_stiffness),
            ("bearing_contact_stiffness", &self.bearing_contact_stiffness),
            ("bearing_clearance", &self.bearing_clearance),
            ("rub_clearance", &self.rub_clearance),
        ];
        for (name, range) in ranges {
            range.check(&format!("{path}.{name}"))?;
        }
        for (name, value, max) in [
            ("phase_spread", self.phase_spread, TAU),
            ("noise", self.noise, 1.0),
        ] {
            if !(value.is_finite() && (0.0..=max).contains(&value)) {
                return Err(ModelError::OutOfRange {
                    field: format!("{path}.{name}"),
                    value,
                    min: 0.0,
                    max,
                });
            }
        }
        Ok(())
    }
}

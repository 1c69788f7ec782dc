//! One sensor's record among several: what a measurement and its references carry.

use serde::{Deserialize, Serialize};

use crate::simulation::Channel;

/// One sensor's samples of a record with several.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct SensorRecord {
    /// The node's id.
    pub node: u32,
    /// x horizontal, y vertical (up).
    pub direction: crate::simulation::Direction,
    /// Displacement samples, m.
    pub samples: Vec<f64>,
}

impl SensorRecord {
    /// The sensor as a simulation channel.
    pub fn channel(&self) -> Channel {
        Channel {
            node: self.node,
            direction: self.direction,
        }
    }
}

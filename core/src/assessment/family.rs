//! Whether a measurement belongs to its machine's simulated family at all. A record the
//! family cannot explain reads `unlike_model`, neither rub nor healthy: a classifier trained
//! on the family says nothing trustworthy about it. Three checks, each against every rig of
//! the population, healthy and rubbing:
//!
//! - **the fundamentals' amplitude** at each sensor, outside the family's range by more than
//!   [`AMPLITUDE_MARGIN`] (a sensor on another node, a unit mistake, another machine);
//! - **the fundamentals' share** of the record's power, below the family's least by more
//!   than [`SHARE_MARGIN`] (speeds that are wrong, or that changed during the record);
//! - **a level** (a line, the floor or the high band's impulsiveness; the biphases are the
//!   classifier's alone) further than [`OUT_OF_FAMILY`] robust spreads from the nearest rig's. For a
//!   record that reads rub, a line that has moved from the healthy rigs' median the way the
//!   family's rubs move it is excused: a rub's lines may grow further than the population's,
//!   and that is no reason to doubt it. A line gone the other way, or one that rubs do not
//!   move, is: far from every rig a kernel's score falls to its constant term, which says
//!   nothing about the record.

use super::classifier::median;
use super::features::{FEATURE_LINES, FEATURES, HALF_ORDER_LINES, LEVEL_FEATURES, LineReading};
use super::population::{Population, row_of};
use crate::signal::{combination_label, half_order_label};

/// How far outside the family's range the fundamentals' amplitude may read: a factor of 3.
pub const AMPLITUDE_MARGIN: f64 = 3.0;
/// How far below the family's least the fundamentals' share may read: a factor of 3.
pub const SHARE_MARGIN: f64 = 3.0;
/// A line further than this many robust spreads from every rig's reads as out of family.
pub const OUT_OF_FAMILY: f64 = 6.0;

/// What the family's rigs read at the judged sensors.
#[derive(Debug, Clone)]
pub struct Family {
    /// Per sensor: the least and largest fundamental amplitude, in the signal's units.
    amplitudes: Vec<(f64, f64)>,
    /// Per sensor: the least share of the power at N1 and N2.
    shares: Vec<f64>,
    /// Every response's features, healthy and rubbing.
    rows: Vec<Vec<f64>>,
    /// Each feature's robust spread over the healthy responses.
    spreads: Vec<f64>,
    /// Each feature's median over the healthy responses.
    healthy_medians: Vec<f64>,
    /// Per feature: +1 or −1, the way the rubs that touched move its median from the healthy
    /// one, if by at least one spread; 0 for a feature the rubs do not move.
    rub_sides: Vec<f64>,
    channels: Vec<String>,
}

impl Family {
    /// The family of `population` at `sensors`; `rubbing` are the features of its rubs (the
    /// rubbing records the classifier counts as rubbing), which say the way rubs move a line.
    pub fn of(population: &Population, sensors: &[usize], rubbing: &[&[f64]]) -> Self {
        let responses: Vec<_> = population
            .rigs
            .iter()
            .flat_map(|r| [&r.healthy, &r.rubbing])
            .collect();
        let per_sensor = |pick: &dyn Fn(&LineReading) -> f64| -> Vec<Vec<f64>> {
            sensors
                .iter()
                .map(|&s| responses.iter().map(|r| pick(&r.readings[s])).collect())
                .collect()
        };
        let range = |v: &Vec<f64>| {
            let low = v.iter().copied().fold(f64::INFINITY, f64::min);
            (low, v.iter().copied().fold(f64::NEG_INFINITY, f64::max))
        };
        let amplitudes = per_sensor(&|r| r.fundamental).iter().map(range).collect();
        let shares = per_sensor(&|r| r.fundamental_share)
            .iter()
            .map(|v| range(v).0)
            .collect();
        let healthy: Vec<Vec<f64>> = population
            .rigs
            .iter()
            .map(|r| row_of(&r.healthy, sensors))
            .collect();
        let features = FEATURES * sensors.len();
        let healthy_medians: Vec<f64> = (0..features)
            .map(|j| median(healthy.iter().map(|r| r[j])))
            .collect();
        let spreads: Vec<f64> = (0..features)
            .map(|j| {
                let m = healthy_medians[j];
                median(healthy.iter().map(|r| (r[j] - m).abs())).max(0.05)
            })
            .collect();
        let rub_sides = (0..features)
            .map(|j| {
                if rubbing.is_empty() {
                    return 0.0;
                }
                let shift = median(rubbing.iter().map(|r| r[j])) - healthy_medians[j];
                if shift.abs() >= spreads[j] {
                    shift.signum()
                } else {
                    0.0
                }
            })
            .collect();
        Self {
            amplitudes,
            shares,
            rows: responses.iter().map(|r| row_of(r, sensors)).collect(),
            spreads,
            healthy_medians,
            rub_sides,
            channels: sensors
                .iter()
                .map(|&s| population.sensors[s].to_string())
                .collect(),
        }
    }

    /// What in `readings` (one per sensor) does not fit the family, if anything; `row` is
    /// their features side by side.
    pub fn unlike(
        &self,
        readings: &[&LineReading],
        row: &[f64],
        reads_rub: bool,
    ) -> Option<String> {
        let mut reasons = Vec::new();
        for (k, reading) in readings.iter().enumerate() {
            let channel = &self.channels[k];
            let (low, high) = self.amplitudes[k];
            let a = reading.fundamental;
            if a < low / AMPLITUDE_MARGIN || a > high * AMPLITUDE_MARGIN {
                reasons.push(format!(
                    "at {channel} the fundamentals read {a:.3e}, and every simulated rig between {low:.3e} and {high:.3e} (a factor {AMPLITUDE_MARGIN} is allowed either side): is the sensor on this node, in metres, on this machine?"
                ));
            }
            let least = self.shares[k];
            let share = reading.fundamental_share;
            if share < least / SHARE_MARGIN {
                reasons.push(format!(
                    "at {channel} N1 and N2 carry {:.1}% of the record's power, and at least {:.1}% on every simulated rig: the speeds do not explain the record (wrong speeds, or a speed that changed during it, as in a run-up)",
                    100.0 * share,
                    100.0 * least
                ));
            }
        }
        if reasons.is_empty() {
            reasons.extend(self.unlike_line(row, reads_rub));
        }
        (!reasons.is_empty()).then(|| {
            format!(
                "The measurement reads unlike every simulated rig of the machine's family, healthy or rubbing: {}.",
                reasons.join("; ")
            )
        })
    }

    /// The line furthest from every rig's, if it is further than [`OUT_OF_FAMILY`] spreads;
    /// for a record that `reads_rub`, not counting the lines moved the way rubs move them.
    fn unlike_line(&self, row: &[f64], reads_rub: bool) -> Option<String> {
        let excused = |j: usize| {
            let side = self.rub_sides[j];
            reads_rub && side != 0.0 && (row[j] - self.healthy_medians[j]) * side > 0.0
        };
        let distance = |j: usize| {
            let nearest = self
                .rows
                .iter()
                .map(|r| (row[j] - r[j]).abs())
                .fold(f64::INFINITY, f64::min);
            nearest / self.spreads[j]
        };
        let (j, d) = (0..row.len())
            .filter(|&j| j % FEATURES < LEVEL_FEATURES && !excused(j))
            .map(|j| (j, distance(j)))
            .max_by(|a, b| a.1.total_cmp(&b.1))?;
        (d > OUT_OF_FAMILY).then(|| {
            format!(
                "at {} {} reads {d:.1} spreads from the nearest rig's (at most {OUT_OF_FAMILY} is allowed)",
                self.channels[j / FEATURES],
                feature_name(j % FEATURES)
            )
        })
    }
}

/// The name of level `j`: "the line" and its label, the broadband floor, or the high band's
/// kurtosis or beat modulation.
fn feature_name(j: usize) -> String {
    let lines = FEATURE_LINES.len() + HALF_ORDER_LINES.len();
    if let Some(&(m, n)) = FEATURE_LINES.get(j) {
        format!("the line {}", combination_label(m, n))
    } else if let Some(&(m, n)) = HALF_ORDER_LINES.get(j - FEATURE_LINES.len()) {
        format!("the line {}", half_order_label(m, n))
    } else {
        match j - lines {
            0 => "the broadband floor",
            1 => "the high band's kurtosis",
            _ => "the high band's beat modulation",
        }
        .to_owned()
    }
}

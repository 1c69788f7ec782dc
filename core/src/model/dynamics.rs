//! Equations of motion (docs/model.md §3): M Ẍ + C Ẋ + K X = F_unbalance + F_bearings + F_rub − M g ê_y.
//!
//! The state is `[X, Ẋ]` with X = (x, y) of every body (nodes, then pedestals). Stiffness and
//! damping are applied element by element (a chain per rotor plus supports), never as a dense
//! matrix. The right-hand side allocates nothing. The phases of the first four rotors and of
//! the first four bearings' cages come from a [`PhaseTable`] (a `sin_cos` at the start of a
//! short cell of time, turned by polynomials within it), those of further bearings from one
//! `sin_cos` per bearing, four at a time. The ball angles θ_k = ω_c t + 2π (k − 1)/N_b come
//! from the cage's phase and a table of the balls' offsets, so the balls are independent of
//! each other, and four bearings are evaluated abreast, one per lane.
//!
//! The rub limiter's impact speed ṙ⁻ is discrete state outside the ODE state. It is set when the
//! node's radius r crosses the clearance δ outward, at the crossing located on the dense output
//! (the step is cut there), and cleared when an accepted step ends with r ≤ δ. A stage that finds
//! r > δ before the crossing is located uses its own ṙ (floored at v_min) as ṙ⁻, which is the
//! value the crossing will set.

use super::trig::{PhaseTable, sin_cos, sin_cos_lanes};
use super::validate::{BallBearing, GRAVITY, Model};
use crate::solver::{DenseStep, OdeSystem, wide_lanes};

/// Up to [`LANES`] ball bearings side by side, one per lane, in the form the hot loop wants:
/// step k of the loop takes ball k of every bearing at once (or the pair of balls k and
/// k + N_b/2 of a bearing with an even number of balls), so each lane sums its own bearing's
/// loads and no sum runs across lanes.
#[derive(Debug, Clone)]
struct BearingLanes {
    /// Bearings in use (the lanes past them carry no balls).
    used: usize,
    inner: [usize; LANES],
    outer: [Option<usize>; LANES],
    contact_stiffness: [f64; LANES],
    radial_clearance: [f64; LANES],
    cage_speed: [f64; LANES],
    /// Per ball step: cos and sin of each lane's ball offset 2π (k − 1)/N_b from its first
    /// ball, zero past a bearing's last ball (such a ball never loads).
    offsets_cos: Vec<[f64; LANES]>,
    offsets_sin: Vec<[f64; LANES]>,
    /// Per ball step: 1 where the step stands for two opposite balls (an even N_b: balls k
    /// and k + N_b/2), 0 where it is one ball.
    opposite: Vec<[f64; LANES]>,
}

/// Bearings evaluated side by side: independent of each other, so the compiler vectorises them.
const LANES: usize = 4;

/// A pair of lanes, (sin, cos) or (x, y).
type Lanes = ([f64; LANES], [f64; LANES]);

impl BearingLanes {
    /// The model's ball bearings in groups of [`LANES`], at the given rotor speeds.
    fn groups(bearings: &[BallBearing], rotor_speeds: &[f64]) -> Vec<Self> {
        bearings
            .chunks(LANES)
            .map(|chunk| {
                let steps = chunk.iter().map(ball_steps).max().unwrap_or(0);
                let mut group = Self {
                    used: chunk.len(),
                    inner: [0; LANES],
                    outer: [None; LANES],
                    contact_stiffness: [0.0; LANES],
                    radial_clearance: [0.0; LANES],
                    cage_speed: [0.0; LANES],
                    offsets_cos: vec![[0.0; LANES]; steps],
                    offsets_sin: vec![[0.0; LANES]; steps],
                    opposite: vec![[0.0; LANES]; steps],
                };
                for (l, b) in chunk.iter().enumerate() {
                    group.inner[l] = b.inner;
                    group.outer[l] = b.outer;
                    group.contact_stiffness[l] = b.contact_stiffness;
                    group.radial_clearance[l] = b.radial_clearance;
                    group.cage_speed[l] = b.cage_speed(rotor_speeds);
                    let balls = b.balls as usize;
                    let paired = balls.is_multiple_of(2);
                    for k in 0..ball_steps(b) {
                        let angle = std::f64::consts::TAU * k as f64 / balls as f64;
                        (group.offsets_sin[k][l], group.offsets_cos[k][l]) = angle.sin_cos();
                        group.opposite[k][l] = if paired { 1.0 } else { 0.0 };
                    }
                }
                group
            })
            .collect()
    }

    /// sin and cos of each lane's cage phase ω_c t.
    #[inline(always)]
    fn cage_phases(&self, t: f64) -> Lanes {
        sin_cos_lanes(self.cage_speed.map(|w| w * t))
    }

    /// Each lane's Σ over its balls of k_c max(δ_k, 0)^1.5 (cos θ_k, sin θ_k), with
    /// δ_k = u cos θ_k + v sin θ_k − c and θ_k = ω_c t + offset_k, given (sin, cos) of ω_c t.
    /// Branch-free, and in the cage's frame: there θ_k is the ball's fixed offset, so the
    /// displacement turns into the frame once and the load back out of it once, and no ball's
    /// angle is computed. Opposite balls k and k + N_b/2 reach ±d = ±(u cos θ_k + v sin θ_k):
    /// as c ≥ 0, at most one of them is loaded, by max(|d| − c, 0)^1.5 along sign(d) (cos θ_k,
    /// sin θ_k), so one step and one square root serve both.
    #[inline(always)]
    fn loads(&self, u: [f64; LANES], v: [f64; LANES], (s1, c1): Lanes) -> Lanes {
        let mut u_cage = [0.0; LANES];
        let mut v_cage = [0.0; LANES];
        for l in 0..LANES {
            u_cage[l] = u[l] * c1[l] + v[l] * s1[l];
            v_cage[l] = v[l] * c1[l] - u[l] * s1[l];
        }
        let mut fx_cage = [0.0; LANES];
        let mut fy_cage = [0.0; LANES];
        let steps = self.offsets_cos.iter().zip(&self.offsets_sin);
        for ((co, so), opposite) in steps.zip(&self.opposite) {
            for l in 0..LANES {
                let reach = u_cage[l] * co[l] + v_cage[l] * so[l];
                // |d| for a pair; for a single ball d, or a zero in place of d < 0.
                let reach_loaded = reach.max(-reach * opposite[l]);
                let deflection = (reach_loaded - self.radial_clearance[l]).max(0.0);
                let load = (deflection * deflection.sqrt()).copysign(reach);
                fx_cage[l] += load * co[l];
                fy_cage[l] += load * so[l];
            }
        }
        let mut fx = [0.0; LANES];
        let mut fy = [0.0; LANES];
        for l in 0..LANES {
            let k = self.contact_stiffness[l];
            fx[l] = k * (fx_cage[l] * c1[l] - fy_cage[l] * s1[l]);
            fy[l] = k * (fx_cage[l] * s1[l] + fy_cage[l] * c1[l]);
        }
        (fx, fy)
    }
}

/// Steps of [`BearingLanes::loads`]' loop for a bearing: one per pair of opposite balls for an
/// even number of balls, one per ball for an odd one.
fn ball_steps(bearing: &BallBearing) -> usize {
    let balls = bearing.balls as usize;
    if balls.is_multiple_of(2) {
        balls / 2
    } else {
        balls
    }
}

/// A linear spring and damper from a body to ground, in the form the hot loop wants.
#[derive(Debug, Clone, Copy)]
struct GroundSpring {
    body: usize,
    stiffness: f64,
    damping: f64,
}

/// A linear spring and damper between two bodies (a shaft segment, a bearing, a support).
#[derive(Debug, Clone, Copy)]
struct Coupling {
    a: usize,
    b: usize,
    stiffness: f64,
    damping: f64,
}

/// Unbalance in the form the hot loop wants.
#[derive(Debug, Clone)]
struct UnbalanceLoop {
    body: usize,
    rotor: usize,
    /// m e ω², N.
    force: f64,
    cos_phase: f64,
    sin_phase: f64,
}

/// A rub limiter with its discrete state and statistics.
#[derive(Debug, Clone)]
struct RubLoop {
    body: usize,
    clearance: f64,
    contact_stiffness: f64,
    /// 3 (1 − c_e²) / 4.
    dissipation: f64,
    /// f, signed so that friction opposes the rotor's surface speed.
    friction: f64,
    min_impact_speed: f64,
    /// ṙ⁻ of the contact under way, if any.
    impact_speed: Option<f64>,
    stats: RubStatistics,
}

/// What one rub limiter saw during the recorded window.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RubStatistics {
    /// Contacts begun.
    pub impacts: u64,
    /// Time in contact, s.
    pub contact_time: f64,
    /// Largest normal force at an accepted step's end, N.
    pub max_normal_force: f64,
    /// When the first contact began, s, counted from the start of the run (the transient
    /// included); none while the node has never touched the limiter.
    pub first_contact: Option<f64>,
}

/// The model at fixed rotor speeds: an [`OdeSystem`] of dimension 4 × bodies.
#[derive(Debug, Clone)]
pub struct RotorDynamics<'m> {
    model: &'m Model,
    rotor_speeds: Vec<f64>,
    inverse_mass: Vec<f64>,
    weight: Vec<f64>,
    grounded: Vec<GroundSpring>,
    couplings: Vec<Coupling>,
    bearings: Vec<BearingLanes>,
    unbalances: Vec<UnbalanceLoop>,
    rubs: Vec<RubLoop>,
    /// The first four rotors' phases ω t and the first bearing group's cage phases ω_c t.
    phases: PhaseTable<{ 2 * LANES }>,
    /// Statistics count from this time on.
    record_start: f64,
    /// The CPU has AVX2 and FMA: the right-hand side runs its wide build.
    wide_lanes: bool,
}

impl<'m> RotorDynamics<'m> {
    /// The model at rotor speeds in rad/s (ordered as `model.rotor_ids`), counting rub
    /// statistics from `record_start` on.
    pub fn new(model: &'m Model, rotor_speeds: &[f64], record_start: f64) -> Self {
        assert_eq!(
            rotor_speeds.len(),
            model.rotor_ids.len(),
            "one speed per rotor"
        );
        let bearings = BearingLanes::groups(&model.ball_bearings, rotor_speeds);
        let unbalances = model
            .unbalances
            .iter()
            .map(|u| UnbalanceLoop {
                body: u.body,
                rotor: u.rotor,
                force: u.mass_eccentricity * rotor_speeds[u.rotor].powi(2),
                cos_phase: u.phase.cos(),
                sin_phase: u.phase.sin(),
            })
            .collect();
        let rubs = model
            .rubs
            .iter()
            .map(|r| RubLoop {
                body: r.body,
                clearance: r.clearance,
                contact_stiffness: r.contact_stiffness,
                dissipation: 0.75 * (1.0 - r.restitution * r.restitution),
                friction: r.friction_coefficient * rotor_speeds[r.rotor].signum(),
                min_impact_speed: r.min_impact_speed,
                impact_speed: None,
                stats: RubStatistics::default(),
            })
            .collect();
        let g = if model.gravity { GRAVITY } else { 0.0 };
        let (grounded, couplings) = springs(model);
        let phases = phase_speeds(rotor_speeds, bearings.first());
        Self {
            model,
            rotor_speeds: rotor_speeds.to_vec(),
            inverse_mass: model.mass.iter().map(|m| 1.0 / m).collect(),
            weight: model.mass.iter().map(|m| m * g).collect(),
            grounded,
            couplings,
            bearings,
            unbalances,
            rubs,
            phases: PhaseTable::new(phases),
            record_start,
            wide_lanes: wide_lanes(),
        }
    }

    /// Number of degrees of freedom (twice the bodies).
    pub fn degrees_of_freedom(&self) -> usize {
        2 * self.model.bodies()
    }

    /// Rotor speeds, rad/s.
    pub fn rotor_speeds(&self) -> &[f64] {
        &self.rotor_speeds
    }

    /// Statistics of each rub limiter, in the model's order.
    pub fn rub_statistics(&self) -> Vec<RubStatistics> {
        self.rubs.iter().map(|r| r.stats).collect()
    }

    /// Rub normal force F_N, N, of limiter `rub` at position (x, y) and velocity (vx, vy),
    /// with the given ṙ⁻ (or the provisional one) — and the radius r.
    #[inline]
    fn normal_force(rub: &RubLoop, x: f64, y: f64, vx: f64, vy: f64) -> (f64, f64) {
        let r = (x * x + y * y).sqrt();
        if r <= rub.clearance {
            return (0.0, r);
        }
        let penetration = r - rub.clearance;
        let radial_speed = (x * vx + y * vy) / r;
        let impact_speed = rub
            .impact_speed
            .unwrap_or_else(|| radial_speed.max(rub.min_impact_speed));
        let force = rub.contact_stiffness
            * penetration
            * penetration.sqrt()
            * (1.0 + rub.dissipation * radial_speed / impact_speed);
        (force.max(0.0), r)
    }

    /// Rub `k`'s node at the end of `step`: (x, y) and (vx, vy).
    fn node_at_end(&self, k: usize, step: &DenseStep) -> ([f64; 2], [f64; 2]) {
        let b = self.rubs[k].body;
        let nd = self.degrees_of_freedom();
        let end = step.end();
        (
            [end[2 * b], end[2 * b + 1]],
            [end[nd + 2 * b], end[nd + 2 * b + 1]],
        )
    }

    /// r² of rub `k`'s node over `step`, as a function of θ (the crossing tests need no root).
    fn radius_squared(&self, k: usize, step: &DenseStep) -> impl Fn(f64) -> f64 {
        let b = self.rubs[k].body;
        let [x, y] = step.polynomials([2 * b, 2 * b + 1]);
        move |theta| {
            let (x, y) = (x.at(theta), y.at(theta));
            x * x + y * y
        }
    }

    /// The first θ in (0, 1] where rub `k`'s node passes outward through the clearance, by
    /// bisection on the dense output to 1e-12 of the step.
    fn crossing_outward(&self, k: usize, step: &DenseStep) -> Option<f64> {
        let delta = self.rubs[k].clearance;
        // Most steps keep the node well inside: a bound settles them without the polynomials.
        let b = self.rubs[k].body;
        if step.norm_bound([2 * b, 2 * b + 1]) <= delta {
            return None;
        }
        let radius_squared = self.radius_squared(k, step);
        let outside = |theta: f64| radius_squared(theta) > delta * delta;
        // Probe inside the step too, so that a short contact within one step is not missed.
        let probes = [0.25, 0.5, 0.75, 1.0];
        let mut lo = 0.0;
        let hi = probes.into_iter().find(|&p| {
            let found = outside(p);
            if !found {
                lo = p;
            }
            found
        })?;
        let (mut lo, mut hi) = (lo, hi);
        while hi - lo > 1e-12 {
            let mid = 0.5 * (lo + hi);
            if outside(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Some(hi)
    }
}

impl RotorDynamics<'_> {
    /// sin and cos of the first four rotors' phases ω t, and of the first bearing group's
    /// cage phases ω_c t, eight lanes wide.
    #[inline(always)]
    fn phases(&self, t: f64) -> (Lanes, Lanes) {
        let (sin, cos) = self.phases.at(t);
        let lanes = |x: [f64; 2 * LANES], first: usize| -> [f64; LANES] {
            std::array::from_fn(|l| x[first + l])
        };
        (
            (lanes(sin, 0), lanes(cos, 0)),
            (lanes(sin, LANES), lanes(cos, LANES)),
        )
    }

    /// The right-hand side compiled for AVX2 and FMA: the balls four abreast in one register.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn rhs_avx2(&self, t: f64, state: &[f64], dydt: &mut [f64]) {
        self.forces(t, state, dydt);
    }

    /// Ẋ and Ẍ = M⁻¹ (forces) at time `t`. Bodies are (x, y) pairs throughout: one index
    /// check per body instead of one per component, and x and y in one register.
    #[inline(always)]
    fn forces(&self, t: f64, state: &[f64], dydt: &mut [f64]) {
        let nd = self.degrees_of_freedom();
        let (pos, vel) = state.split_at(nd);
        let (dpos, acc) = dydt.split_at_mut(nd);
        let (pos, vel) = (pos.as_chunks::<2>().0, vel.as_chunks::<2>().0);
        let (dpos, acc) = (dpos.as_chunks_mut::<2>().0, acc.as_chunks_mut::<2>().0);

        // Ẋ = V, absolute damping and weight, body by body (the copy of V in this loop, not
        // a call to memcpy for a few dozen numbers), every slice cut to one length so that
        // the loop checks no index.
        let n = pos.len();
        let (dpos, acc, vel) = (&mut dpos[..n], &mut acc[..n], &vel[..n]);
        let (damping, weight) = (&self.model.damping[..n], &self.weight[..n]);
        for i in 0..n {
            let v = vel[i];
            dpos[i] = v;
            acc[i] = [-damping[i] * v[0], -damping[i] * v[1] - weight[i]];
        }
        self.linear_forces(pos, vel, acc);
        let (rotor_phases, first_cage) = self.phases(t);
        self.unbalance_forces(t, rotor_phases, acc);
        self.bearing_forces(t, first_cage, pos, acc);

        // Rub limiters: Lankarani–Nikravesh normal force with Coulomb friction.
        for rub in &self.rubs {
            let ([x, y], [vx, vy]) = (pos[rub.body], vel[rub.body]);
            let (normal, r) = Self::normal_force(rub, x, y, vx, vy);
            if normal > 0.0 {
                let (normal, tangential) = (normal / r, rub.friction * normal / r);
                let a = &mut acc[rub.body];
                a[0] -= normal * x - tangential * y;
                a[1] -= normal * y + tangential * x;
            }
        }

        for (a, inv_m) in acc.iter_mut().zip(&self.inverse_mass) {
            a[0] *= inv_m;
            a[1] *= inv_m;
        }
    }

    /// Shaft segments, linear bearings and pedestal supports.
    #[inline(always)]
    fn linear_forces(&self, pos: &[[f64; 2]], vel: &[[f64; 2]], acc: &mut [[f64; 2]]) {
        // One length for all three, so that a body's index is checked once, against pos.
        let (vel, acc) = (&vel[..pos.len()], &mut acc[..pos.len()]);
        for s in &self.grounded {
            let (p, v, a) = (pos[s.body], vel[s.body], &mut acc[s.body]);
            for c in 0..2 {
                a[c] -= s.stiffness * p[c] + s.damping * v[c];
            }
        }
        for s in &self.couplings {
            let (pa, pb, va, vb) = (pos[s.a], pos[s.b], vel[s.a], vel[s.b]);
            for c in 0..2 {
                let f = s.stiffness * (pa[c] - pb[c]) + s.damping * (va[c] - vb[c]);
                acc[s.a][c] -= f;
                acc[s.b][c] += f;
            }
        }
    }

    /// Unbalances: m e ω² (cos, sin)(ω t + φ), given (sin, cos) of the first rotors' ω t.
    #[inline(always)]
    fn unbalance_forces(&self, t: f64, (sin, cos): Lanes, acc: &mut [[f64; 2]]) {
        for u in &self.unbalances {
            let (s, c) = if u.rotor < LANES {
                (sin[u.rotor], cos[u.rotor])
            } else {
                sin_cos(self.rotor_speeds[u.rotor] * t)
            };
            let a = &mut acc[u.body];
            a[0] += u.force * (c * u.cos_phase - s * u.sin_phase);
            a[1] += u.force * (s * u.cos_phase + c * u.sin_phase);
        }
    }

    /// Ball bearings: Hertzian ball loads with clearance, four bearings abreast; the first
    /// group's cage phases are given.
    #[inline(always)]
    fn bearing_forces(&self, t: f64, first_cage: Lanes, pos: &[[f64; 2]], acc: &mut [[f64; 2]]) {
        // One length for both, so that a body's index is checked once, against pos.
        let acc = &mut acc[..pos.len()];
        for (g, group) in self.bearings.iter().enumerate() {
            let (mut u, mut v) = ([0.0; LANES], [0.0; LANES]);
            for l in 0..group.used {
                let inner = pos[group.inner[l]];
                let outer = group.outer[l].map_or([0.0; 2], |o| pos[o]);
                (u[l], v[l]) = (inner[0] - outer[0], inner[1] - outer[1]);
            }
            let cage = if g == 0 {
                first_cage
            } else {
                group.cage_phases(t)
            };
            let (fx, fy) = group.loads(u, v, cage);
            for l in 0..group.used {
                let a = &mut acc[group.inner[l]];
                a[0] -= fx[l];
                a[1] -= fy[l];
                if let Some(o) = group.outer[l] {
                    let a = &mut acc[o];
                    a[0] += fx[l];
                    a[1] += fy[l];
                }
            }
        }
    }
}

/// The angular speeds of [`RotorDynamics::phases`]' eight lanes: the first four rotors', then
/// the first bearing group's cages' (zero where there is none).
fn phase_speeds(rotor_speeds: &[f64], first_group: Option<&BearingLanes>) -> [f64; 2 * LANES] {
    let mut speeds = [0.0; 2 * LANES];
    for (speed, w) in speeds.iter_mut().zip(rotor_speeds) {
        *speed = *w;
    }
    if let Some(group) = first_group {
        speeds[LANES..].copy_from_slice(&group.cage_speed);
    }
    speeds
}

/// The model's linear springs, to ground and between bodies.
fn springs(model: &Model) -> (Vec<GroundSpring>, Vec<Coupling>) {
    let mut grounded = Vec::new();
    let mut couplings = Vec::new();
    for s in &model.springs {
        let (stiffness, damping) = (s.stiffness, s.damping);
        match s.b {
            None => grounded.push(GroundSpring {
                body: s.a,
                stiffness,
                damping,
            }),
            Some(b) => couplings.push(Coupling {
                a: s.a,
                b,
                stiffness,
                damping,
            }),
        }
    }
    (grounded, couplings)
}

impl OdeSystem for RotorDynamics<'_> {
    fn dimension(&self) -> usize {
        2 * self.degrees_of_freedom()
    }

    fn rhs(&self, t: f64, state: &[f64], dydt: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if self.wide_lanes {
            // SAFETY: `wide_lanes` is set only where the CPU reports AVX2 and FMA.
            unsafe { self.rhs_avx2(t, state, dydt) };
            return;
        }
        self.forces(t, state, dydt);
    }
    fn locate_event(&self, step: &DenseStep) -> Option<f64> {
        (0..self.rubs.len())
            .filter(|&k| self.rubs[k].impact_speed.is_none())
            .filter_map(|k| self.crossing_outward(k, step))
            .min_by(f64::total_cmp)
    }

    fn accept_step(&mut self, step: &DenseStep, theta_end: f64) -> bool {
        let mut changed = false;
        let window_start = ((self.record_start - step.t0) / step.h).max(0.0);
        let counting = step.time(theta_end) >= self.record_start;
        for k in 0..self.rubs.len() {
            let ([x, y], [vx, vy]) = self.node_at_end(k, step);
            let r_end = (x * x + y * y).sqrt();
            let rub = &self.rubs[k];
            match rub.impact_speed {
                None => {
                    // A contact begins at the step's end: the cut was here, or the step began
                    // (or a probe missed it) with the node already past the clearance.
                    if r_end >= rub.clearance * (1.0 - 1e-9) && theta_end < 1.0
                        || r_end > rub.clearance
                    {
                        let radial_speed = (x * vx + y * vy) / r_end.max(f64::MIN_POSITIVE);
                        let rub = &mut self.rubs[k];
                        rub.impact_speed = Some(radial_speed.max(rub.min_impact_speed));
                        rub.stats.first_contact.get_or_insert(step.time(theta_end));
                        if counting {
                            rub.stats.impacts += 1;
                        }
                        changed = true;
                    }
                }
                Some(_) => {
                    // In contact since the step began: until the located exit or the end.
                    let exit = if r_end <= rub.clearance {
                        self.crossing_inward(k, step, theta_end)
                    } else {
                        theta_end
                    };
                    let inside = (exit - window_start.min(exit)).max(0.0);
                    let rub = &mut self.rubs[k];
                    rub.stats.contact_time += inside * step.h;
                    if r_end <= rub.clearance {
                        rub.impact_speed = None;
                        changed = true;
                    }
                }
            }
            if counting {
                let (normal, _) = Self::normal_force(&self.rubs[k], x, y, vx, vy);
                let stats = &mut self.rubs[k].stats;
                stats.max_normal_force = stats.max_normal_force.max(normal);
            }
        }
        changed
    }
}

impl RotorDynamics<'_> {
    /// Where, within [0, theta_end], rub `k`'s node came back inside the clearance.
    fn crossing_inward(&self, k: usize, step: &DenseStep, theta_end: f64) -> f64 {
        let delta = self.rubs[k].clearance;
        let radius_squared = self.radius_squared(k, step);
        let (mut lo, mut hi) = (0.0, theta_end);
        if radius_squared(lo) <= delta * delta {
            return 0.0;
        }
        while hi - lo > 1e-9 {
            let mid = 0.5 * (lo + hi);
            if radius_squared(mid) > delta * delta {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        hi
    }
}

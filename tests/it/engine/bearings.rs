//! The ball-bearing loads of the right-hand side against a plain ball-by-ball sum.

use std::collections::BTreeMap;

use rotordiag::model::{Model, RotorDynamics, RotorSystem};
use rotordiag::solver::OdeSystem;

/// (balls, radial clearance, m) of each bearing: even and odd counts, no clearance, and a
/// fifth bearing in a second group of lanes.
const BEARINGS: [(u32, f64); 5] = [(8, 5e-6), (7, 0.0), (2, 3e-6), (1, 1e-6), (10, 0.0)];
const CONTACT_STIFFNESS: f64 = 1.334e10;
const MASS: f64 = 2.0;
const INNER_RADIUS: f64 = 0.0401;
const OUTER_RADIUS: f64 = 0.0639;

/// One rotor of five journals, each on its own ball bearing to ground, and nothing else.
fn journals() -> RotorSystem {
    let nodes: Vec<_> = (1..=BEARINGS.len())
        .map(|id| serde_json::json!({"id": id, "rotor": "r", "mass": MASS, "damping": 0.0}))
        .collect();
    let bearings: Vec<_> = BEARINGS
        .iter()
        .enumerate()
        .map(|(i, (balls, clearance))| {
            serde_json::json!({
                "id": format!("B{}", i + 1), "inner": i + 1, "outer": "ground", "type": "ball",
                "contact_stiffness": CONTACT_STIFFNESS, "radial_clearance": clearance,
                "balls": balls, "inner_race_radius": INNER_RADIUS,
                "outer_race_radius": OUTER_RADIUS,
            })
        })
        .collect();
    serde_json::from_value(serde_json::json!({
        "rotors": [{"id": "r"}], "nodes": nodes, "bearings": bearings,
    }))
    .expect("a valid system")
}

/// Σ_k k_c max(u cos θ_k + v sin θ_k − c, 0)^1.5 (cos θ_k, sin θ_k), θ_k = ω_c t + 2π k/N_b.
fn ball_by_ball(
    balls: u32,
    clearance: f64,
    cage_speed: f64,
    t: f64,
    (u, v): (f64, f64),
) -> [f64; 2] {
    let mut force = [0.0; 2];
    for k in 0..balls {
        let theta = cage_speed * t + std::f64::consts::TAU * f64::from(k) / f64::from(balls);
        let (sin, cos) = theta.sin_cos();
        let deflection = (u * cos + v * sin - clearance).max(0.0);
        let load = CONTACT_STIFFNESS * deflection.powf(1.5);
        force[0] += load * cos;
        force[1] += load * sin;
    }
    force
}

#[test]
fn every_bearing_loads_its_journal_as_its_balls_do_one_by_one() {
    let system = journals();
    let model = Model::new(&system).expect("valid");
    let speeds = model
        .rotor_speeds(&BTreeMap::from([("r".to_owned(), 2000.0)]))
        .expect("speeds");
    assert!((speeds[0] - 2000.0 * std::f64::consts::TAU / 60.0).abs() < 1e-9);
    let cage_speed = speeds[0] * INNER_RADIUS / (INNER_RADIUS + OUTER_RADIUS);
    let dynamics = RotorDynamics::new(&model, &speeds, 0.0);
    let n = dynamics.dimension();
    let (mut state, mut dydt) = (vec![0.0; n], vec![0.0; n]);
    let mut worst: f64 = 0.0;
    let mut loaded = 0;
    let mut u = 0.271_828_f64;
    for step in 0..2_000 {
        for i in 0..BEARINGS.len() {
            let body = model.node_body(i as u32 + 1).expect("node");
            u = (u * 997.0 + 0.618_033_988_7).fract();
            let angle = std::f64::consts::TAU * u;
            let radius = 2e-5 * (u * 7.0).fract();
            state[2 * body] = radius * angle.cos();
            state[2 * body + 1] = radius * angle.sin();
        }
        let t = 1e-4 * f64::from(step) + 3.7 * (u * 13.0).fract();
        dynamics.rhs(t, &state, &mut dydt);
        for (i, &(balls, clearance)) in BEARINGS.iter().enumerate() {
            let body = model.node_body(i as u32 + 1).expect("node");
            let displacement = (state[2 * body], state[2 * body + 1]);
            let want = ball_by_ball(balls, clearance, cage_speed, t, displacement);
            let got = [
                -MASS * dydt[n / 2 + 2 * body],
                -MASS * dydt[n / 2 + 2 * body + 1],
            ];
            let scale = CONTACT_STIFFNESS * 2e-5_f64.powf(1.5);
            if want != [0.0; 2] {
                loaded += 1;
            }
            for c in 0..2 {
                worst = worst.max((got[c] - want[c]).abs() / scale);
            }
        }
    }
    // Loads up to k_c (20 µm)^1.5 ≈ 1 200 N, agreeing to 1e-12 of that (seen: about 1e-15).
    assert!(
        worst < 1e-12,
        "worst difference {worst:e} of the load scale"
    );
    assert!(loaded > 5_000, "only {loaded} of 10 000 journals loaded");
}

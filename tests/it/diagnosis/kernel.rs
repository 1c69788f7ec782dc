//! The verdict's kernel classifier against what does not depend on its solver: a closed form
//! for two points (and its clamp beyond them), and the optimality (Karush–Kuhn–Tucker) conditions of its quadratic
//! programme on an overlapping problem with unequal weights.

use rotordiag::assessment::{COST, KernelClassifier, SPREAD_FLOOR, TOLERANCE};
use rotordiag::model::RigSampler;

/// Two points, one of each class: standardised to ±1, their kernel value is e^(−γ·4) with
/// γ = 1 for one feature, the hard-margin solution has α = 1 / (1 − e^(−4)) (inside the bound
/// [`COST`]) and ρ = 0 by symmetry, so the points score ±1 and their midpoint 0.
#[test]
fn two_points_score_as_the_closed_form() {
    let (rub, healthy) = ([3.0], [1.0]);
    let rows: Vec<&[f64]> = vec![&rub, &healthy];
    let machine = KernelClassifier::fit(&rows, &[true, false], &[1.0, 1.0]);
    let alpha = 1.0 / (1.0 - (-4.0f64).exp());
    assert!(alpha < COST);
    for (row, want) in [([3.0], 1.0), ([1.0], -1.0), ([2.0], 0.0)] {
        let got = machine.score(&row);
        assert!(
            (got - want).abs() < 1e-9,
            "score at {row:?}: {got}, want {want}"
        );
    }
    // Beyond the training rows each feature is clamped to their range: a row further out on
    // the rub side scores as the rub point does (unclamped, 4 would standardise to 2 and
    // score α (e^(−1) − e^(−9)) = 0.37, less rub than the rub point), and one further out on
    // the healthy side as the healthy point.
    for (row, want) in [([4.0], 1.0), ([40.0], 1.0), ([-5.0], -1.0)] {
        let got = machine.score(&row);
        assert!(
            (got - want).abs() < 1e-9,
            "score beyond the rows at {row:?}: {got}, want {want}"
        );
    }
    for (row, c) in machine.dual_coefficients() {
        let sign = if row == 0 { 1.0 } else { -1.0 };
        assert!(
            (c - sign * alpha).abs() < 1e-9,
            "row {row}: α y = {c}, want {}",
            sign * alpha
        );
    }
}

/// A feature that hardly varies over the training rows is standardised by [`SPREAD_FLOOR`], not
/// by its own spread: two points differing by 1e-3 in a second feature leave the midpoint's
/// score near 0 whichever value that feature takes. Standardised by its own spread (±1, as
/// the first feature), the midpoint with the rub's value would score α (e^(−½) − e^(−5/2)) =
/// 0.53 with γ = ½.
#[test]
fn a_feature_the_rows_hardly_move_is_standardised_by_the_floor() {
    let (rub, healthy) = ([3.0, 0.001], [1.0, -0.001]);
    let rows: Vec<&[f64]> = vec![&rub, &healthy];
    let machine = KernelClassifier::fit(&rows, &[true, false], &[1.0, 1.0]);
    const { assert!(SPREAD_FLOOR > 0.001) };
    for second in [0.001, -0.001] {
        let got = machine.score(&[2.0, second]);
        assert!(got.abs() < 0.01, "midpoint with {second}: score {got}");
    }
}

/// 200 rows of two overlapping Gaussian classes in 5 features, weights 0.5–2: at the solution
/// every row meets the optimality conditions to the solver's tolerance (with ρ's own slack):
/// α = 0 scores y·f ≥ 1, 0 < α < C scores y·f = 1, α = C scores y·f ≤ 1, and Σ αᵢ yᵢ = 0.
#[test]
fn an_overlapping_problem_meets_the_optimality_conditions() {
    let mut sampler = RigSampler::new(2027);
    let mut rows = Vec::new();
    let mut labels = Vec::new();
    let mut weights = Vec::new();
    for i in 0..200 {
        let rub = i % 2 == 0;
        let centre = if rub { 0.8 } else { -0.8 };
        rows.push(
            (0..5)
                .map(|_| centre + sampler.normal())
                .collect::<Vec<f64>>(),
        );
        labels.push(rub);
        weights.push(0.5 + 1.5 * sampler.unit());
    }
    let views: Vec<&[f64]> = rows.iter().map(Vec::as_slice).collect();
    let machine = KernelClassifier::fit(&views, &labels, &weights);
    let mean_weight = weights.iter().sum::<f64>() / weights.len() as f64;
    let mut alpha = vec![0.0; rows.len()];
    let mut balance = 0.0;
    for (row, c) in machine.dual_coefficients() {
        alpha[row] = c.abs();
        balance += c;
    }
    assert!(balance.abs() < 1e-9, "Σ αᵢ yᵢ = {balance}");
    let slack = 2.0 * TOLERANCE;
    let (mut free, mut bounded) = (0, 0);
    for (i, row) in rows.iter().enumerate() {
        let y = if labels[i] { 1.0 } else { -1.0 };
        let margin = y * machine.score(row);
        let bound = COST * weights[i] / mean_weight;
        assert!(
            alpha[i] <= bound + 1e-12,
            "row {i}: α {} above its bound {bound}",
            alpha[i]
        );
        if alpha[i] == 0.0 {
            assert!(margin >= 1.0 - slack, "row {i}: α = 0 but y·f = {margin}");
        } else if alpha[i] < bound {
            free += 1;
            assert!(
                (margin - 1.0).abs() <= slack,
                "row {i}: free but y·f = {margin}"
            );
        } else {
            bounded += 1;
            assert!(
                margin <= 1.0 + slack,
                "row {i}: at its bound but y·f = {margin}"
            );
        }
    }
    // The classes overlap: some rows sit inside the margin at their bound, some on it.
    assert!(
        free > 0 && bounded > 0,
        "{free} free, {bounded} at the bound"
    );
}

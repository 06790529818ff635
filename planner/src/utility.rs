//! The utility of a candidate (eq. 8) and the next-best view (eq. 10).

/// U_i = (1 − γ)·G_i/ΣG − γ·C_i/ΣC for gains `G` and motion costs `C` (eq. 8). A zero sum
/// makes its term zero (no gain anywhere, or every candidate at the camera).
pub fn utilities(gains: &[f64], costs: &[f64], gamma: f64, out: &mut Vec<f64>) {
    let g_sum: f64 = gains.iter().sum();
    let c_sum: f64 = costs.iter().sum();
    out.clear();
    out.extend(gains.iter().zip(costs).map(|(g, c)| {
        let gain = if g_sum > 0.0 { g / g_sum } else { 0.0 };
        let cost = if c_sum > 0.0 { c / c_sum } else { 0.0 };
        (1.0 - gamma) * gain - gamma * cost
    }));
}

/// The index of the largest utility (eq. 10); ties go to the lowest index, so the choice is
/// deterministic. `None` for an empty slice.
pub fn argmax(values: &[f64]) -> Option<usize> {
    argmax_where(values, |_| true)
}

/// The index of the largest utility among those `allowed` (ties to the lowest index); `None`
/// when none is allowed.
pub fn argmax_where(values: &[f64], allowed: impl Fn(usize) -> bool) -> Option<usize> {
    let mut best: Option<usize> = None;
    for (i, v) in values.iter().enumerate() {
        if allowed(i) && best.is_none_or(|b| v.total_cmp(&values[b]).is_gt()) {
            best = Some(i);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utility_trades_gain_against_cost_by_gamma() {
        let mut u = Vec::new();
        utilities(&[1.0, 1.0], &[0.0, 1.0], 0.05, &mut u);
        assert!((u[0] - 0.475).abs() < 1e-12);
        assert!((u[1] - (0.475 - 0.05)).abs() < 1e-12);
        assert_eq!(argmax(&u), Some(0));
        // A large enough gain difference beats the cost.
        utilities(&[1.0, 1.2], &[0.0, 1.0], 0.05, &mut u);
        assert_eq!(argmax(&u), Some(1));
        // γ = 1 is pure cost: the nearest candidate wins.
        utilities(&[1.0, 5.0], &[0.2, 1.0], 1.0, &mut u);
        assert_eq!(argmax(&u), Some(0));
    }

    #[test]
    fn zero_sums_give_finite_utilities_and_ties_go_to_the_lowest_index() {
        let mut u = Vec::new();
        utilities(&[0.0, 0.0, 0.0], &[0.0, 0.0, 0.0], 0.05, &mut u);
        assert!(u.iter().all(|x| *x == 0.0));
        assert_eq!(argmax(&u), Some(0));
        assert_eq!(argmax(&[]), None);
    }
}

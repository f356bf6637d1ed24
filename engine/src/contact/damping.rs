//! Viscoelastic damping set from a coefficient of restitution, as LIGGGHTS 3.8 does:
//! `β = ln e / √(ln² e + π²)`, `γ = −2 √(5/6) β √(S m*)` with `S = 2E* a` (normal) or `8G* a`
//! (tangential), i.e. `γ = √5 |β| √(S m*/…)` — the Tsuji-type damping whose restitution is
//! independent of impact speed for Hertz contacts.

/// `β(e)` for restitution `0 < e ≤ 1`.
pub fn beta(restitution: f64) -> f64 {
    let l = restitution.ln();
    l / (l * l + std::f64::consts::PI * std::f64::consts::PI).sqrt()
}

/// Restitution at and above which [`time_step_factor`] is 1: the damping at which the default
/// `time.safety` (0.15 of the Rayleigh time) was measured stable (to 0.19; README "Engine").
pub const CALIBRATION_RESTITUTION: f64 = 0.5;

/// Damping ratio of a pack's most damped vibration mode per unit `|β|`: the ratio `ζ = 3.5|β|`
/// reproduces the largest stable time steps bisected on a 300-grain glass pack compacted to
/// 100 MPa (0.19, 0.089, 0.060 and 0.060 of the Rayleigh time at e = 0.5, 0.1, 0.01, 0.0005;
/// README "Engine"). For comparison, the analytic damping ratio of two grains counter-rotating
/// on six contacts each (the tangential springs and dashpots at the contact points, `I =
/// 2mR²/5`) is `√2·√6·0.83|β| ≈ 2.9|β|`.
const MODE_DAMPING_PER_BETA: f64 = 3.5;

/// The factor by which viscous contact damping of restitution `e` lowers the stable time step
/// of a Hertz–Mindlin pack: the damped oscillator's stability bound `ω·dt < 2(√(1+ζ²) − ζ)`
/// at `ζ = 3.5|β(e)|`, relative to its value at [`CALIBRATION_RESTITUTION`], never above 1
/// (exactly 1 from `e = 0.5` up, so those runs keep their step). 0.46 at e = 0.1, 0.34 at
/// e = 0.01, 0.30 as e → 0.
pub fn time_step_factor(restitution: f64) -> f64 {
    if restitution >= CALIBRATION_RESTITUTION {
        return 1.0;
    }
    let bound = |e: f64| {
        let zeta = MODE_DAMPING_PER_BETA * beta(e).abs();
        (1.0 + zeta * zeta).sqrt() - zeta
    };
    (bound(restitution) / bound(CALIBRATION_RESTITUTION)).min(1.0)
}

/// Damping coefficient (kg/s) for contact stiffness scale `s` (N/m) and reduced mass `m_eff`.
#[inline]
pub fn coefficient(beta: f64, s: f64, m_eff: f64) -> f64 {
    -2.0 * (5.0f64 / 6.0).sqrt() * beta * (s * m_eff).sqrt()
}

#[cfg(test)]
mod tests {
    #[test]
    fn beta_matches_the_kit_value_for_e_half() {
        assert!((super::beta(0.5) - (-0.2154537619662468)).abs() < 1e-15);
        assert_eq!(super::beta(1.0), 0.0);
    }

    /// The factor is 1 at the calibration damping and above, falls monotonically as the
    /// damping grows, and keeps the steps the bisection found stable (README "Engine": stable
    /// at 0.089, 0.060, 0.060 of the Rayleigh time at e = 0.1, 0.01, 0.0005, unstable at 0.095,
    /// 0.063, 0.063): the default safety 0.15 times the factor stays below each stable step.
    #[test]
    fn the_time_step_factor_keeps_the_measured_stable_steps() {
        use super::time_step_factor as f;
        assert_eq!(f(0.5), 1.0);
        assert_eq!(f(0.9), 1.0);
        assert_eq!(f(1.0), 1.0);
        let es = [0.4, 0.2, 0.1, 0.05, 0.01, 1e-3, 5e-4, 1e-9];
        for w in es.windows(2) {
            assert!(f(w[1]) < f(w[0]), "not monotonic at e = {}", w[1]);
        }
        for (e, stable) in [(0.1, 0.089), (0.01, 0.060), (5e-4, 0.060)] {
            assert!(0.15 * f(e) < stable, "e = {e}: 0.15 × {} ≥ {stable}", f(e));
        }
        // and the limit: the factor of a vanishing restitution stays finite and positive
        assert!(f(1e-300) > 0.25 && f(1e-300) < 0.31, "{}", f(1e-300));
    }
}

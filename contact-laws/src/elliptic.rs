//! Complete elliptic integrals and the ring-load functions built from them.
//!
//! Conventions: the *parameter* `m = k²` (not the modulus `k`), `m1 = 1 − m`.
//!
//! * `K(m) = ∫₀^{π/2} dθ / √(1 − m sin²θ)`, `E(m) = ∫₀^{π/2} √(1 − m sin²θ) dθ`,
//!   both by the arithmetic–geometric mean (quadratic convergence, full double precision).
//! * Near `m → 1` both have a logarithmic singularity. For product integration we need it
//!   explicitly (DLMF 15.8.8 and 15.8.10 applied to `K = (π/2) ₂F₁(½,½;1;m)` and
//!   `E = (π/2) ₂F₁(−½,½;1;m)`):
//!
//!   `K(m) = S_K(m1) + L_K(m1) ln m1`, `L_K = −K(m1)/π`,
//!
//!   `E(m) = S_E(m1) + L_E(m1) ln m1`, `L_E = −(K(m1) − E(m1))/(2π)`,
//!
//!   where `S_K`, `S_E`, `L_K`, `L_E` are analytic in `m1` at `m1 = 0`.
//! * `T(m) = ((2 − m) K − 2E) / (2 m²)`: the function shared by the tangential (Cerruti) ring
//!   integral and the cos θ (torsion / bending) ring integral. `T(0) = π/32`. For small `m` the
//!   closed form cancels catastrophically, so a power series is used there.

use std::f64::consts::PI;

/// `K(m)` and `E(m)` together (one AGM sequence), for `0 ≤ m < 1`.
#[inline]
pub fn complete_k_e(m: f64) -> (f64, f64) {
    complete_k_e_with(m, 1.0 - m)
}

/// `K(m)` and `E(m)` given both `m` and `m1 = 1 − m` (pass `m1` exactly when `m → 1`).
///
/// The iteration starts from `√m1`, so it needs `m1 > 0`; next to the singular point `m`
/// may have rounded to 1 or an ulp above it, `m1` being the accurate complement.
#[inline]
pub fn complete_k_e_with(m: f64, m1: f64) -> (f64, f64) {
    debug_assert!(
        (0.0..=1.0 + 4.0 * f64::EPSILON).contains(&m) && m1 > 0.0 && m1 <= 1.0,
        "parameters m = {m}, m1 = {m1} outside [0, 1] (to rounding), (0, 1]"
    );
    let mut a = 1.0_f64;
    let mut g = m1.sqrt();
    // Σ 2^{n−1} c_n², c_0² = m.
    let mut sum = 0.5 * m;
    let mut pow2 = 0.5;
    for _ in 0..40 {
        let c = 0.5 * (a - g);
        pow2 *= 2.0;
        sum += pow2 * c * c;
        let a_next = 0.5 * (a + g);
        g = (a * g).sqrt();
        a = a_next;
        if c.abs() <= 1e-16 * a {
            break;
        }
    }
    let k = PI / (2.0 * a);
    (k, k * (1.0 - sum))
}

/// Coefficients of `ln m1` in `K(m)` and `E(m)`: `(L_K, L_E)` (see the module docs).
#[inline]
pub fn log_coefficients(m1: f64) -> (f64, f64) {
    let (kc, ec) = complete_k_e(m1);
    (-kc / PI, -(kc - ec) / (2.0 * PI))
}

/// Series coefficients of `T(m) = (π/2) Σ t_n mⁿ`, with `a_n = ((½)_n / n!)²`:
/// `t_n = a_{n+2} (2n+4)/(2n+3) − a_{n+1}/2`.
fn t_series(m: f64) -> f64 {
    // a_{n+1} = a_n ((2n+1)/(2n+2))²
    let mut a1 = 0.25; // a_1
    let mut a2 = a1 * (3.0_f64 / 4.0).powi(2); // a_2
    let mut sum = 0.0;
    let mut mp = 1.0;
    for n in 0..200 {
        let nf = n as f64;
        let t = a2 * (2.0 * nf + 4.0) / (2.0 * nf + 3.0) - 0.5 * a1;
        let term = t * mp;
        sum += term;
        if term.abs() < 1e-17 * sum.abs() {
            break;
        }
        mp *= m;
        a1 = a2;
        let r = (2.0 * nf + 5.0) / (2.0 * nf + 6.0);
        a2 *= r * r;
    }
    0.5 * PI * sum
}

/// Below this parameter `T(m)` is summed as a series (the closed form loses ~|log10 m|·2 digits).
const T_SERIES_BELOW: f64 = 0.25;

/// `T(m) = ((2 − m) K(m) − 2E(m)) / (2m²)`, for `0 ≤ m < 1`.
#[inline]
pub fn t_function(m: f64) -> f64 {
    if m < T_SERIES_BELOW {
        t_series(m)
    } else {
        let (k, e) = complete_k_e(m);
        ((2.0 - m) * k - 2.0 * e) / (2.0 * m * m)
    }
}

/// The two ring functions `(K(m), T(m))` at one point (`m1 = 1 − m` passed exactly).
#[inline]
pub fn ring_values(m: f64, m1: f64) -> (f64, f64) {
    let (k, e) = complete_k_e_with(m, m1);
    let t = if m < T_SERIES_BELOW { t_series(m) } else { ((2.0 - m) * k - 2.0 * e) / (2.0 * m * m) };
    (k, t)
}

/// Coefficients of `ln m1` in `K(m)` and in `T(m)`.
#[inline]
pub fn ring_log_coefficients(m: f64, m1: f64) -> (f64, f64) {
    let (lk, le) = log_coefficients(m1);
    (lk, ((2.0 - m) * lk - 2.0 * le) / (2.0 * m * m))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference values of K and E (Abramowitz & Stegun table 17.1 / DLMF 19.3, 15+ digits).
    #[test]
    fn k_e_match_reference_values() {
        let (k0, e0) = complete_k_e(0.0);
        assert!((k0 - PI / 2.0).abs() < 1e-15 && (e0 - PI / 2.0).abs() < 1e-15);
        let (k, e) = complete_k_e(0.5);
        assert!((k - 1.854_074_677_301_372).abs() < 1e-14, "K(1/2) = {k}");
        assert!((e - 1.350_643_881_047_675).abs() < 1e-14, "E(1/2) = {e}");
        let (k, e) = complete_k_e(0.9);
        assert!((k - 2.578_092_113_348_173).abs() < 1e-13, "K(0.9) = {k}");
        assert!((e - 1.104_774_732_704_073).abs() < 1e-13, "E(0.9) = {e}");
    }

    /// Legendre's relation E K' + E' K − K K' = π/2 ties K, E at m and 1 − m together.
    #[test]
    fn legendre_relation_holds() {
        for &m in &[1e-6, 0.01, 0.3, 0.5, 0.77, 0.999, 1.0 - 1e-9] {
            let (k, e) = complete_k_e(m);
            let (kc, ec) = complete_k_e(1.0 - m);
            let lhs = e * kc + ec * k - k * kc;
            assert!((lhs - PI / 2.0).abs() < 1e-12 * k.max(kc), "m = {m}: {lhs}");
        }
    }

    /// The non-logarithmic parts S = F − L ln m1 must tend to their known limits as m1 → 0:
    /// K ~ ln 4 − ½ ln m1 (so S_K → ln 4) and E → 1.
    #[test]
    fn log_split_has_the_right_limits() {
        for &m1 in &[1e-6, 1e-9, 1e-12] {
            let (k, e) = complete_k_e_with(1.0 - m1, m1);
            let (lk, le) = log_coefficients(m1);
            let sk = k - lk * m1.ln();
            let se = e - le * m1.ln();
            assert!((sk - 4f64.ln()).abs() < 10.0 * m1.sqrt(), "S_K({m1}) = {sk}");
            assert!((se - 1.0).abs() < 10.0 * m1.sqrt(), "S_E({m1}) = {se}");
            assert!((lk + 0.5).abs() < m1, "L_K = {lk}");
        }
    }

    /// Series and closed form of T agree where both are accurate.
    #[test]
    fn t_series_matches_closed_form() {
        for &m in &[0.25, 0.3, 0.5, 0.7] {
            let (k, e) = complete_k_e(m);
            let closed = ((2.0 - m) * k - 2.0 * e) / (2.0 * m * m);
            let series = t_series(m);
            assert!((closed - series).abs() < 1e-13 * closed, "m = {m}: {closed} vs {series}");
        }
        assert!((t_function(0.0) - PI / 32.0).abs() < 1e-16);
    }

    /// T(m) = ∫₀^{π/2} sin²φ cos²φ (1 − m sin²φ)^{−3/2} dφ / 2 (direct quadrature).
    #[test]
    fn t_matches_its_defining_integral() {
        for &m in &[0.0, 0.1, 0.6, 0.9] {
            let n = 20000;
            let h = 0.5 * PI / n as f64;
            let mut s = 0.0;
            for i in 0..n {
                let p = (i as f64 + 0.5) * h;
                let (sn, cs) = p.sin_cos();
                s += sn * sn * cs * cs * (1.0 - m * sn * sn).powf(-1.5);
            }
            let t = t_function(m);
            assert!((0.5 * s * h - t).abs() < 1e-9, "m = {m}: {} vs {t}", 0.5 * s * h);
        }
    }
}

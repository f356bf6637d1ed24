//! Closed-form effective-medium moduli of random packs of identical spheres — the theory the
//! engine's probed moduli are compared with (`engine::probe`).
//!
//! Both follow from the uniform-strain (Voigt) average over an isotropic contact network of
//! coordination `C` and porosity `φ`: `K = C(1−φ) k_n / (6πR)`,
//! `G = C(1−φ) (k_n + 1.5 k_t) / (10πR)` for contact stiffnesses `k_n`, `k_t` (two grains in
//! series), e.g. Mavko, Mukerji & Dvorkin, *The Rock Physics Handbook*, §5.4.

use crate::analytic::dny94_fits;
use crate::params::{CementedContact, Elastic};
use crate::{solve, ContactError, Geometry, Mode, SolverOptions};
use std::f64::consts::PI;

/// Hertz–Mindlin (Digby 1981 without initial bonding, = Walton 1987 no-slip) moduli of a dry
/// pack under hydrostatic pressure `pressure` (Pa): the mean contact force
/// `F = 4πR²P/(C(1−φ))` on Hertz contacts, `k_n = 2Ga/(1−ν)`, `k_t = 4Ga/(2−ν)`:
/// `K = [C²(1−φ)²G²P / (18π²(1−ν)²)]^{1/3}`,
/// `G = (5−4ν)/(5(2−ν)) · [3C²(1−φ)²G²P / (2π²(1−ν)²)]^{1/3}`. Returns `(K, G)`, Pa.
pub fn hertz_mindlin_pack(grain: &Elastic, coordination: f64, porosity: f64, pressure: f64) -> (f64, f64) {
    let (g, nu) = (grain.shear_modulus, grain.poisson);
    let c2 = (coordination * (1.0 - porosity)).powi(2);
    let k = (c2 * g * g * pressure / (18.0 * PI * PI * (1.0 - nu).powi(2))).cbrt();
    let shear = (5.0 - 4.0 * nu) / (5.0 * (2.0 - nu))
        * (3.0 * c2 * g * g * pressure / (2.0 * PI * PI * (1.0 - nu).powi(2))).cbrt();
    (k, shear)
}

/// The contact-cement model (Dvorkin, Nur & Yin 1994; Dvorkin & Nur 1996): identical spheres
/// of porosity `porosity` (before cementation) and coordination `coordination`, cement
/// radius `alpha = b/R` at every contact:
/// `K = C(1−φ) M_c S_n / 6`, `G = 3K/5 + 3C(1−φ) G_c S_t / 20`, `M_c = K_c + 4G_c/3`, with the
/// fitted `S_n`, `S_t` of [`dny94_fits`] (valid for `0.1 ≤ Λ ≤ 1`). Returns `(K, G)`, Pa.
pub fn contact_cement(grain: &Elastic, cement: &Elastic, coordination: f64, porosity: f64, alpha: f64) -> (f64, f64) {
    contact_cement_from_factors(cement, coordination, porosity, &[dny94_fits(grain, cement, alpha)])
}

/// [`contact_cement`] for a network whose contacts have different cement radii `alphas`
/// (`b/R` of each): the model is linear in the contacts, so `S_n`, `S_t` are averaged over
/// them (not evaluated at the mean α, which overestimates: `S(α)` is concave).
pub fn contact_cement_network(
    grain: &Elastic,
    cement: &Elastic,
    coordination: f64,
    porosity: f64,
    alphas: &[f64],
) -> (f64, f64) {
    if alphas.is_empty() {
        return (0.0, 0.0);
    }
    let factors: Vec<(f64, f64)> = alphas.iter().map(|&x| dny94_fits(grain, cement, x)).collect();
    contact_cement_from_factors(cement, coordination, porosity, &factors)
}

/// The contact-cement closed form from given `(S_n, S_t)` of each contact, averaged:
/// `K = C(1−φ) M_c ⟨S_n⟩ / 6`, `G = 3K/5 + 3C(1−φ) G_c ⟨S_t⟩ / 20`. Returns `(K, G)`, Pa.
pub fn contact_cement_from_factors(
    cement: &Elastic,
    coordination: f64,
    porosity: f64,
    factors: &[(f64, f64)],
) -> (f64, f64) {
    if factors.is_empty() {
        return (0.0, 0.0);
    }
    let (sn, st) = factors.iter().fold((0.0, 0.0), |(a, b), &(n, t)| (a + n, b + t));
    let m = factors.len() as f64;
    let n = coordination * (1.0 - porosity);
    let k = n * cement.constrained_modulus() * (sn / m) / 6.0;
    (k, 0.6 * k + 3.0 * n * cement.shear_modulus * (st / m) / 20.0)
}

/// The contact-cement model's `S_n`, `S_t` from the solution of the contact laws (eqns 12
/// and 18, point contact of identical spheres, cement radius `α = b/R`) instead of the
/// fits: by the fits' own definition `S_n = k_n/(2πR M_c)`, `S_t = k_t/(2πR G_c)` with `k`
/// the stiffness per grain ([`ModeSolution::stiffness`](crate::ModeSolution)).
pub fn solved_cement_factors(
    grain: &Elastic,
    cement: &Elastic,
    alpha: f64,
    options: &SolverOptions,
) -> Result<(f64, f64), ContactError> {
    let contact = CementedContact {
        grain: *grain,
        cement: *cement,
        grain_radius: 1.0,
        cement_radius: alpha,
        geometry: Geometry::PointContact,
    };
    let normal = solve(&contact, Mode::Normal, options)?.stiffness;
    let shear = solve(&contact, Mode::Shear, options)?.stiffness;
    Ok((normal / (2.0 * PI * cement.constrained_modulus()), shear / (2.0 * PI * cement.shear_modulus)))
}

/// Nodes of [`contact_cement_network_solved`]'s interpolation in α.
pub const SOLVED_FACTOR_NODES: usize = 32;

/// [`contact_cement_network`] with each contact's `S_n`, `S_t` from the contact laws'
/// solution ([`solved_cement_factors`]) rather than the fits: the closed form without its
/// fitting error (the fits miss the solution by up to a few percent inside their window and
/// more outside it). The factors are solved at [`SOLVED_FACTOR_NODES`] values of α spaced
/// evenly in `ln α` over the contacts' range and interpolated linearly in `(ln α, ln S)`
/// (`S` is close to a power of α). Returns `(K, G)`, Pa.
pub fn contact_cement_network_solved(
    grain: &Elastic,
    cement: &Elastic,
    coordination: f64,
    porosity: f64,
    alphas: &[f64],
    options: &SolverOptions,
) -> Result<(f64, f64), ContactError> {
    if alphas.is_empty() {
        return Ok((0.0, 0.0));
    }
    let (lo, hi) = alphas.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    let factors: Vec<(f64, f64)> = if hi / lo - 1.0 < 1e-9 {
        vec![solved_cement_factors(grain, cement, lo, options)?; alphas.len()]
    } else {
        let (l0, l1) = (lo.ln(), hi.ln());
        let step = (l1 - l0) / (SOLVED_FACTOR_NODES - 1) as f64;
        let nodes = (0..SOLVED_FACTOR_NODES)
            .map(|i| {
                let alpha = if i + 1 == SOLVED_FACTOR_NODES { hi } else { (l0 + i as f64 * step).exp() };
                solved_cement_factors(grain, cement, alpha, options).map(|(n, t)| (n.ln(), t.ln()))
            })
            .collect::<Result<Vec<_>, _>>()?;
        alphas
            .iter()
            .map(|&x| {
                let u = ((x.ln() - l0) / step).clamp(0.0, (SOLVED_FACTOR_NODES - 1) as f64);
                let i = (u.floor() as usize).min(SOLVED_FACTOR_NODES - 2);
                let w = u - i as f64;
                let lerp = |a: f64, b: f64| ((1.0 - w) * a + w * b).exp();
                (lerp(nodes[i].0, nodes[i + 1].0), lerp(nodes[i].1, nodes[i + 1].1))
            })
            .collect()
    };
    Ok(contact_cement_from_factors(cement, coordination, porosity, &factors))
}

/// Cement radius ratio `α = b/R` of the contact-cement scheme (cement at the contacts) for a
/// cement volume fraction `cement_fraction` of the pore space of a pack of porosity `porosity`:
/// `α = 2[(φ0 − φ)/(3C(1−φ0))]^{1/4}`, `φ0 − φ = cement_fraction·φ0`.
pub fn contact_cement_alpha(porosity: f64, coordination: f64, cement_fraction: f64) -> f64 {
    2.0 * (cement_fraction * porosity / (3.0 * coordination * (1.0 - porosity))).powf(0.25)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analytic::hertz_contact_radius;

    /// Walton's closed form is the uniform-strain sum over Hertz–Mindlin contacts carrying the
    /// mean force of the pressure: K = C(1−φ)k_n/(6πR), G = C(1−φ)(k_n + 1.5k_t)/(10πR).
    #[test]
    fn hertz_mindlin_pack_is_the_uniform_strain_sum_of_hertz_contacts() {
        let grain = Elastic::glass();
        let (g, nu) = (grain.shear_modulus, grain.poisson);
        for (c, phi, p, r) in [(6.0, 0.36, 20e6, 1e-4), (8.0, 0.4, 1e6, 3e-3), (4.5, 0.42, 100e6, 2e-4)] {
            let force = 4.0 * PI * r * r * p / (c * (1.0 - phi));
            let a = hertz_contact_radius(&grain, r, force);
            let (kn, kt) = (2.0 * g * a / (1.0 - nu), 4.0 * g * a / (2.0 - nu));
            let (k, shear) = hertz_mindlin_pack(&grain, c, phi, p);
            assert!((k / (c * (1.0 - phi) * kn / (6.0 * PI * r)) - 1.0).abs() < 1e-12);
            assert!((shear / (c * (1.0 - phi) * (kn + 1.5 * kt) / (10.0 * PI * r)) - 1.0).abs() < 1e-12);
        }
    }

    /// The cement model's K is the uniform-strain sum of contacts of normal stiffness
    /// `π M_c R S_n` (the definition of S_n); α of the scheme grows as the fourth root.
    #[test]
    fn contact_cement_is_linear_in_the_network_and_alpha_a_fourth_root() {
        let (grain, cement) = (Elastic::glass(), Elastic::epoxy());
        let (k1, g1) = contact_cement(&grain, &cement, 6.0, 0.36, 0.3);
        let (k2, g2) = contact_cement(&grain, &cement, 12.0, 0.36, 0.3);
        assert!((k2 / k1 - 2.0).abs() < 1e-12 && (g2 / g1 - 2.0).abs() < 1e-12);
        // one α for every contact: the network form is the closed form
        let (kn, gn) = contact_cement_network(&grain, &cement, 6.0, 0.36, &[0.3; 5]);
        assert!((kn / k1 - 1.0).abs() < 1e-12 && (gn / g1 - 1.0).abs() < 1e-12);
        let a1 = contact_cement_alpha(0.36, 6.0, 0.1);
        assert!((contact_cement_alpha(0.36, 6.0, 1.6) / a1 - 2.0).abs() < 1e-12);
        // 10% of the pore space at C = 6, φ = 0.36: α ≈ 0.43
        assert!((a1 - 2.0 * (0.036f64 / (18.0 * 0.64)).powf(0.25)).abs() < 1e-15);
    }

    /// The solved network form interpolates the per-contact solution: against direct solves
    /// at off-node α (a spread like a cemented pack's, 0.08–0.6), the mean factors agree to
    /// 1e-4; one α for every contact is solved directly.
    #[test]
    fn solved_contact_cement_interpolates_the_contact_law_solution() {
        let (grain, cement, options) = (Elastic::glass(), Elastic::epoxy(), SolverOptions::default());
        let alphas: Vec<f64> = (0..9).map(|i| 0.08 + 0.065 * i as f64 + 0.013 * ((i * i) % 5) as f64).collect();
        let direct: Vec<(f64, f64)> =
            alphas.iter().map(|&a| solved_cement_factors(&grain, &cement, a, &options).unwrap()).collect();
        let (k_direct, g_direct) = contact_cement_from_factors(&cement, 6.5, 0.37, &direct);
        let (k, g) = contact_cement_network_solved(&grain, &cement, 6.5, 0.37, &alphas, &options).unwrap();
        assert!((k / k_direct - 1.0).abs() < 1e-4, "K {k} vs direct {k_direct}");
        assert!((g / g_direct - 1.0).abs() < 1e-4, "G {g} vs direct {g_direct}");
        let one = contact_cement_network_solved(&grain, &cement, 6.5, 0.37, &[0.3; 4], &options).unwrap();
        assert_eq!(one, contact_cement_from_factors(&cement, 6.5, 0.37, &[direct_at(0.3); 4]));
        fn direct_at(a: f64) -> (f64, f64) {
            solved_cement_factors(&Elastic::glass(), &Elastic::epoxy(), a, &SolverOptions::default()).unwrap()
        }
    }
}

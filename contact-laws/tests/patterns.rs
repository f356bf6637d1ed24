//! The paper's stress patterns (Figs 2, 5, 6), its Appendix B remark on torsion, and the
//! Dvorkin–Nur–Yin (1994) contact-cement fits.

mod common;
use common::*;
use contact_laws::analytic::{dny94_fits, dny94_lambdas, rigid_punch_stiffness};
use contact_laws::*;

/// Fig. 2: point contact, ν = νc = 0.28, b/R = 0.33. Soft cement peaks at the centre, stiff
/// cement at the cement edge, in normal and shear.
#[test]
fn fig2_soft_cement_peaks_at_centre_stiff_at_cement_edge() {
    let g = Elastic::new(26.2e9, 0.28);
    for mode in [Mode::Normal, Mode::Shear] {
        for (gc_over_g, expected) in [
            (1e-3, PeakLocation::Center),
            (0.01, PeakLocation::Center),
            (10.0, PeakLocation::CementEdge),
            (100.0, PeakLocation::CementEdge),
        ] {
            let c = contact(g, Elastic::new(gc_over_g * g.shear_modulus, 0.28), 1.0, 0.33, Geometry::PointContact);
            let s = solve(&c, mode, &SolverOptions::default()).unwrap();
            assert_eq!(s.peak.location, expected, "{mode:?} Gc/G={gc_over_g}");
            assert!(s.peak.peak_to_mean > 1.0);
        }
    }
}

/// Figs 5 and 6: b/R = 0.7, a/R = 0.105, glass; cement (K, G) from (1.7, 0.5) GPa to
/// (170, 50) GPa. Soft cement peaks at the contact edge r = a, stiff at r = b.
#[test]
fn fig5_fig6_soft_cement_peaks_at_contact_edge_stiff_at_cement_edge() {
    let geometry = Geometry::Precompacted { contact_radius: 0.105 };
    for mode in [Mode::Normal, Mode::Shear] {
        let soft = contact(glass(), Elastic::from_bulk_shear(1.7e9, 0.5e9), 1.0, 0.7, geometry);
        let stiff = contact(glass(), Elastic::from_bulk_shear(170e9, 50e9), 1.0, 0.7, geometry);
        let s = solve(&soft, mode, &SolverOptions::default()).unwrap();
        assert_eq!(s.peak.location, PeakLocation::ContactEdge, "{mode:?} soft");
        assert!((s.peak.r_over_b - 0.15).abs() < 1e-12);
        let s = solve(&stiff, mode, &SolverOptions::default()).unwrap();
        assert_eq!(s.peak.location, PeakLocation::CementEdge, "{mode:?} stiff");
    }
}

/// The contact-cement model (Dvorkin, Nur & Yin 1994; Mavko et al., Rock Physics Handbook):
/// Sn = k_n/(2πR·Mc), St = k_t/(2πR·Gc) (k per grain, point contact). Inside the fits'
/// window 0.1 ≤ Λ ≤ 1 (0.1 ≤ α ≤ 0.5) they are least-squares fits to solutions of these same
/// equations; their residual is not published. We measured at most 5.5% and test at 7%.
/// Outside the window (Λ = 3) the fits exceed the rigid-punch bound that our solution obeys.
#[test]
fn contact_cement_fits_agree_inside_their_window_and_break_the_punch_bound_outside() {
    let grain = Elastic::new(1e9, 0.25);
    let pi = std::f64::consts::PI;
    for nu_c in [0.25, 0.35] {
        for lambda_t in [0.1, 0.3, 1.0] {
            let cement = Elastic::new(lambda_t * pi * grain.shear_modulus, nu_c);
            let (lambda_n, _) = dny94_lambdas(&grain, &cement);
            for alpha in [0.1, 0.2, 0.3, 0.5] {
                let c = contact(grain, cement, 1.0, alpha, Geometry::PointContact);
                let sn = stiffness(&c, Mode::Normal) / (2.0 * pi * cement.constrained_modulus());
                let st = stiffness(&c, Mode::Shear) / (2.0 * pi * cement.shear_modulus);
                let (fsn, fst) = dny94_fits(&grain, &cement, alpha);
                assert!(rel(fst, st) < 0.07, "St: Λt={lambda_t} α={alpha}: fit {fst} vs {st}");
                if (0.1..=1.0).contains(&lambda_n) {
                    assert!(rel(fsn, sn) < 0.07, "Sn: Λn={lambda_n} α={alpha}: fit {fsn} vs {sn}");
                }
            }
        }
    }
    // outside: Λt = 3
    let cement = Elastic::new(3.0 * pi * grain.shear_modulus, 0.3);
    for alpha in [0.1, 0.3] {
        let c = contact(grain, cement, 1.0, alpha, Geometry::PointContact);
        let kt = stiffness(&c, Mode::Shear);
        let punch = rigid_punch_stiffness(Mode::Shear, &grain, alpha);
        assert!(kt < punch);
        let (_, fst) = dny94_fits(&grain, &cement, alpha);
        let fit_k = fst * 2.0 * pi * cement.shear_modulus;
        assert!(fit_k > punch, "the fit should exceed the punch bound here: {fit_k} vs {punch}");
    }
}

/// Why the closed-form contact-cement theory sits above the engine for glass beads and epoxy
/// (README, "Elastic moduli"): the pair's Λn = 0.083 lies below the fits' window, where the
/// S_n fit grows faster than the solution as Λn falls. Inside the window its residual changes
/// sign (the least-squares scatter, within the 7% tested above); at glass/epoxy it is high at
/// every α of a cemented pack, and higher still further out (Λn = 0.05).
#[test]
fn sn_fit_overestimates_the_solution_for_glass_and_epoxy_below_its_window() {
    let (grain, epoxy) = (Elastic::glass(), Elastic::epoxy());
    let (lambda_n, _) = dny94_lambdas(&grain, &epoxy);
    assert!((0.08..0.1).contains(&lambda_n), "glass/epoxy Λn = {lambda_n}");
    let fit_error = |cement: Elastic, alpha: f64| {
        let c = contact(grain, cement, 1.0, alpha, Geometry::PointContact);
        let sn = stiffness(&c, Mode::Normal) / (2.0 * std::f64::consts::PI * cement.constrained_modulus());
        dny94_fits(&grain, &cement, alpha).0 / sn - 1.0
    };
    for alpha in [0.1, 0.2, 0.3, 0.5] {
        let e = fit_error(epoxy, alpha);
        assert!(e > 0.02 && e < 0.07, "glass/epoxy α={alpha}: S_n fit {:+.2}% off the solution", 100.0 * e);
        // the same pair with the cement's shear modulus scaled to Λn = 0.05: further off
        let softer = Elastic::new(epoxy.shear_modulus * 0.05 / lambda_n, epoxy.poisson);
        let e_out = fit_error(softer, alpha);
        assert!(e_out > e + 0.05, "Λn = 0.05, α={alpha}: {:+.2}% vs {:+.2}%", 100.0 * e_out, 100.0 * e);
    }
    // inside the window the residual takes both signs
    let inside: Vec<f64> = [0.2, 1.0]
        .iter()
        .map(|&l| fit_error(Elastic::new(epoxy.shear_modulus * l / lambda_n, epoxy.poisson), 0.2))
        .collect();
    assert!(inside[0] < 0.0 && inside[1] > 0.0, "inside the window: {inside:?}");
}

/// Appendix B: "twisting shear stresses ... qualitatively similar to Fig. 2": soft cement on a
/// point contact concentrates the twisting traction near the centre, stiff at the cement edge.
#[test]
fn torsion_soft_cement_peaks_near_centre_stiff_at_cement_edge() {
    let g = Elastic::new(26.2e9, 0.28);
    let soft = contact(g, Elastic::new(1e-3 * g.shear_modulus, 0.28), 1.0, 0.33, Geometry::PointContact);
    let s = solve(&soft, Mode::Torsion, &SolverOptions::default()).unwrap();
    assert!(s.peak.r_over_b < 0.1, "soft torsion peak at r/b = {}", s.peak.r_over_b);
    let stiff = contact(g, Elastic::new(100.0 * g.shear_modulus, 0.28), 1.0, 0.33, Geometry::PointContact);
    let s = solve(&stiff, Mode::Torsion, &SolverOptions::default()).unwrap();
    assert_eq!(s.peak.location, PeakLocation::CementEdge);
}

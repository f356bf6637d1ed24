//! Which pairs the cement bonds: on a lattice with contacts along x and narrow gaps along y
//! and z, the default rule (`GapBonds::Bridged`) bonds the gaps a pendular bridge of the
//! bond's volume spans as well as the contacts; `GapBonds::None` bonds the contacts only. In
//! both the deposited cement volume adds up to the requested one, with equal volumes per bond
//! or one cement radius ratio for all (`Distribution::EqualRatio`).

use contact_laws::fidelity::{BondModel, Fidelity};
use contact_laws::yield_check::YieldCriterion;
use contact_laws::Elastic;
use engine::cementation::{cement, CementSpec, Distribution, GapBonds};
use engine::contact::HertzMindlin;
use engine::Simulation;

mod common;
use glam::DVec3;

const R: f64 = 1e-4;

/// 3×3×3 grains, overlapping by 1e-3 R along x, 1e-3 R apart along y and z.
fn lattice() -> Simulation {
    let spacing = DVec3::new(2.0 * R - 1e-3 * R, 2.0 * R + 1e-3 * R, 2.0 * R + 1e-3 * R);
    let pack = common::lattice_pack(3, spacing, R);
    Simulation::new(&pack, 2500.0, HertzMindlin::new(66.9e9, 0.2766, 0.5, 0.5), 1e-9, 0.2 * R)
}

fn cemented(gaps: GapBonds) -> engine::cementation::CementReport {
    cemented_with(gaps, Distribution::EqualVolume).1
}

fn cemented_with(gaps: GapBonds, distribution: Distribution) -> (Simulation, engine::cementation::CementReport) {
    let mut sim = lattice();
    let model = BondModel {
        fidelity: Fidelity::Exact,
        grain: Elastic::from_bulk_shear(49.9e9, 26.2e9),
        cement: Elastic::from_bulk_shear(6.8e9, 2.0e9),
        solver: Default::default(),
        table: None,
    };
    let spec = CementSpec {
        name: "epoxy".into(),
        criterion: YieldCriterion::StrengthTriple {
            tensile_strength: 60e6,
            compressive_strength: 100e6,
            shear_strength: 40e6,
        },
        volume_fraction: 0.1,
        distribution,
        gaps,
        model: &model,
        restitution: 0.5,
        after_failure: Default::default(),
        time_step_safety: 1.0,
    };
    let report = cement(&mut sim, &spec).unwrap();
    assert_eq!(sim.bonds.len(), report.bonds_formed);
    (sim, report)
}

#[test]
fn bridged_gaps_are_bonded_by_default_and_none_bonds_only_the_contacts() {
    let bridged = cemented(GapBonds::Bridged);
    // one contact along x per grain; two gaps (y, z) per grain, each spanned by the bridge
    // (1e-3 R against V_bond^{1/3} ≈ 0.5 R)
    assert_eq!((bridged.contacts, bridged.bonds_formed, bridged.gap_bonds), (27, 81, 54), "{bridged:?}");
    let none = cemented(GapBonds::None);
    assert_eq!((none.contacts, none.bonds_formed, none.gap_bonds), (27, 27, 0), "{none:?}");
    for r in [&bridged, &none] {
        assert!((r.cement_volume_deposited / r.cement_volume_requested - 1.0).abs() < 1e-6, "{r:?}");
    }
    // the same cement on a third of the bonds: wider rings
    assert!(none.mean_cement_radius_ratio > bridged.mean_cement_radius_ratio);
}

/// The two sharing rules on bonds of two kinds (precompacted contacts along x, gaps along y
/// and z): equal volumes give the contacts and the gaps different cement radii, `EqualRatio`
/// gives every bond the same `b/R_eq` (the contact-cement model's one α); both deposit the
/// requested volume.
#[test]
fn equal_ratio_gives_every_bond_one_alpha_and_deposits_the_requested_volume() {
    let alphas = |sim: &Simulation| -> Vec<f64> {
        sim.bonds.geometry.iter().map(|g| g.cement_radius / g.equivalent_radius).collect()
    };
    let spread = |a: &[f64]| {
        let (lo, hi) = a.iter().fold((f64::INFINITY, 0.0f64), |(l, h), &x| (l.min(x), h.max(x)));
        hi / lo - 1.0
    };
    let (by_volume, rv) = cemented_with(GapBonds::Bridged, Distribution::EqualVolume);
    let (by_ratio, rr) = cemented_with(GapBonds::Bridged, Distribution::EqualRatio);
    assert_eq!((rv.bonds_formed, rr.bonds_formed), (81, 81));
    for r in [&rv, &rr] {
        assert!((r.cement_volume_deposited / r.cement_volume_requested - 1.0).abs() < 1e-6, "{r:?}");
    }
    assert!(spread(&alphas(&by_volume)) > 1e-3, "equal volumes: α {:?}", alphas(&by_volume));
    assert!(spread(&alphas(&by_ratio)) < 1e-12, "equal ratio: α {:?}", alphas(&by_ratio));
    let v: Vec<f64> = by_ratio.bonds.geometry.iter().map(|g| g.cement_volume).collect();
    assert!(spread(&v) > 1e-3, "equal ratio: the contacts and the gaps hold different volumes");
}

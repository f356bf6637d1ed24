//! Which pairs the cement bonds: on a lattice with contacts along x and narrow gaps along y
//! and z, the default rule (`GapBonds::Bridged`) bonds the gaps a pendular bridge of the
//! bond's volume spans as well as the contacts; `GapBonds::None` bonds the contacts only. In
//! both the deposited cement volume adds up to the requested one.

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
        distribution: Distribution::EqualVolume,
        gaps,
        model: &model,
        restitution: 0.5,
        after_failure: Default::default(),
        time_step_safety: 1.0,
    };
    let report = cement(&mut sim, &spec).unwrap();
    assert_eq!(sim.bonds.len(), report.bonds_formed);
    report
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

//! A single cemented bond between two glass beads, driven by prescribed displacements and
//! rotations: its stiffnesses are the contact laws' (point contact, precompacted, separated),
//! it breaks at the load and place the yield criterion predicts (soft cement at the centre or
//! the contact edge, stiff cement at the cement edge), its frame is objective, a broken bond
//! is a Hertz–Mindlin contact, and a bonded pair conserves energy without damping.

use contact_laws::fidelity::{BondModel, Fidelity};
use contact_laws::properties::{BondGeometry as LawGeometry, BondProperties};
use contact_laws::table::{ContactTable, TableKey};
use contact_laws::yield_check::{check_cement_at, BondLoads, BondOutcome, YieldCriterion, YieldLocation};
use contact_laws::{solve, CementedContact, Elastic, Geometry, Mode, SolverOptions};
use engine::bonds::{AfterFailure, BreakCause, Cement};
use engine::cementation::form_bond;
use engine::contact::HertzMindlin;
use engine::{Pack, PeriodicCell, Simulation};
use glam::{DMat3, DQuat, DVec3};
use std::sync::OnceLock;

const K_GLASS: f64 = 49.9e9;
const G_GLASS: f64 = 26.2e9;
const RHO: f64 = 2500.0;
const R: f64 = 1e-4;

fn glass() -> Elastic {
    Elastic::from_bulk_shear(K_GLASS, G_GLASS)
}
fn epoxy() -> Elastic {
    Elastic::from_bulk_shear(6.8e9, 2.0e9)
}
fn stiff_cement() -> Elastic {
    Elastic::from_bulk_shear(170e9, 50e9)
}

/// Epoxy strengths (typical cured bisphenol-A epoxy: tensile ≈ 60 MPa, shear ≈ 40 MPa,
/// compressive ≈ 100 MPa); the test only needs the criterion's arithmetic.
fn strengths() -> YieldCriterion {
    YieldCriterion::StrengthTriple { tensile_strength: 60e6, compressive_strength: 100e6, shear_strength: 40e6 }
}

fn law() -> HertzMindlin {
    let g = glass();
    let e = 2.0 * g.shear_modulus * (1.0 + g.poisson);
    HertzMindlin::new(e, g.poisson, 1.0, 0.5)
}

fn glass_epoxy_table() -> &'static ContactTable {
    static T: OnceLock<ContactTable> = OnceLock::new();
    T.get_or_init(|| ContactTable::build(TableKey::new(glass(), epoxy(), 1).unwrap(), &|_, _| {}).unwrap())
}

/// The three geometries of the paper's Fig. 1, with the grains' centre distance.
#[derive(Clone, Copy, Debug)]
enum Kind {
    Point,
    Precompacted,
    Separated,
}

impl Kind {
    /// (law geometry for a grain radius R, centre distance, cement radius b)
    fn geometry(self) -> (Geometry, f64, f64) {
        match self {
            Kind::Point => (Geometry::PointContact, 2.0 * R, 0.4 * R),
            Kind::Precompacted => {
                // a = 0.1 R from an overlap δ = a²/R*, R* = R/2
                let a = 0.1 * R;
                (Geometry::Precompacted { contact_radius: a }, 2.0 * R - a * a / (0.5 * R), 0.5 * R)
            }
            Kind::Separated => (Geometry::Separated { half_gap: 0.01 * R }, 2.0 * R + 0.02 * R, 0.4 * R),
        }
    }
}

/// Two bonded grains (ids 1 and 2, along x) in a large periodic box, no damping.
fn bonded_pair(kind: Kind, cement: Elastic, fidelity: Fidelity) -> (Simulation, BondProperties, CementedContact) {
    bonded_pair_with(kind, cement, fidelity, strengths())
}

/// [`bonded_pair`] with a given cement strength.
fn bonded_pair_with(
    kind: Kind,
    cement: Elastic,
    fidelity: Fidelity,
    criterion: YieldCriterion,
) -> (Simulation, BondProperties, CementedContact) {
    let (geometry, distance, b) = kind.geometry();
    let c = 1e-3;
    let pack = Pack {
        cell: PeriodicCell::new(DVec3::ZERO, DVec3::splat(2.0 * c)),
        ids: vec![1, 2],
        positions: vec![DVec3::new(c - 0.5 * distance, c, c), DVec3::new(c + 0.5 * distance, c, c)],
        radii: vec![R, R],
    };
    let mut sim = Simulation::new(&pack, RHO, law(), 1e-9, 0.3 * R);
    let contact = CementedContact { grain: glass(), cement, grain_radius: R, cement_radius: b, geometry };
    let model = BondModel {
        fidelity,
        grain: glass(),
        cement,
        solver: SolverOptions::default(),
        table: (fidelity == Fidelity::Table).then(glass_epoxy_table),
    };
    let lg = LawGeometry { radius_1: R, radius_2: R, cement_radius: b, geometry };
    let props = model.bond(&lg, &mut Vec::new()).unwrap();
    let (i, j) = (index(&sim, 1), index(&sim, 2));
    let bond = form_bond(&sim, &sim.pair_history(), i, j, &lg, &props, 1.0, 0);
    sim.bonds.cements.push(Cement { name: "test".into(), criterion, after_failure: Default::default() });
    sim.add_bonds(vec![bond]).unwrap();
    (sim, props, contact)
}

fn index(sim: &Simulation, id: u64) -> usize {
    sim.particles.id.iter().position(|x| *x == id).unwrap()
}

/// Advance the bond by one prescribed increment: grain 2 displaced by `du` (its velocity
/// `du/dt` over the step), spins `w1`, `w2`; returns the force and torque on grain 1.
fn drive(sim: &mut Simulation, du: DVec3, w1: DVec3, w2: DVec3) -> (DVec3, DVec3) {
    let (i, j) = (index(sim, 1), index(sim, 2));
    let dt = sim.dt;
    let p = &mut sim.particles;
    p.position[j] += du;
    p.velocity[i] = DVec3::ZERO;
    p.velocity[j] = du / dt;
    p.angular_velocity[i] = w1;
    p.angular_velocity[j] = w2;
    sim.compute_forces(true, true);
    (sim.particles.force[index(sim, 1)], sim.particles.torque[index(sim, 1)])
}

fn exact_contact_stiffness(c: &CementedContact, mode: Mode) -> f64 {
    solve(c, mode, &SolverOptions::default()).unwrap().contact_stiffness
}

/// The four stiffnesses from prescribed motions, per unit relative displacement or rotation:
/// pulling grain 2 away (normal), sliding it (shear), counter-rotating the grains about the
/// axis (twist) and about an in-plane axis (bending).
fn measured_stiffnesses(kind: Kind, cement: Elastic, fidelity: Fidelity) -> ([f64; 4], CementedContact) {
    let steps = 20;
    let mut out = [0.0; 4];
    let mut contact = None;
    for (m, out_m) in out.iter_mut().enumerate() {
        let (mut sim, _, c) = bonded_pair(kind, cement, fidelity);
        contact = Some(c);
        let (f0, t0) = (sim.particles.force[index(&sim, 1)], sim.particles.torque[index(&sim, 1)]);
        let dt = sim.dt;
        // 1e-10 m and 1e-7 rad of relative motion per increment
        let (u, w) = (1e-10, 0.5e-7 / dt);
        let (mut f, mut t) = (f0, t0);
        for _ in 0..steps {
            (f, t) = match m {
                0 => drive(&mut sim, DVec3::new(u, 0.0, 0.0), DVec3::ZERO, DVec3::ZERO),
                1 => drive(&mut sim, DVec3::new(0.0, u, 0.0), DVec3::ZERO, DVec3::ZERO),
                2 => drive(&mut sim, DVec3::ZERO, DVec3::new(w, 0.0, 0.0), DVec3::new(-w, 0.0, 0.0)),
                _ => drive(&mut sim, DVec3::ZERO, DVec3::new(0.0, w, 0.0), DVec3::new(0.0, -w, 0.0)),
            };
        }
        let total_u = steps as f64 * u;
        let total_rotation = steps as f64 * 2.0 * w * dt;
        *out_m = match m {
            // grain 2 pulled along +x: grain 1 is pulled after it, the compressive force on
            // it (along −x) drops by k_n u
            0 => (f.x - f0.x) / total_u,
            // grain 2 slid along +y: grain 1 is dragged along +y by k_s u
            1 => (f.y - f0.y) / total_u,
            _ => (t - t0).length() / total_rotation,
        };
    }
    (out, contact.unwrap())
}

/// The preload's geometric stiffness: sliding one grain by u turns the normal by u/r, and the
/// preload P turns with it, pulling the other grain back by P u / r (as under a loaded Hertz
/// contact): the lateral stiffness of a preloaded pair is `k_s − P/r`.
fn geometric_stiffness(kind: Kind, mode: Mode) -> f64 {
    let (geometry, distance, _) = kind.geometry();
    match (geometry, mode) {
        (Geometry::Precompacted { .. }, Mode::Shear) => {
            let delta = 2.0 * R - distance;
            engine::contact::hertz::force(law().e_eff, 0.5 * R, delta) / distance
        }
        _ => 0.0,
    }
}

#[test]
fn bond_stiffnesses_are_the_contact_laws_at_exact_fidelity() {
    for kind in [Kind::Point, Kind::Precompacted, Kind::Separated] {
        for cement in [epoxy(), stiff_cement()] {
            let (k, c) = measured_stiffnesses(kind, cement, Fidelity::Exact);
            for (m, mode) in Mode::ALL.iter().enumerate() {
                let expected = exact_contact_stiffness(&c, *mode) - geometric_stiffness(kind, *mode);
                let err = (k[m] / expected - 1.0).abs();
                assert!(
                    err < 1e-9,
                    "{kind:?} {mode:?} Gc = {}: {} vs {expected} ({err:e})",
                    cement.shear_modulus,
                    k[m]
                );
            }
        }
    }
}

#[test]
fn bond_stiffnesses_at_table_fidelity_are_within_the_tables_stored_error() {
    let table = glass_epoxy_table();
    for kind in [Kind::Point, Kind::Precompacted, Kind::Separated] {
        let (k, c) = measured_stiffnesses(kind, epoxy(), Fidelity::Table);
        let stored = table.interpolation_error(c.geometry);
        for (m, mode) in Mode::ALL.iter().enumerate() {
            let expected = exact_contact_stiffness(&c, *mode) - geometric_stiffness(kind, *mode);
            let err = (k[m] / expected - 1.0).abs();
            // the stored error is the largest on the held-out set; an off-grid query may
            // exceed it slightly: allow twice
            assert!(
                err <= 2.0 * stored.max_stiffness_error[m].max(1e-6),
                "{kind:?} {mode:?}: {err:e} vs stored {:?}",
                stored
            );
        }
    }
}

/// The load a bond breaks at under one kind of load, and where, by hand from its tractions
/// per unit load at the candidate points and the strengths.
fn predicted(props: &BondProperties, precompacted: bool, mode: Mode) -> (f64, YieldLocation) {
    let points = contact_laws::yield_check::cement_points(props, precompacted);
    let m = Mode::ALL.iter().position(|x| *x == mode).unwrap();
    let (loc, t) =
        points
            .iter()
            .map(|(l, t)| (*l, t[m].abs()))
            .fold((YieldLocation::Bond, 0.0), |b, x| if x.1 > b.1 { x } else { b });
    let strength = match (mode, strengths()) {
        (Mode::Normal | Mode::Bending, YieldCriterion::StrengthTriple { tensile_strength, .. }) => tensile_strength,
        (_, YieldCriterion::StrengthTriple { shear_strength, .. }) => shear_strength,
        _ => unreachable!(),
    };
    (strength / t, loc)
}

#[test]
fn bonds_break_at_the_predicted_load_and_place() {
    let cases = [
        // soft cement yields at the centre (point contact) or next to the direct contact
        (Kind::Point, epoxy(), YieldLocation::Center),
        (Kind::Precompacted, epoxy(), YieldLocation::ContactEdge),
        // stiff cement yields at its periphery
        (Kind::Point, stiff_cement(), YieldLocation::CementEdge),
        (Kind::Precompacted, stiff_cement(), YieldLocation::CementEdge),
    ];
    for (kind, cement, paper) in cases {
        for mode in Mode::ALL {
            let (mut sim, props, _) = bonded_pair(kind, cement, Fidelity::Exact);
            let (load, place) = predicted(&props, matches!(kind, Kind::Precompacted), mode);
            if mode == Mode::Normal {
                assert_eq!(place, paper, "{kind:?} Gc = {}: the paper's prediction (3)", cement.shear_modulus);
            }
            let k = sim.bonds.stiffness_of(0).as_array();
            let dt = sim.dt;
            // increments of 0.1% of the breaking load
            let step = 1e-3 * load / k[Mode::ALL.iter().position(|x| *x == mode).unwrap()];
            let mut carried = 0.0;
            let mut broke = None;
            for n in 1..=2000 {
                let w = 0.5 * step / dt;
                match mode {
                    Mode::Normal => drive(&mut sim, DVec3::new(step, 0.0, 0.0), DVec3::ZERO, DVec3::ZERO),
                    Mode::Shear => drive(&mut sim, DVec3::new(0.0, step, 0.0), DVec3::ZERO, DVec3::ZERO),
                    Mode::Torsion => drive(&mut sim, DVec3::ZERO, DVec3::new(w, 0.0, 0.0), DVec3::new(-w, 0.0, 0.0)),
                    Mode::Bending => drive(&mut sim, DVec3::ZERO, DVec3::new(0.0, w, 0.0), DVec3::new(0.0, -w, 0.0)),
                };
                if let Some(e) = sim.bond_events().first() {
                    broke = Some((n, e.cause));
                    break;
                }
                carried = n as f64 * 1e-3 * load;
            }
            let (n, cause) = broke.unwrap_or_else(|| panic!("{kind:?} {mode:?}: never broke"));
            let at = n as f64 * 1e-3 * load;
            assert!(
                (at / load - 1.0).abs() < 0.01,
                "{kind:?} {mode:?}: broke at {at} vs predicted {load} (carried {carried})"
            );
            match cause {
                BreakCause::Yield { location, .. } => assert_eq!(location, place, "{kind:?} {mode:?}"),
                other => panic!("{other:?}"),
            }
        }
    }
}

/// A loaded bond turned rigidly by 90° about any axis keeps its loads' magnitudes and its
/// stress ratio.
#[test]
fn a_rigid_rotation_of_a_loaded_bond_changes_no_magnitude() {
    for axis in [DVec3::X, DVec3::Z, DVec3::new(1.0, 2.0, -0.5).normalize()] {
        let (mut sim, _, _) = bonded_pair(Kind::Precompacted, epoxy(), Fidelity::Exact);
        // load it in every mode
        for _ in 0..50 {
            drive(
                &mut sim,
                DVec3::new(1e-10, 1.5e-10, -0.5e-10),
                DVec3::new(15.0, 10.0, -5.0),
                DVec3::new(-5.0, 2.5, 0.0),
            );
        }
        // the normal increment k_n (r_0 − r) at the current centre distance
        let normal = |s: &Simulation| {
            let p = &s.particles.position;
            s.bonds.normal_increment(0, s.cell.minimum_image(p[0] - p[1]).length())
        };
        let loads = |s: &Simulation| {
            let st = &s.bonds.state.get(0);
            [
                s.bonds.preload_of(0) + normal(s),
                st.shear_force.length(),
                st.twisting_moment.abs(),
                st.bending_moment.length(),
            ]
        };
        let ratio = |s: &Simulation| {
            let st = &s.bonds.state.get(0);
            let l = BondLoads {
                normal_force: normal(s),
                shear_force: st.shear_force.length(),
                twisting_moment: st.twisting_moment.abs(),
                bending_moment: st.bending_moment.length(),
            };
            match check_cement_at(&s.bonds.points[0], s.bonds.geometry[0].cement_radius, &l, &strengths()) {
                BondOutcome::Intact { max_ratio } => max_ratio,
                BondOutcome::Yielded { .. } => panic!("loaded past yield: {l:?}"),
            }
        };
        let (before, ratio_before) = (loads(&sim), ratio(&sim));
        assert!(before.iter().all(|x| *x > 0.0) && ratio_before > 0.05, "{before:?} {ratio_before}");
        // rigid rotation about the midpoint, 90° in 2000 steps
        let (i, j) = (index(&sim, 1), index(&sim, 2));
        let (x1, x2) = (sim.particles.position[i], sim.particles.position[j]);
        let mid = 0.5 * (x1 + x2);
        let steps = 2000;
        let omega = axis * (std::f64::consts::FRAC_PI_2 / (steps as f64 * sim.dt));
        for s in 1..=steps {
            let q = DQuat::from_axis_angle(axis, std::f64::consts::FRAC_PI_2 * s as f64 / steps as f64);
            let p = &mut sim.particles;
            p.position[i] = mid + q * (x1 - mid);
            p.position[j] = mid + q * (x2 - mid);
            p.velocity[i] = omega.cross(p.position[i] - mid);
            p.velocity[j] = omega.cross(p.position[j] - mid);
            p.angular_velocity[i] = omega;
            p.angular_velocity[j] = omega;
            sim.compute_forces(true, true);
        }
        let after = loads(&sim);
        for m in 0..4 {
            assert!((after[m] / before[m] - 1.0).abs() < 1e-12, "axis {axis}: mode {m}: {} vs {}", after[m], before[m]);
        }
        assert!((ratio(&sim) / ratio_before - 1.0).abs() < 1e-12);
        assert!(sim.bond_events().is_empty());
    }
}

/// After its cement fails the pair is an ordinary frictional contact: the same force as an
/// uncemented pair at the same overlap.
#[test]
fn a_broken_bond_is_a_hertz_mindlin_contact() {
    let (mut sim, _, _) = bonded_pair(Kind::Precompacted, epoxy(), Fidelity::Exact);
    // pull until it breaks in tension (the grains still overlap)
    for _ in 0..100_000 {
        drive(&mut sim, DVec3::new(1e-11, 0.0, 0.0), DVec3::ZERO, DVec3::ZERO);
        if !sim.bond_events().is_empty() {
            break;
        }
    }
    assert_eq!(sim.bonds.intact(), 0, "the bond should have broken");
    drive(&mut sim, DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
    let f = sim.particles.force[index(&sim, 1)];
    // the uncemented pair in the same positions
    let p = &sim.particles;
    let pack = Pack { cell: sim.cell, ids: p.id.clone(), positions: p.position.clone(), radii: p.radius.clone() };
    let plain = Simulation::new(&pack, RHO, law(), sim.dt, 0.3 * R);
    let g = plain.particles.force[index(&plain, 1)];
    let overlap = 2.0 * R - (p.position[0] - p.position[1]).length();
    assert!(overlap > 0.0);
    assert!((f - g).length() <= 1e-12 * g.length(), "{f} vs {g}");
    let hertz = engine::contact::hertz::force(law().e_eff, 0.5 * R, overlap);
    assert!((f.length() / hertz - 1.0).abs() < 1e-9);
}

/// Without damping a bonded pair oscillating in every mode keeps kinetic + bond (+ preload
/// and Hertz) energy constant to the integrator's error, which shrinks as dt²: halving dt
/// divides the drift by about four. (Alone, the pair's preload is unbalanced: the grains
/// spring apart to where the cement carries it in tension, so the cement here does not yield.)
#[test]
fn a_bonded_pair_conserves_energy_without_damping() {
    let unbreakable =
        YieldCriterion::StrengthTriple { tensile_strength: 1e15, compressive_strength: 1e15, shear_strength: 1e15 };
    let drift = |dt: f64| {
        let (mut sim, _, _) = bonded_pair_with(Kind::Precompacted, epoxy(), Fidelity::Exact, unbreakable);
        sim.dt = dt;
        let (i, j) = (index(&sim, 1), index(&sim, 2));
        sim.particles.velocity[i] = DVec3::new(0.02, 0.01, -0.005);
        sim.particles.velocity[j] = -sim.particles.velocity[i];
        sim.particles.angular_velocity[i] = DVec3::new(50.0, -30.0, 20.0);
        sim.compute_forces(false, true);
        let energy = |s: &Simulation| {
            let m = s.measures();
            m.kinetic_energy + m.elastic_energy
        };
        let e0 = energy(&sim);
        // the energy that oscillates: the kinetic energy and the preload's work to the new
        // equilibrium r0 + P/k_n
        let k = sim.bonds.stiffness_of(0).normal;
        let kinetic0 = sim.measures().kinetic_energy + 0.5 * sim.bonds.preload_of(0).powi(2) / k;
        let mut worst: f64 = 0.0;
        let steps = (2e-5 / dt) as usize;
        for _ in 0..steps {
            sim.step_recorded();
            worst = worst.max((energy(&sim) - e0).abs());
        }
        assert!(sim.bond_events().is_empty(), "{:?} state {:?}", sim.bond_events(), sim.bonds.state);
        worst / kinetic0
    };
    let (coarse, fine) = (drift(4e-9), drift(2e-9));
    println!("energy error: {coarse:e} at dt = 4 ns, {fine:e} at 2 ns");
    assert!(coarse < 1e-2, "energy drift {coarse:e} of the kinetic energy");
    assert!(fine < coarse / 3.0, "drift does not converge: {coarse:e} → {fine:e}");
}

/// A bond across a gap, pulled and sheared: its grains' stresses (`grain_stresses`) add up to
/// `f ⊗ d` of the pair (`d` from grain 2 to grain 1, `f` the force on grain 1), split at the
/// contact point in the middle of the gap (equal grains), and pulling is tension (negative
/// trace in the compression-positive convention).
#[test]
fn grain_stresses_of_a_bonded_pair_split_its_branch_vector() {
    let (mut sim, _, _) = bonded_pair(Kind::Separated, epoxy(), Fidelity::Exact);
    let mut force = DVec3::ZERO;
    for _ in 0..20 {
        force = drive(&mut sim, DVec3::new(2e-11, 1e-11, 0.0), DVec3::ZERO, DVec3::ZERO).0;
    }
    let (i, j) = (index(&sim, 1), index(&sim, 2));
    let d = sim.particles.position[i] - sim.particles.position[j];
    let s = sim.grain_stresses();
    let volume = 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    let pair = DMat3::from_cols(force * d.x, force * d.y, force * d.z);
    let sum = (s[i] + s[j]) * volume;
    let norm = |m: DMat3| (m.x_axis.length_squared() + m.y_axis.length_squared() + m.z_axis.length_squared()).sqrt();
    assert!(norm(sum - pair) < 1e-9 * norm(pair), "{sum:?} vs {pair:?}");
    assert!(norm(s[i] - s[j]) < 1e-9 * norm(s[i]), "equal grains share the branch equally");
    let trace = s[i].x_axis.x + s[i].y_axis.y + s[i].z_axis.z;
    assert!(trace < 0.0 && force.y.abs() > 0.0, "tension: trace {trace}, force {force}");
}

/// `after_failure = "confined"`: a bond whose cement yielded stays as cracked cement. It is
/// recorded once as broken; in compression it keeps the bond's normal stiffness (the contact
/// law's, not Hertz's); pulled apart it carries no tension and stops being a contact, and it
/// closes again at the distance where it opened; sheared it slides at μ F_n; it carries no
/// twisting or bending moment.
#[test]
fn cracked_confined_cement_carries_compression_and_friction_only() {
    let mu = 0.4;
    let (mut sim, props, _) = bonded_pair(Kind::Precompacted, epoxy(), Fidelity::Exact);
    sim.bonds.cements[0].after_failure = AfterFailure::Confined { friction: mu };
    let cause = BreakCause::Yield {
        location: YieldLocation::ContactEdge,
        failure: contact_laws::yield_check::FailureMode::Compression,
        stress_ratio: 1.0,
    };
    sim.bonds.break_bond(0, &mut sim.neighbors, 0, 0.0, cause);
    sim.bonds.break_bond(0, &mut sim.neighbors, 0, 0.0, cause); // a second yield is no new failure
    assert_eq!((sim.bonds.intact(), sim.bonds.cracked_count(), sim.bond_events().len()), (0, 1, 1));
    // grain 1 sits at −x of grain 2 and every motion is along x, so the normal stays −x
    let normal = |f: DVec3| -f.x;
    // compression: the bond's normal stiffness (2 increments to skip the first step's preload)
    let du = 1e-11;
    let f0 = normal(drive(&mut sim, DVec3::ZERO, DVec3::ZERO, DVec3::ZERO).0);
    let f1 = normal(drive(&mut sim, DVec3::new(-du, 0.0, 0.0), DVec3::ZERO, DVec3::ZERO).0);
    let k_n = props.normal.contact_stiffness;
    assert!(((f1 - f0) / du / k_n - 1.0).abs() < 1e-6, "slope {} vs k_n {k_n}", (f1 - f0) / du);
    // pull apart past zero force: no tension, no contact
    let opening = (f1 / k_n) * 1.5;
    let (f, t) = drive(&mut sim, DVec3::new(opening, 0.0, 0.0), DVec3::new(30.0, -10.0, 5.0), DVec3::ZERO);
    assert_eq!((f, t), (DVec3::ZERO, DVec3::ZERO), "an open crack carries nothing");
    assert_eq!(sim.measures().contacts, 0);
    // close it again by the same amount: the force it had before opening
    let f2 = normal(drive(&mut sim, DVec3::new(-opening, 0.0, 0.0), DVec3::ZERO, DVec3::ZERO).0);
    assert!((f2 / f1 - 1.0).abs() < 1e-6, "{f2} vs {f1}");
    // shear far past the cap: the tangential force is μ F_n
    let mut f = DVec3::ZERO;
    for _ in 0..200 {
        f = drive(&mut sim, DVec3::new(0.0, 2e-9, 0.0), DVec3::ZERO, DVec3::ZERO).0;
    }
    let n = (sim.particles.position[index(&sim, 1)] - sim.particles.position[index(&sim, 2)]).normalize();
    let f_n = f.dot(n);
    let f_t = (f - f_n * n).length();
    assert!(f_n > 0.0 && (f_t / (mu * f_n) - 1.0).abs() < 1e-9, "F_t {f_t} vs μF_n {}", mu * f_n);
    // spinning one grain about the normal puts no twisting moment on the pair (the torque is
    // the shear force's arm alone, normal to n), and it stores none
    let (_, torque) = drive(&mut sim, DVec3::ZERO, DVec3::new(100.0, 0.0, 0.0), DVec3::ZERO);
    assert!(torque.dot(n).abs() < 1e-12 * f_n * R, "twisting moment {}", torque.dot(n));
    let s = &sim.bonds.state.get(0);
    assert_eq!((s.twisting_moment, s.bending_moment), (0.0, glam::DVec2::ZERO));
    assert_eq!(sim.bond_events().len(), 1, "cracked cement does not yield again");
}

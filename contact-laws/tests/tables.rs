//! Stiffness tables: accuracy against exact solves at random off-grid points, peak locations,
//! files (round trip, corruption, staleness, atomic writes).

mod common;
use common::*;
use contact_laws::properties::{exact_bond, BondProperties};
use contact_laws::table::*;
use contact_laws::*;
use std::sync::OnceLock;

fn glass_epoxy() -> &'static ContactTable {
    static T: OnceLock<ContactTable> = OnceLock::new();
    T.get_or_init(|| {
        ContactTable::build(TableKey::new(Elastic::glass(), Elastic::epoxy(), 1).unwrap(), &|_, _| {}).unwrap()
    })
}

/// xorshift64*: reproducible test points without a dependency
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545F4914F6CDD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn log_uniform(&mut self, lo: f64, hi: f64) -> f64 {
        (lo.ln() + (hi.ln() - lo.ln()) * self.next()).exp()
    }
}

/// The exact solution's two largest tractions of different kinds (centre, contact edge, cement
/// edge, interior) are within `margin` of each other: a near-tie, where the discrete peak
/// location is not a stable property. Returns the relative gap.
fn tie_gap(p: &ModeSolution, a_over_b: f64) -> f64 {
    let edges = [0.0, a_over_b, 1.0];
    let mut by_kind = [0.0f64; 4];
    for (x, v) in p.profile.r.iter().zip(&p.profile.stress) {
        let k = edges.iter().position(|e| (x - e).abs() < 1e-12).unwrap_or(3);
        by_kind[k] = by_kind[k].max(v.abs());
    }
    by_kind.sort_by(|a, b| b.total_cmp(a));
    (by_kind[0] - by_kind[1]) / by_kind[0]
}

#[test]
fn table_stiffness_within_half_percent_of_exact_at_random_off_grid_points() {
    let table = glass_epoxy();
    let mut rng = Rng(0x9E3779B97F4A7C15);
    let grain_radius = 1.2e-4;
    let mut worst: f64 = 0.0;
    let mut location_mismatch = 0;
    let mut total = 0;
    for i in 0..45 {
        let b_over_r = rng.log_uniform(1.2e-3, 0.85);
        let geometry = match i % 3 {
            0 => Geometry::PointContact,
            1 => Geometry::Precompacted { contact_radius: (0.02 + 0.97 * rng.next()) * b_over_r * grain_radius },
            _ => Geometry::Separated { half_gap: rng.log_uniform(2e-6, 0.08) * grain_radius },
        };
        let b = b_over_r * grain_radius;
        let t = table.lookup(grain_radius, b, geometry).unwrap();
        let c = contact(Elastic::glass(), Elastic::epoxy(), grain_radius, b, geometry);
        let e = exact_bond(&c, &SolverOptions::default()).unwrap();
        for mode in Mode::ALL {
            let err = rel(t.mode(mode).stiffness, e.mode(mode).stiffness);
            worst = worst.max(err);
            assert!(
                err < 5e-3,
                "{mode:?} {geometry:?} b/R={b_over_r}: table {} exact {}",
                t.mode(mode).stiffness,
                e.mode(mode).stiffness
            );
            total += 1;
            if t.mode(mode).max_at != e.mode(mode).max_at {
                let s = solve(&c, mode, &SolverOptions::default()).unwrap();
                let gap = tie_gap(&s, geometry.contact_radius() / b);
                assert!(
                    gap < 0.02,
                    "{mode:?} {geometry:?} b/R={b_over_r}: table peak {:?} exact {:?} (gap {gap})",
                    t.mode(mode),
                    e.mode(mode)
                );
                location_mismatch += 1;
            }
        }
    }
    println!("worst table error {worst:.2e}; peak-location near-tie mismatches {location_mismatch}/{total}");
}

#[test]
fn table_records_its_held_out_interpolation_error_below_half_percent() {
    let t = glass_epoxy();
    for g in
        [Geometry::PointContact, Geometry::Precompacted { contact_radius: 0.1 }, Geometry::Separated { half_gap: 1e-3 }]
    {
        let e = t.interpolation_error(g);
        assert!(e.held_out_points >= 10);
        assert!(e.max_stiffness_error.iter().all(|x| *x < 5e-3), "{g:?}: {e:?}");
    }
    // glass/epoxy default tables build in ≤ 10 s on 2 cores (CI machines are noisy: 3× margin)
    assert!(t.payload.build_seconds < 30.0, "{}", t.payload.build_seconds);
}

#[test]
fn table_lookup_scales_with_grain_size() {
    let t = glass_epoxy();
    let g = |r: f64| Geometry::Precompacted { contact_radius: 0.05 * r };
    let small = t.lookup(1e-4, 0.4e-4, g(1e-4)).unwrap();
    let big = t.lookup(2.0, 0.8, g(2.0)).unwrap();
    assert!(rel(big.normal.stiffness, small.normal.stiffness * 2e4) < 1e-12);
    assert!(rel(big.torsion.stiffness, small.torsion.stiffness * 8e12) < 1e-12);
    assert!(rel(big.normal.tractions.cement_edge, small.normal.tractions.cement_edge / 4e8) < 1e-12);
}

#[test]
fn out_of_range_queries_are_errors_not_clamps() {
    let t = glass_epoxy();
    assert!(matches!(t.lookup(1.0, 0.95, Geometry::PointContact), Err(TableError::OutOfRange(_))));
    assert!(matches!(
        t.lookup(1.0, 0.5, Geometry::Precompacted { contact_radius: 0.001 }),
        Err(TableError::OutOfRange(_))
    ));
    assert!(t.lookup(1.0, 0.5, Geometry::Precompacted { contact_radius: 0.6 }).is_err());
}

#[test]
fn table_files_round_trip_and_reject_corruption_and_staleness() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("glass_epoxy.json");
    let t = glass_epoxy();
    t.save(&path).unwrap();
    // atomic write leaves exactly the file, no temporaries
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    let back = ContactTable::load(&path).unwrap();
    assert_eq!(&back, t);
    // corrupt one stored number: checksum mismatch
    let text = std::fs::read_to_string(&path).unwrap();
    let i = text.find("\"log_stiffness_ratio\":").unwrap() + 23;
    let mut bytes = text.into_bytes();
    bytes[i] = if bytes[i] == b'1' { b'2' } else { b'1' };
    std::fs::write(&path, &bytes).unwrap();
    assert!(matches!(ContactTable::load(&path), Err(TableError::Corrupt { .. })));
    // truncated file
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    assert!(matches!(ContactTable::load(&path), Err(TableError::Corrupt { .. })));
    // a stale table (other materials) is rebuilt with a warning; a corrupt one too
    t.save(&path).unwrap();
    let other = TableKey::new(Elastic::glass(), Elastic::new(5e9, 0.3), 1).unwrap();
    let warned = std::sync::Mutex::new(Vec::<String>::new());
    let rebuilt =
        ContactTable::load_or_build(&path, other.clone(), &|w| warned.lock().unwrap().push(w.into()), &|_, _| {})
            .unwrap();
    assert_eq!(rebuilt.payload.key, other);
    assert_eq!(warned.lock().unwrap().len(), 1);
    assert_eq!(ContactTable::load(&path).unwrap().payload.key, other);
    // saving into a missing directory fails and writes nothing
    let missing = dir.path().join("no/such/dir/t.json");
    assert!(t.save(&missing).is_err());
    assert!(!missing.exists());
}

fn glass_stiff_cement() -> &'static ContactTable {
    static T: OnceLock<ContactTable> = OnceLock::new();
    T.get_or_init(|| {
        let stiff = Elastic::from_bulk_shear(170e9, 50e9);
        ContactTable::build(TableKey::new(Elastic::glass(), stiff, 1).unwrap(), &|_, _| {}).unwrap()
    })
}

/// Peak locations and values from the table against exact solves at random off-grid bonds of
/// every kind (point contacts, precompacted with a/b 0.011–0.996, separated with h0/R
/// 1.2e-6–0.09, b/R 1.2e-3–0.85), for soft (epoxy) and stiff (K 170, G 50 GPa) cement: the
/// location agrees in ≥ 99% of each mode's bonds, the peak traction is within 1%, an interior
/// peak's position within 5e-3 of r/b; the table's own held-out record says the same.
#[test]
fn table_peak_locations_agree_with_exact_for_every_geometry_and_cement() {
    let r = 1e-4;
    for (table, cement) in
        [(glass_epoxy(), Elastic::epoxy()), (glass_stiff_cement(), Elastic::from_bulk_shear(170e9, 50e9))]
    {
        for g in [
            Geometry::PointContact,
            Geometry::Precompacted { contact_radius: 0.1 },
            Geometry::Separated { half_gap: 1e-3 },
        ] {
            let e = table.interpolation_error(g);
            assert!(e.peak_location_mismatch <= 0.01, "{g:?}: {e:?}");
        }
        let mut rng = Rng(0xABCDEF);
        let mut misses = [0usize; 4];
        let mut worst_position: f64 = 0.0;
        let n = 60;
        for i in 0..n {
            let b = rng.log_uniform(1.2e-3, 0.85);
            let geometry = match i % 3 {
                0 => Geometry::PointContact,
                1 => Geometry::Precompacted { contact_radius: (0.011 + 0.985 * rng.next()) * b * r },
                _ => Geometry::Separated { half_gap: rng.log_uniform(1.2e-6, 0.09) * r },
            };
            let t = table.lookup(r, b * r, geometry).unwrap();
            let e =
                exact_bond(&contact(Elastic::glass(), cement, r, b * r, geometry), &SolverOptions::default()).unwrap();
            for (m, mode) in Mode::ALL.iter().enumerate() {
                let (tm, em) = (t.mode(*mode), e.mode(*mode));
                misses[m] += (tm.max_at != em.max_at) as usize;
                if tm.max_at == PeakLocation::Interior && em.max_at == PeakLocation::Interior {
                    // the refined position of an interior peak: within a tenth of the
                    // annulus' coarsest sample spacing (π/(2·33) ≈ 0.048 of the segment)
                    let off = (tm.r_max - em.r_max).abs();
                    worst_position = worst_position.max(off);
                    assert!(
                        off < 5e-3,
                        "{mode:?} {geometry:?} b/R={b}: peak at r/b {} vs exact {}",
                        tm.r_max,
                        em.r_max
                    );
                }
                assert!(
                    rel(tm.peak_to_mean, em.peak_to_mean) < 1e-2,
                    "{mode:?} {geometry:?} b/R={b}: table {tm:?} exact {em:?}"
                );
            }
        }
        // ≥ 99% of 60 bonds: no miss at all per mode
        assert_eq!(misses, [0; 4], "{cement:?}: mismatches per mode");
        println!("{cement:?}: worst interior-peak position error {worst_position:.2e} (r/b)");
    }
}

/// Random off-grid precompacted bonds as a 10%-epoxy pack has them (a/R 0.02–0.15, b/R up
/// to 0.6), with their table and exact properties.
fn epoxy_bonds(n: usize, seed: u64) -> Vec<(f64, f64, BondProperties, BondProperties)> {
    let table = glass_epoxy();
    let r = 1e-4;
    let mut rng = Rng(seed);
    let mut out = Vec::new();
    while out.len() < n {
        let a = 0.02 + 0.13 * rng.next();
        let b = (a / 0.98) + (0.6 - a / 0.98) * rng.next();
        let geometry = Geometry::Precompacted { contact_radius: a * r };
        let t = table.lookup(r, b * r, geometry).unwrap();
        let e = exact_bond(&contact(Elastic::glass(), Elastic::epoxy(), r, b * r, geometry), &SolverOptions::default())
            .unwrap();
        out.push((a, b, t, e));
    }
    out
}

/// Peak locations from the table agree with exact solves at random off-grid precompacted
/// bonds (a/R 0.02–0.15, b/R up to 0.6, as a user's 10%-epoxy pack has them) in ≥ 99% of
/// each mode's bonds (e.g. normal, a/b = 0.6, b/R = 0.2: the cement edge, as exact says; the
/// table used to report `interior` there, its interpolated interior candidate overshooting
/// the edges), and the peak traction to 1% (the tolerance the bond's yield load has).
#[test]
fn table_yield_locations_agree_with_exact_off_grid() {
    let table = glass_epoxy();
    let r = 1e-4;
    let t = table.lookup(r, 0.2 * r, Geometry::Precompacted { contact_radius: 0.12 * r }).unwrap();
    assert_eq!(t.normal.max_at, PeakLocation::CementEdge, "{:?}", t.normal);
    let (mut agree, mut total) = (0, 0);
    let mut disagreements = Vec::new();
    for (a, b, t, e) in epoxy_bonds(120, 0xC0FFEE) {
        for mode in Mode::ALL {
            total += 1;
            let (tp, ep) = (t.mode(mode).peak_to_mean, e.mode(mode).peak_to_mean);
            assert!(rel(tp, ep) < 1e-2, "{mode:?} a/R={a:.3} b/R={b:.3}: peak {tp} vs exact {ep}");
            if t.mode(mode).max_at == e.mode(mode).max_at {
                agree += 1;
            } else {
                disagreements.push(format!(
                    "{mode:?} a/R={a:.3} b/R={b:.3}: table {:?} exact {:?}",
                    t.mode(mode).max_at,
                    e.mode(mode).max_at
                ));
            }
        }
    }
    let rate = agree as f64 / total as f64;
    for m in ["Normal", "Shear", "Torsion", "Bending"] {
        println!("{m}: {} mismatches", disagreements.iter().filter(|d| d.starts_with(m)).count());
    }
    println!("peak locations: table agrees with exact in {agree}/{total} = {rate:.4}; {disagreements:#?}");
    // every mode, torsion and bending included: their genuine interior maxima, which appear and
    // move between grid nodes, come from the interpolated traction profile (94% / 78% when the
    // table interpolated the interior peak's value and position instead)
    for m in ["Normal", "Shear", "Torsion", "Bending"] {
        let miss = disagreements.iter().filter(|d| d.starts_with(m)).count() as f64;
        assert!(1.0 - miss / (total / 4) as f64 >= 0.99, "{m}: {disagreements:#?}");
    }
    assert!(total >= 400, "{total}");
}

/// Where a bond yields — the candidate point of the largest stress ratio under a load — is
/// the same from the table as from exact solves in ≥ 99% of (bond, load) cases under
/// tension, shear, compression with shear, pure twist, pure bending and a combination, on
/// random off-grid 10%-epoxy bonds.
#[test]
fn bond_yield_locations_from_the_table_agree_with_exact() {
    use contact_laws::yield_check::*;
    let criterion =
        YieldCriterion::StrengthTriple { tensile_strength: 30e6, compressive_strength: 100e6, shear_strength: 25e6 };
    let loads = [
        (true, BondLoads { normal_force: -1e3, ..Default::default() }),
        (true, BondLoads { shear_force: 1e3, ..Default::default() }),
        (true, BondLoads { normal_force: 1e3, shear_force: 500.0, ..Default::default() }),
        (false, BondLoads { twisting_moment: 0.1, ..Default::default() }),
        (false, BondLoads { bending_moment: 0.1, ..Default::default() }),
        (false, BondLoads { normal_force: 1e3, shear_force: 500.0, twisting_moment: 0.0, bending_moment: 0.05 }),
    ];
    let (mut agree, mut total) = (0, 0);
    let (mut agree_rot, mut total_rot) = (0, 0);
    let mut misses = Vec::new();
    for (a, b, t, e) in epoxy_bonds(120, 0xBEEF) {
        for (translational, l) in &loads {
            let r = 1e-4;
            let at = |p: &BondProperties| match check_cement(p, true, b * r, l, &criterion) {
                BondOutcome::Yielded { location, .. } => location,
                other => panic!("{other:?}"),
            };
            let (lt, le) = (at(&t), at(&e));
            if !translational {
                total_rot += 1;
                agree_rot += (lt == le) as usize;
                continue;
            }
            total += 1;
            if lt == le {
                agree += 1;
            } else {
                misses.push(format!("a/R={a:.3} b/R={b:.3} {l:?}: table {lt:?} exact {le:?}"));
            }
        }
    }
    let rate = agree as f64 / total as f64;
    let rate_rot = agree_rot as f64 / total_rot as f64;
    println!("yield locations: tension/shear/compression+shear {agree}/{total} = {rate:.4}; with twist or bending {agree_rot}/{total_rot} = {rate_rot:.4}");
    assert!(rate >= 0.99, "{agree}/{total}: {misses:#?}");
    assert!(rate_rot >= 0.99, "{agree_rot}/{total_rot}");
}

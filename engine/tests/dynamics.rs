//! Two-sphere collisions (restitution, energy conservation), thread-count determinism, and
//! the periodic cell's smallest width.

use engine::contact::HertzMindlin;
use engine::{Pack, PeriodicCell, Simulation};
use glam::DVec3;

mod common;

const E: f64 = 66892666287.663445;
const NU: f64 = 0.27657760090960776;
const RHO: f64 = 2500.0;

/// Two equal spheres approaching head-on in a large periodic box.
fn pair(restitution: f64, speed: f64) -> Simulation {
    let r = 1e-4;
    let pack = Pack {
        cell: PeriodicCell::new(DVec3::ZERO, DVec3::splat(1e-2)),
        ids: vec![1, 2],
        positions: vec![DVec3::new(5e-3 - 1.05 * r, 5e-3, 5e-3), DVec3::new(5e-3 + 1.05 * r, 5e-3, 5e-3)],
        radii: vec![r, r],
    };
    let law = HertzMindlin::new(E, NU, restitution, 0.5);
    let dt = 0.05 * Simulation::rayleigh_time(r, RHO, E / (2.0 * (1.0 + NU)), NU);
    let mut sim = Simulation::new(&pack, RHO, law, dt, 0.2 * r);
    // ids are reordered spatially; set velocities by position
    for i in 0..2 {
        let sign = if sim.particles.position[i].x < 5e-3 { 1.0 } else { -1.0 };
        sim.particles.velocity[i] = DVec3::new(sign * speed, 0.0, 0.0);
    }
    sim
}

fn relative_normal_speed(sim: &Simulation) -> f64 {
    let p = &sim.particles;
    let n = (p.position[1] - p.position[0]).normalize();
    (p.velocity[1] - p.velocity[0]).dot(n)
}

#[test]
fn collision_restitution_is_as_configured() {
    for e in [0.3, 0.5, 0.9] {
        let mut sim = pair(e, 0.5);
        let before = relative_normal_speed(&sim);
        while sim.measures().contacts == 0 {
            sim.step_recorded();
        }
        while sim.measures().contacts > 0 {
            sim.step_recorded();
        }
        let after = relative_normal_speed(&sim);
        let measured = -after / before;
        // LIGGGHTS' β(e) damping gives e exactly for the linear spring; for Hertz it is the
        // standard Tsuji-type approximation (within a few % of e across speeds)
        assert!((measured - e).abs() < 0.03 * e.max(0.3), "e = {e}: measured {measured}");
    }
}

/// With damping off (e = 1): out of contact the energy is constant to rounding over 1e5
/// steps (no drift), and the energy error a collision leaves behind is the integrator's — it
/// converges as the step shrinks (measured: 2.3e-6, −1.8e-6, −4.4e-7, −5.4e-8, −1.3e-9 for
/// dt = 0.05 T_R / 1, 2, 4, 8, 16).
#[test]
fn energy_is_conserved_without_damping_over_1e5_steps() {
    let collide = |refine: f64, steps: usize| {
        let mut sim = pair(1.0, 0.5);
        sim.dt /= refine;
        let e0 = sim.measures().kinetic_energy;
        let mut out_of_contact = Vec::new();
        let mut touched = false;
        let touching = |s: &Simulation| {
            let p = &s.particles;
            (p.position[1] - p.position[0]).length() < p.radius[0] + p.radius[1]
        };
        for n in 0..steps {
            sim.step_recorded();
            let now = touching(&sim);
            touched |= now;
            // energy right after separation, then every 1000 steps
            if touched && !now && (out_of_contact.is_empty() || n % 1000 == 0) {
                out_of_contact.push(sim.measures().kinetic_energy);
                if refine > 1.0 {
                    break;
                }
            }
        }
        (e0, out_of_contact)
    };
    let (e0, after) = collide(1.0, 100_000);
    let first = after[0];
    for e in &after {
        assert!((e / first - 1.0).abs() < 1e-14, "energy drifts out of contact: {}", e / first - 1.0);
    }
    let err1 = (first / e0 - 1.0).abs();
    assert!(err1 < 1e-5, "collision energy error {err1}");
    // convergence under refinement: at least second order between dt/4 and dt/8
    let err = |refine: f64| {
        let (e0, after) = collide(refine, (60_000.0 * refine) as usize);
        (after[0] / e0 - 1.0).abs()
    };
    let (e4, e8) = (err(4.0), err(8.0));
    assert!(e8 < e4 / 4.0, "collision energy error does not converge: dt/4 {e4:e}, dt/8 {e8:e}");
}

#[test]
fn results_are_bit_identical_for_one_and_two_threads() {
    // enough grains for a parallel schedule (several blocks per phase), compressed fast so
    // that contacts form and the lists are rebuilt; rolling resistance and recorded steps on
    let pack = Pack::random_loose(6000, 1e-4, 1.5e-4, 0.4, 3).unwrap();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let law = HertzMindlin::new(E, NU, 0.5, 0.5);
            let mut sim = Simulation::new(&pack, RHO, law, 1.5e-8, 2.5e-5);
            sim.options.local_damping = 0.3;
            sim.options.rolling_friction = 0.05;
            sim.strain_rate = engine::VelocityGradient::diagonal(DVec3::splat(-200.0));
            let mut sampled = Vec::new();
            for k in 1..=3000 {
                if k % 250 == 0 {
                    sim.step_recorded();
                    sampled.push(sim.pressure().to_bits());
                } else {
                    sim.step();
                }
            }
            let phases = sim.schedule.phases.iter().map(|p| p.len()).collect::<Vec<_>>();
            (sim.particles.position.clone(), sim.particles.velocity.clone(), sampled, sim.neighbors.builds, phases)
        })
    };
    let a = run(1);
    let b = run(2);
    assert!(a.4.len() >= 2 && a.4.iter().all(|&blocks| blocks >= 2), "not a parallel schedule: {:?}", a.4);
    assert!(a.3 > 1, "the test should cross neighbour rebuilds");
    assert!(f64::from_bits(*a.2.last().unwrap()) > 0.0, "the test should form contacts");
    assert_eq!(a.0, b.0);
    assert_eq!(a.1, b.1);
    assert_eq!(a.2, b.2);
}

/// One sphere of radius `r` at `position` in a 4 mm periodic cell, dt = 0.1 T_R.
fn lone_sphere(law: HertzMindlin, position: DVec3, r: f64) -> Simulation {
    let pack = Pack {
        cell: PeriodicCell::new(DVec3::ZERO, DVec3::splat(4e-3)),
        ids: vec![1],
        positions: vec![position],
        radii: vec![r],
    };
    let dt = 0.1 * Simulation::rayleigh_time(r, RHO, E / (2.0 * (1.0 + NU)), NU);
    Simulation::new(&pack, RHO, law, dt, 0.2 * r)
}

/// A sphere resting on the floor of a parry3d box container under gravity stays at rest at
/// the Hertz equilibrium overlap δ = (m g / ((4/3) E* √R))^{2/3}.
#[test]
fn sphere_resting_in_a_parry3d_box_stays_at_rest() {
    use engine::walls::Wall;
    let r = 1e-4;
    let law = HertzMindlin::new(E, NU, 0.5, 0.5);
    let mass = 4.0 / 3.0 * std::f64::consts::PI * r * r * r * RHO;
    let g = 9.81;
    let delta = (mass * g / (4.0 / 3.0 * law.e_eff * r.sqrt())).powf(2.0 / 3.0);
    let lo = DVec3::splat(1e-3);
    let hi = DVec3::splat(2e-3);
    let start = DVec3::new(1.5e-3, 1.5e-3, lo.z + r - delta);
    let mut sim = lone_sphere(law, start, r);
    sim.options.gravity = DVec3::new(0.0, 0.0, -g);
    sim.set_walls(Wall::box_container(lo, hi));
    // the floor carries the weight exactly at the start
    assert!((sim.particles.force[0].z).abs() < 1e-7 * mass * g, "{}", sim.particles.force[0].z);
    for _ in 0..20_000 {
        sim.step_recorded();
    }
    let moved = (sim.particles.position[0] - start).length();
    assert!(moved < 1e-6 * delta, "moved {moved} m (δ = {delta} m)");
    assert!(sim.particles.velocity[0].length() < 1e-9);
}

/// A sphere on a triangle-mesh floor (two triangles) under gravity: the mesh carries the
/// weight at the Hertz equilibrium overlap from the first step, and the sphere stays there.
#[test]
fn sphere_resting_on_a_triangle_mesh_floor_stays_at_rest_at_the_hertz_overlap() {
    use engine::walls::Wall;
    let r = 1e-4;
    let law = HertzMindlin::new(E, NU, 0.5, 0.5);
    let mass = 4.0 / 3.0 * std::f64::consts::PI * r * r * r * RHO;
    let g = 9.81;
    let delta = (mass * g / (4.0 / 3.0 * law.e_eff * r.sqrt())).powf(2.0 / 3.0);
    let z0 = 1e-3;
    let floor = Wall::mesh(
        vec![
            DVec3::new(0.0, 0.0, z0),
            DVec3::new(4e-3, 0.0, z0),
            DVec3::new(4e-3, 4e-3, z0),
            DVec3::new(0.0, 4e-3, z0),
        ],
        vec![[0, 1, 2], [0, 2, 3]],
    )
    .unwrap();
    // off the diagonal edge shared by the two triangles
    let start = DVec3::new(2.7e-3, 1.1e-3, z0 + r - delta);
    let mut sim = lone_sphere(law, start, r);
    sim.options.gravity = DVec3::new(0.0, 0.0, -g);
    sim.set_walls(vec![floor]);
    assert!(sim.particles.force[0].length() < 1e-7 * mass * g, "{:?}", sim.particles.force[0]);
    for _ in 0..20_000 {
        sim.step_recorded();
    }
    let moved = (sim.particles.position[0] - start).length();
    assert!(moved < 1e-6 * delta, "moved {moved} m (δ = {delta} m)");
}

/// A sphere pressed into the lateral wall of a faceted cylinder container (at a facet's
/// centre, where the wall is flat at the inscribed radius) feels the Hertz force of a sphere
/// on a plane, F = (4/3) E* √R δ^{3/2}, pointing to the axis.
#[test]
fn cylinder_container_pushes_a_sphere_toward_its_axis_with_the_hertz_force() {
    use engine::walls::Wall;
    let (r, radius, segments) = (1e-4, 1e-3, 48u32);
    let law = HertzMindlin::new(E, NU, 0.5, 0.5);
    let centre = DVec3::new(2e-3, 2e-3, 1e-3);
    let wall = Wall::cylinder_container(centre, radius, 2e-3, segments).unwrap();
    let inscribed = radius * (std::f64::consts::PI / f64::from(segments)).cos();
    let delta = 1e-7;
    // the centre of facet k = 5 is at angle (k + 1/2) 2π/segments
    let phi = (5.5) * std::f64::consts::TAU / f64::from(segments);
    let outward = DVec3::new(phi.cos(), phi.sin(), 0.0);
    let position = centre + DVec3::new(0.0, 0.0, 1e-3) + outward * (inscribed - r + delta);
    let mut sim = lone_sphere(law, position, r);
    sim.set_walls(vec![wall]);
    let f = sim.particles.force[0];
    let hertz = 4.0 / 3.0 * law.e_eff * r.sqrt() * delta.powf(1.5);
    assert!((f.length() / hertz - 1.0).abs() < 1e-6, "{} vs {hertz}", f.length());
    assert!((f.normalize() + outward).length() < 1e-9, "direction {:?}", f.normalize());
    // and a sphere well inside touches nothing
    assert!(Wall::cylinder_container(centre, radius, 2e-3, segments)
        .unwrap()
        .contact(centre + DVec3::new(0.0, 0.0, 1e-3), r)
        .is_none());
    assert!(Wall::cylinder_container(centre, radius, 2e-3, 2).is_err());
    assert!(Wall::mesh(vec![DVec3::ZERO], vec![[0, 1, 2]]).is_err());
}

/// The pair list keeps one image per pair, so the periodic cell must be at least twice the
/// pair cutoff `2R_max + skin` wide: a 2×2×2 lattice of touching grains (4R across; with a skin
/// of 0.2R the cutoff is 2.2R) is refused, naming the width and the cutoff, and `check_finite`
/// reports it; 3×3×3 (6R) passes.
#[test]
fn a_cell_narrower_than_twice_the_pair_cutoff_is_refused() {
    let (law, r) = (HertzMindlin::new(E, NU, 0.5, 0.5), 1e-4);
    let narrow = Simulation::new(&common::lattice_pack(2, DVec3::splat(2.0 * r), r), RHO, law, 1e-9, 0.2 * r);
    let err = narrow.check_cell_width().unwrap_err();
    assert!(err.contains("twice the pair cutoff") && err.contains(&format!("{:.3e} m", 4.4 * r)), "{err}");
    assert!(narrow.check_finite().unwrap_err().contains("twice the pair cutoff"));
    let mut wide = Simulation::new(&common::lattice_pack(3, DVec3::splat(2.0 * r), r), RHO, law, 1e-9, 0.2 * r);
    assert_eq!(wide.check_cell_width(), Ok(()));
    // a cell deformed at a non-finite rate is a blow-up, not a narrow cell
    let nan = engine::cell::VelocityGradient { diagonal: DVec3::new(f64::NAN, 0.0, 0.0), shear: DVec3::ZERO };
    let _ = wide.cell.deform(&nan, 1e-9);
    let err = wide.check_finite().unwrap_err();
    assert!(err.contains("non-finite") && !err.contains("pair cutoff"), "{err}");
}

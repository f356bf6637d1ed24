//! Per-grain average stress `σ_i = (1/V_i) Σ_c f_c ⊗ x_c` (`Simulation::grain_stresses`).

use engine::contact::HertzMindlin;
use engine::{Pack, PeriodicCell, Simulation};
use glam::{DMat3, DVec3};

const E: f64 = 66892666287.663445;
const NU: f64 = 0.27657760090960776;
const RHO: f64 = 2500.0;

fn frobenius(m: DMat3) -> f64 {
    (m.x_axis.length_squared() + m.y_axis.length_squared() + m.z_axis.length_squared()).sqrt()
}

/// Two equal grains at rest pressed together along x by an overlap δ: each carries the Hertz
/// force F = (4/3) E* √R* δ^{3/2} (E* = E / 2(1 − ν²), R* = R/2) at the lever R − δ/2, so
/// σ_xx = F (R − δ/2) / V and every other component vanishes.
#[test]
fn a_pressed_pair_has_the_hertz_grain_stress() {
    let r = 1e-4;
    let delta = 1e-3 * r;
    let c = 5e-3;
    let pack = Pack {
        cell: PeriodicCell::new(DVec3::ZERO, DVec3::splat(2.0 * c)),
        ids: vec![1, 2],
        positions: vec![DVec3::new(c - r + 0.5 * delta, c, c), DVec3::new(c + r - 0.5 * delta, c, c)],
        radii: vec![r, r],
    };
    let sim = Simulation::new(&pack, RHO, HertzMindlin::new(E, NU, 0.5, 0.5), 1e-9, 0.2 * r);
    let e_star = E / (2.0 * (1.0 - NU * NU));
    let force = 4.0 / 3.0 * e_star * (0.5 * r).sqrt() * delta.powf(1.5);
    let volume = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let expected = force * (r - 0.5 * delta) / volume;
    for s in sim.grain_stresses() {
        assert!((s.x_axis.x / expected - 1.0).abs() < 1e-9, "σ_xx {} vs {expected}", s.x_axis.x);
        let off = s - DMat3::from_diagonal(DVec3::new(s.x_axis.x, 0.0, 0.0));
        assert!(frobenius(off) < 1e-12 * expected, "{off:?}");
    }
}

/// Σ_i V_i σ_i = V_cell σ: the contact point splits every branch vector, so the grains'
/// stresses add up to the Love–Weber stress of the pack, all nine components (shared bench
/// pack after 300 steps: tangential forces and damping present).
#[test]
fn grain_stresses_add_up_to_the_love_weber_stress() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/bench/packs/pack_10000.txt");
    let pack = Pack::read(std::path::Path::new(path)).expect("the shared bench pack");
    let r = pack.radii.iter().cloned().fold(f64::INFINITY, f64::min);
    let dt = 0.1 * Simulation::rayleigh_time(r, RHO, E / (2.0 * (1.0 + NU)), NU);
    let mut sim = Simulation::new(&pack, RHO, HertzMindlin::new(E, NU, 0.5, 0.5), dt, 0.1 * r);
    for _ in 0..299 {
        sim.step();
    }
    sim.step_recorded();
    let m = sim.measures();
    assert!(m.contacts > 1000 && m.pressure > 0.0, "a loaded pack: {} contacts", m.contacts);
    let mut sum = DMat3::ZERO;
    for (s, r) in sim.grain_stresses().iter().zip(&sim.particles.radius) {
        sum += *s * (4.0 / 3.0 * std::f64::consts::PI * r.powi(3));
    }
    let expected = sim.contact_stress() * m.volume;
    assert!(frobenius(sum - expected) < 1e-9 * frobenius(expected), "{sum:?} vs {expected:?}");
}

//! Strain probes against the closed-form stiffness of a simple cubic lattice of Hertz–Mindlin
//! spheres: every grain a centre of symmetry, so the analytic uniform-strain answer is exact
//! and relaxation can only turn the grains (which leaves the symmetric stress unchanged).
//!
//! Lattice spacing `d = 2R − δ`, one contact per axis and grain, cell volume `d³` per grain:
//! `C11 = k_n/d`, `C12 = P`, `C66 = k_t/(2d) − P` (P = F_n/d², `k_n = 2E*a`, `k_t = 8G*a`,
//! `a = √(Rδ/2)`), so `K = (k_n/d + 2P)/3`, `G = (k_n/d + 1.5 k_t/d − 4P)/5`.

use engine::contact::HertzMindlin;
use engine::probe::{probe, ProbeError, ProbeSettings, RelaxSettings, StrainMode};
use engine::Simulation;
use std::ops::ControlFlow;

mod common;
use glam::DVec3;

const R: f64 = 1e-4;
const RHO: f64 = 2480.0;

fn lattice(n: usize, overlap: f64) -> (Simulation, HertzMindlin) {
    lattice_with_restitution(n, overlap, 0.5)
}

fn lattice_with_restitution(n: usize, overlap: f64, restitution: f64) -> (Simulation, HertzMindlin) {
    let law = HertzMindlin::new(66.9e9, 0.2766, restitution, 0.5);
    let pack = common::lattice_pack(n, DVec3::splat(2.0 * R - overlap), R);
    let mut sim = Simulation::new(&pack, RHO, law, 2e-9, 0.2 * R);
    sim.options.local_damping = 0.7;
    (sim, law)
}

fn closed_form(law: &HertzMindlin, overlap: f64) -> (f64, f64, f64, f64) {
    let d = 2.0 * R - overlap;
    let a = (0.5 * R * overlap).sqrt();
    let (kn, kt) = (2.0 * law.e_eff * a, 8.0 * law.g_eff * a);
    let p = 4.0 / 3.0 * law.e_eff * a * overlap / (d * d);
    (kn / d, p, kt / (2.0 * d) - p, p)
}

fn settings(relax: bool) -> ProbeSettings {
    ProbeSettings {
        strain: 1e-6,
        modes: StrainMode::ALL.to_vec(),
        affine_substeps: 10,
        relax: relax.then_some(RelaxSettings { unbalanced_force: 1e-7, max_steps: 200_000, check_interval: 50 }),
    }
}

#[test]
fn a_cubic_lattice_has_the_closed_form_stiffness_affine_uniform_and_relaxed() {
    let overlap = 2e-6;
    let (sim, law) = lattice(4, overlap);
    let (c11, c12, c66, p) = closed_form(&law, overlap);
    assert!((sim.pressure() - p).abs() < 1e-9 * p, "lattice pressure {} vs {p}", sim.pressure());
    let r = probe(&sim, &settings(true), &mut |_, _| ControlFlow::Continue(())).unwrap();
    let close = |x: f64, y: f64, tol: f64, what: &str| {
        assert!((x - y).abs() <= tol * y.abs(), "{what}: {x:e} vs closed form {y:e}");
    };
    for m in &r.modes {
        let columns = [("affine", m.affine), ("uniform strain", m.uniform_strain), ("relaxed", m.relaxed.unwrap())];
        for (what, c) in columns {
            match m.mode {
                StrainMode::Axial(k) => {
                    for (i, &c_i) in c[..3].iter().enumerate() {
                        let want = if i == k { c11 } else { c12 };
                        close(c_i, want, 1e-4, &format!("{what} {} C{}{}", m.mode.name(), i + 1, k + 1));
                    }
                }
                StrainMode::Shear(k) => close(c[3 + k], c66, 1e-4, &format!("{what} {}", m.mode.name())),
                StrainMode::Isotropic => close(c[0], c11 + 2.0 * c12, 1e-4, &format!("{what} isotropic")),
            }
        }
        assert!(m.converged);
    }
    let k = (c11 + 2.0 * c12) / 3.0;
    let g = (3.0 * c11 - 3.0 * c12 + 9.0 * c66) / 15.0;
    for (what, m) in [("affine", r.affine), ("uniform strain", r.uniform_strain), ("relaxed", r.relaxed.unwrap())] {
        close(m.bulk, k, 1e-4, &format!("{what} K"));
        close(m.shear, g, 1e-4, &format!("{what} G"));
    }
    assert!(r.linearity.abs() < 1e-4, "linearity {}", r.linearity);
    // the servo's stiffness estimate: the same sum on the state itself, one sign
    close(engine::probe::uniform_strain_bulk_modulus(&sim), k, 1e-4, "uniform-strain bulk modulus of the state");
    // the probe leaves the state as it was
    assert_eq!(sim.pressure(), lattice(4, overlap).0.pressure());
}

/// The response is linear in the increment: the moduli at strains 1e-7 and 1e-5 agree to the
/// nonlinearity of Hertz over the increment (δ changes by 2Rε: 1e-3 of δ at 1e-5).
#[test]
fn probe_moduli_do_not_depend_on_the_increment_size() {
    let (sim, _) = lattice(4, 2e-6);
    let mut s = settings(false);
    s.strain = 1e-7;
    let small = probe(&sim, &s, &mut |_, _| ControlFlow::Continue(())).unwrap();
    s.strain = 1e-5;
    let large = probe(&sim, &s, &mut |_, _| ControlFlow::Continue(())).unwrap();
    assert!((small.affine.bulk / large.affine.bulk - 1.0).abs() < 1e-4);
    assert!((small.affine.shear / large.affine.shear - 1.0).abs() < 1e-4);
}

/// A probe stops as soon as its caller asks — at an equilibrium check of a relaxation or after
/// an increment — and says so instead of returning moduli.
#[test]
fn a_probe_stops_when_its_caller_asks() {
    let (sim, _) = lattice(4, 2e-6);
    let mut all = 0;
    probe(&sim, &settings(true), &mut |_, _| {
        all += 1;
        ControlFlow::Continue(())
    })
    .unwrap();
    for stop_at in [1, 2, all / 2, all] {
        let mut calls = 0;
        let r = probe(&sim, &settings(true), &mut |_, _| {
            calls += 1;
            if calls == stop_at {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        });
        assert_eq!(r.unwrap_err(), ProbeError::Stopped, "stop at call {stop_at} of {all}");
        assert_eq!(calls, stop_at);
    }
}

/// The servo's loop gain is `3 g Δt K/|p*|` ([`engine::servo::loop_gain`]): on the lattice, whose
/// grains follow the cell's strain exactly, one servo check at gain `g` for a relative error `e`
/// moves the relative error by `λ e`, with `K` the closed form's (and the uniform-strain sum's).
/// The factor 3 is the three axes: the runner's advice once left it out and gave a gain three
/// times too high. Without viscous damping (restitution 1): the contacts' damping adds a
/// force proportional to the strain rate, which at e = 0.5 and this rate made the first check
/// move the error by 1.8 λ (an immediate term, not a stiffness).
#[test]
fn one_servo_check_moves_the_stress_error_by_the_loop_gain() {
    use engine::servo::{loop_gain, StressServo};
    let overlap = 2e-6;
    let (mut sim, law) = lattice_with_restitution(4, overlap, 1.0);
    let (c11, c12, _, p) = closed_form(&law, overlap);
    let k = (c11 + 2.0 * c12) / 3.0;
    // the pack 1% above its target: the servo expands the cell
    let target = p / 1.01;
    let (gain, steps) = (2e4, 20);
    let servo = StressServo::hydrostatic(target, gain, f64::INFINITY);
    let stress = engine::servo::rows(&sim.contact_stress());
    let before = (sim.pressure() - target) / target;
    sim.strain_rate = servo.velocity_gradient(&stress);
    for k in 0..steps {
        if k + 1 == steps {
            sim.step_recorded();
        } else {
            sim.step();
        }
    }
    let after = (sim.pressure() - target) / target;
    let check_seconds = steps as f64 * sim.dt;
    let lambda = loop_gain(gain, check_seconds, k, target);
    assert!(lambda > 0.05 && lambda < 0.5, "a loop gain the check resolves: {lambda}");
    let measured = (before - after) / before;
    assert!((measured / lambda - 1.0).abs() < 1e-2, "measured loop gain {measured} vs 3 g dt K / p* = {lambda}");
    let uniform = engine::probe::uniform_strain_bulk_modulus(&sim);
    assert!((loop_gain(gain, check_seconds, uniform, target) / lambda - 1.0).abs() < 1e-2);
}

//! Probe stages on random packs: the affine response is the uniform-strain sum on the pack's
//! own network, relaxation lowers the moduli, a restored snapshot is the remembered state bit
//! for bit, and a cemented pack at rest stays at rest (the bonded time step).

use engine::observer::Observer;
use scenarios::runner::{self, ModuliRecord, RunOptions};
use scenarios::{Overrides, Scene};
use std::path::PathBuf;

struct Quiet;
impl Observer for Quiet {}

const HEAD: &str = r#"
[scene]
name = "probe"
seed = 1
[material]
bulk_modulus = 49.9e9
shear_modulus = 26.2e9
density = 2500.0
friction = 0.5
restitution = 0.5
[pack]
particles = 300
radius_min = 1.0e-4
radius_max = 1.5e-4
initial_fraction = 0.35
[damping]
local = 0.7
[loading]
servo_gain = 500.0
unbalanced_force = 0.01
pressure_tolerance = 0.01
[[stage]]
kind = "compact"
pressure = "20 MPa"
[[stage]]
kind = "snapshot"
name = "precompacted"
"#;

const EPOXY: &str = r#"
[[stage]]
kind = "cement"
bulk_modulus = "6.8 GPa"
shear_modulus = "2.0 GPa"
volume_fraction = 0.10
fidelity = "table"
strength = { criterion = "strength_triple", tensile_strength = "60 MPa", compressive_strength = "100 MPa", shear_strength = "35 MPa" }
"#;

fn options() -> RunOptions {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    RunOptions { table_dir: Some(root.join("target/tables")), ..Default::default() }
}

fn moduli(text: &str) -> Vec<ModuliRecord> {
    let scene = Scene::from_toml(text, "probe.toml").unwrap();
    runner::run(&scene, Overrides::default(), &options(), &mut Quiet).unwrap().moduli
}

#[test]
fn affine_moduli_equal_the_uniform_strain_sum_and_relaxation_lowers_them() {
    let text = format!("{HEAD}[[stage]]\nkind = \"probe\"\n{EPOXY}[[stage]]\nkind = \"probe\"\n");
    let m = moduli(&text);
    assert_eq!(m.len(), 2);
    for r in &m {
        let what = &r.label;
        // the consistency check of the issue: ≤ 1% (sliding contacts near the Coulomb cap make
        // the uncemented pack's finite increment differ from the linearisation)
        assert!(r.affine_vs_uniform_strain <= 0.01, "{what}: {}", r.affine_vs_uniform_strain);
        let (k, g) = (r.bulk_modulus.unwrap(), r.shear_modulus.unwrap());
        assert!(k < r.bulk_modulus_affine && g < r.shear_modulus_affine, "{what}: relaxed above affine");
        assert!(k > 0.5 * r.bulk_modulus_affine, "{what}: K relaxed {k:e}, affine {:e}", r.bulk_modulus_affine);
        assert!(r.relaxed_converged && r.bonds_broken_in_probes == 0, "{what}");
        assert!(r.linearity.abs() < 1e-3, "{what}: linearity {}", r.linearity);
        let vp = ((k + 4.0 / 3.0 * g) / r.density).sqrt();
        assert!((r.vp.unwrap() / vp - 1.0).abs() < 1e-12);
    }
    // a bonded network has no sliding: its affine response is the linear sum to rounding
    assert!(m[1].affine_vs_uniform_strain < 1e-6, "{}", m[1].affine_vs_uniform_strain);
    assert_eq!((m[0].theory.as_str(), m[1].theory.as_str()), ("digby_walton", "contact_cement"));
    assert_eq!((m[0].cement_fraction, m[1].cement_fraction), (0.0, 0.1));
    // the closed form with solved S_n, S_t: only for the cemented state, and within the fits'
    // accuracy of the fitted form (a few percent for K; the S_t fit is further off)
    assert_eq!((m[0].bulk_modulus_theory_solved, m[0].shear_modulus_theory_solved), (None, None));
    let (k_solved, g_solved) = (m[1].bulk_modulus_theory_solved.unwrap(), m[1].shear_modulus_theory_solved.unwrap());
    assert!((k_solved / m[1].bulk_modulus_theory - 1.0).abs() < 0.1, "K solved {k_solved:e}");
    assert!(g_solved > 0.0 && g_solved.is_finite());
    // cement stiffens the pack several times over (Fig. 7)
    assert!(m[1].bulk_modulus.unwrap() > 3.0 * m[0].bulk_modulus.unwrap());
}

#[test]
fn a_restored_snapshot_is_the_remembered_state_bit_for_bit() {
    let probe = "[[stage]]\nkind = \"probe\"\nmodes = [\"isotropic\", \"shear\"]\n";
    let text = format!("{HEAD}{probe}{EPOXY}{probe}[[stage]]\nkind = \"restore\"\nname = \"precompacted\"\n{probe}");
    let m = moduli(&text);
    assert_eq!(m.len(), 3);
    assert_eq!(m[2].cement_fraction, 0.0);
    assert_eq!(m[2].bonds, 0);
    for (a, b) in [
        (m[0].bulk_modulus, m[2].bulk_modulus),
        (m[0].shear_modulus, m[2].shear_modulus),
        (Some(m[0].bulk_modulus_affine), Some(m[2].bulk_modulus_affine)),
        (Some(m[0].pressure), Some(m[2].pressure)),
    ] {
        assert_eq!(a.unwrap().to_bits(), b.unwrap().to_bits());
    }
}

/// Long relaxations of a cemented pack at a fixed cell, past the point where its unbalanced
/// forces reach round-off: with the per-pair time step used before, a growing mode broke
/// bonds within ~1000 steps (2444 bond breaks over these probes); with the network's step none.
#[test]
fn a_cemented_pack_at_rest_stays_at_rest() {
    let probe =
        "[[stage]]\nkind = \"probe\"\nmodes = [\"isotropic\", \"shear\"]\nunbalanced_force = 1e-18\nmax_steps = 2500\n";
    let m = moduli(&format!("{HEAD}{EPOXY}{probe}"));
    assert_eq!(m[0].bonds_broken_in_probes, 0);
    assert!(m[0].relax_steps_max >= 2500);
}

/// A pack whose failed epoxy stays as cracked cement (`after_failure = "confined"`, loaded
/// from 20 to 40 MPa so that most bonds crack): the affine response still equals the
/// uniform-strain sum of the linearised laws — cracked bonds in compression with their normal
/// and shear springs, those at their Coulomb cap sliding, open ones absent — to ≤ 1%
/// (measured once on a like scene, 300 grains compacted 10 → 20 MPa: 948 cracked, 108 intact
/// bonds, 2.7e-4).
#[test]
fn affine_moduli_equal_the_uniform_strain_sum_with_cracked_cement() {
    let confined = EPOXY.replace("fidelity = \"table\"", "fidelity = \"table\"\nafter_failure = \"confined\"");
    let text =
        format!("{HEAD}{confined}[[stage]]\nkind = \"compact\"\npressure = \"40 MPa\"\n[[stage]]\nkind = \"probe\"\n");
    let scene = Scene::from_toml(&text, "probe.toml").unwrap();
    let summary = runner::run(&scene, Overrides::default(), &options(), &mut Quiet).unwrap();
    let last = summary.curve.last().unwrap();
    assert!(
        last.cracked_bonds > 5 * last.bonds,
        "mostly cracked: {} cracked, {} intact",
        last.cracked_bonds,
        last.bonds
    );
    let r = &summary.moduli[0];
    assert!(r.affine_vs_uniform_strain <= 0.01, "{}", r.affine_vs_uniform_strain);
    assert!(r.bulk_modulus.unwrap() < r.bulk_modulus_affine);
}

/// A compact stage's own `friction` holds during that stage only: a pack compacted with
/// μ = 0.05 is the pack of a scene whose material has μ = 0.05 bit for bit (denser and better
/// coordinated than one compacted at glass's 0.5, as frictional packs are looser), and the
/// probe after it has the material's friction back (its shear modulus is that of μ = 0.5
/// contacts: higher than the μ = 0.05 pack's).
#[test]
fn a_compact_stage_friction_holds_during_that_stage_only() {
    let probe = "[[stage]]\nkind = \"probe\"\nmodes = [\"isotropic\", \"shear\"]\n";
    let prepared = HEAD.replace("pressure = \"20 MPa\"\n", "pressure = \"20 MPa\"\nfriction = 0.05\n");
    let slippery = HEAD.replace("friction = 0.5\n", "friction = 0.05\n");
    assert!(prepared != HEAD && slippery != HEAD);
    let [a, b, c] = [prepared, slippery, HEAD.to_string()].map(|h| moduli(&format!("{h}{probe}")).remove(0));
    assert_eq!(a.porosity.to_bits(), b.porosity.to_bits(), "the stage's friction acts during the stage");
    assert_eq!(a.coordination.to_bits(), b.coordination.to_bits());
    assert!(
        a.porosity < c.porosity - 0.01 && a.coordination > c.coordination + 0.5,
        "φ {} vs {}, C {} vs {}",
        a.porosity,
        c.porosity,
        a.coordination,
        c.coordination
    );
    let (ga, gb) = (a.shear_modulus.unwrap(), b.shear_modulus.unwrap());
    assert!(ga > 1.2 * gb, "the probe has the material's friction back: G {ga:e} against {gb:e}");
}

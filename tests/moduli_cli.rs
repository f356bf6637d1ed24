//! The moduli scene through the CLI: `summary.json` has the `"moduli"` entries with the keys
//! the issue names, the figure is written, and the probes are bit-identical for 1 and 2 threads
//! and across a restart from a checkpoint taken between probes (which carries the snapshot).

use std::path::Path;

mod common;
use common::{cemdem, root, run_scene, tmpdir};

const KEYS: [&str; 11] = [
    "cement_fraction",
    "bulk_modulus",
    "shear_modulus",
    "vp",
    "vs",
    "bulk_modulus_affine",
    "shear_modulus_affine",
    "bulk_modulus_uniform_strain",
    "shear_modulus_uniform_strain",
    "bulk_modulus_theory",
    "shear_modulus_theory",
];

/// The shipped scene with a checkpoint stage before the last restore (after the 25% probe).
fn scene(dir: &Path) -> std::path::PathBuf {
    let text = std::fs::read_to_string(root().join("scenarios/moduli-vs-cement.toml")).unwrap();
    let at = text.rfind("[[stage]]\nkind = \"restore\"").unwrap();
    let text = format!("{}[[stage]]\nkind = \"checkpoint\"\nfile = \"mid.ckpt\"\n\n{}", &text[..at], &text[at..]);
    let path = dir.join("moduli.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn run(scene: &Path, out: &Path, threads: usize, extra: &[&str]) -> std::process::Output {
    run_scene(scene, out, 300, threads, extra)
}

fn moduli(dir: &Path) -> Vec<serde_json::Value> {
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    doc["moduli"].as_array().unwrap().clone()
}

/// The fields that must repeat bit for bit (not the wall time).
fn physics(m: &[serde_json::Value]) -> Vec<String> {
    m.iter().map(|r| KEYS.iter().map(|k| r[*k].to_string()).collect::<Vec<_>>().join(",")).collect()
}

#[test]
fn moduli_vs_cement_writes_the_moduli_and_repeats_for_threads_and_a_restart() {
    let dir = tmpdir("moduli");
    let (one, two) = (dir.join("one"), dir.join("two"));
    let scene = scene(&dir);
    for (out, t) in [(&one, 1), (&two, 2)] {
        let o = run(&scene, out, t, &[]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let m = moduli(&one);
    assert_eq!(m.len(), 4);
    let fractions: Vec<f64> = m.iter().map(|r| r["cement_fraction"].as_f64().unwrap()).collect();
    assert_eq!(fractions, [0.0, 0.1, 0.25, 0.5]);
    for r in &m {
        for k in KEYS {
            assert!(r[k].as_f64().is_some_and(|x| x.is_finite() && x >= 0.0), "{k}: {}", r[k]);
        }
    }
    // the closed form with solved S_n, S_t: null uncemented, a modulus for each cemented state
    assert!(m[0]["bulk_modulus_theory_solved"].is_null() && m[0]["shear_modulus_theory_solved"].is_null());
    for r in &m[1..] {
        for k in ["bulk_modulus_theory_solved", "shear_modulus_theory_solved"] {
            assert!(r[k].as_f64().is_some_and(|x| x.is_finite() && x > 0.0), "{k}: {}", r[k]);
        }
    }
    // more cement, stiffer pack
    let k: Vec<f64> = m.iter().map(|r| r["bulk_modulus"].as_f64().unwrap()).collect();
    assert!(k.windows(2).all(|w| w[1] > w[0]), "{k:?}");
    assert!(one.join("moduli_vs_cement.png").metadata().unwrap().len() > 10_000);
    // `cemdem figure` redraws it from the summary alone
    std::fs::remove_file(one.join("moduli_vs_cement.png")).unwrap();
    let o = cemdem().arg("figure").arg(&one).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(one.join("moduli_vs_cement.png").metadata().unwrap().len() > 10_000);
    assert_eq!(physics(&m), physics(&moduli(&two)));
    // restart from the checkpoint written after the 25% probe: the 50% probe repeats
    let c = scenarios::checkpoint::read(&one.join("mid.ckpt")).unwrap();
    assert_eq!((c.state.moduli.len(), c.state.snapshots.len()), (3, 1));
    let again = dir.join("again");
    let o = run(&scene, &again, 2, &["--restart", one.join("mid.ckpt").to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(physics(&m), physics(&moduli(&again)));
}

/// The check on the shipped scene (1000 grains, its seed): the relaxed bulk modulus of
/// every state is within 10% of the closed-form theory — Digby/Walton uncemented,
/// contact-cement cemented — and below it (the theory is an affine, effective-medium estimate,
/// and its S_n fit is high for glass/epoxy); the relaxed moduli are below the affine ones (relaxation only
/// softens), and the relaxed G falls further below its theory than K does (README, "Elastic
/// moduli").
#[test]
fn relaxed_bulk_modulus_is_within_ten_percent_of_the_contact_cement_theory() {
    let dir = tmpdir("moduli-1000");
    let out = dir.join("out");
    let o = run_scene(&root().join("scenarios/moduli-vs-cement.toml"), &out, 1000, 2, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m = moduli(&out);
    assert_eq!(m.len(), 4);
    let f = |r: &serde_json::Value, k: &str| r[k].as_f64().unwrap();
    for r in &m {
        let label = r["label"].as_str().unwrap_or("?").to_string();
        let k_gap = 1.0 - f(r, "bulk_modulus") / f(r, "bulk_modulus_theory");
        let g_gap = 1.0 - f(r, "shear_modulus") / f(r, "shear_modulus_theory");
        eprintln!("{label}: relaxed K {:.2}% below theory, G {:.2}%", 100.0 * k_gap, 100.0 * g_gap);
        assert!(k_gap > 0.0 && k_gap <= 0.10, "{label}: relaxed K {:.2}% below theory", 100.0 * k_gap);
        assert!(g_gap > k_gap, "{label}: G {:.2}% vs K {:.2}% below theory", 100.0 * g_gap, 100.0 * k_gap);
        assert!(f(r, "bulk_modulus") < f(r, "bulk_modulus_affine"), "{label}");
        assert!(f(r, "shear_modulus") < f(r, "shear_modulus_affine"), "{label}");
        assert_eq!(
            r["theory"].as_str(),
            Some(if f(r, "cement_fraction") > 0.0 { "contact_cement" } else { "digby_walton" })
        );
    }
}

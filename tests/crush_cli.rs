//! Crushing runs through the CLI: the crush-uncemented scene with a weak σ0 (so that grains
//! break within a short run) crushes grains into fragments; which grains break and the ids
//! their fragments get are bit-identical for 1 and 2 threads and across a restart; the summary
//! counts them by where the failing stress sat.

use std::path::{Path, PathBuf};

mod common;
use common::{json, root, run_scene, shipped_head, tmpdir};

/// crush-uncemented cut short with σ0 = 1.2 GPa: 2, 5 MPa, a checkpoint, 8, 10 MPa.
fn short_crush_scene(dir: &Path) -> PathBuf {
    let head = shipped_head("crush-uncemented");
    let (before, after) = head.split_once("characteristic_strength = ").unwrap();
    let after = after.split_once('\n').unwrap().1;
    let head = format!("{before}characteristic_strength = \"1.2 GPa\"\n{after}");
    let stages = "[[stage]]\nkind = \"compact\"\npressure = \"2 MPa\"\n\n[[stage]]\nkind = \"compact\"\npressure = \"5 MPa\"\n\n\
[[stage]]\nkind = \"checkpoint\"\nfile = \"mid.ckpt\"\n\n\
[[stage]]\nkind = \"compact\"\npressure = \"8 MPa\"\n\n[[stage]]\nkind = \"compact\"\npressure = \"10 MPa\"\n\n\
[output]\nframe_interval = 3000\n";
    let path = dir.join("crush.toml");
    std::fs::write(&path, format!("{head}{stages}")).unwrap();
    path
}

fn run(scene: &Path, out: &Path, threads: usize, extra: &[&str]) -> std::process::Output {
    run_scene(scene, out, 250, threads, extra)
}

/// Ids, parents, positions (bits) of the final checkpoint.
fn final_state(dir: &Path) -> (Vec<u64>, Vec<u64>, Vec<[u64; 3]>) {
    let c = scenarios::checkpoint::read(&dir.join("checkpoint.ckpt")).unwrap();
    let p = &c.state.sim.particles;
    (p.id.clone(), p.parent.clone(), p.position.iter().map(|x| x.to_array().map(f64::to_bits)).collect())
}

#[test]
fn crushing_is_bit_identical_across_threads_and_a_restart() {
    let dir = tmpdir("crush");
    let scene = short_crush_scene(&dir);
    let mut finals = Vec::new();
    for threads in [1, 2] {
        let whole = dir.join(format!("whole{threads}"));
        let o = run(&scene, &whole, threads, &[]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let s = json(&whole.join("summary.json"));
        let last = s["curve"].as_array().unwrap().last().unwrap().clone();
        let crushed = last["crushed_grains"].as_u64().unwrap();
        assert!(crushed > 0, "σ0 = 1.2 GPa must break grains by 10 MPa: {last}");
        assert!((last["crushed_fraction"].as_f64().unwrap() - crushed as f64 / 250.0).abs() < 1e-12);
        let events = s["crush_events"].as_array().unwrap();
        let failures: u64 = s["grain_failures"].as_object().unwrap().values().map(|v| v.as_u64().unwrap()).sum();
        assert_eq!(failures, events.len() as u64);
        assert_eq!(s["grain_failures"]["hertz_contact"].as_u64().unwrap(), failures, "uncemented: Hertz contacts only");
        // every event: the stress reached the strength, 8 fragments
        for e in events {
            assert!(e["stress"].as_f64().unwrap() >= e["strength"].as_f64().unwrap());
            assert_eq!(e["fragments"].as_array().unwrap().len(), 8);
        }
        let c = &s["crushing"];
        assert!(c["fines_volume"].as_f64().unwrap() > 0.0);
        // the energy jump is measured and reported (its single-grain bound: engine/tests/crushing.rs)
        assert!(c["energy_checks"].as_u64().unwrap() > 0);
        assert!(c["max_relative_energy_jump"].as_f64().is_some_and(f64::is_finite), "{c}");
        let resumed = dir.join(format!("resumed{threads}"));
        let ckpt = whole.join("mid.ckpt");
        let o = run(&scene, &resumed, threads, &["--restart", ckpt.to_str().unwrap()]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let r = json(&resumed.join("summary.json"));
        assert_eq!(s["curve"], r["curve"], "threads {threads}");
        assert_eq!(s["crush_events"], r["crush_events"]);
        assert_eq!(final_state(&whole), final_state(&resumed), "threads {threads}");
        finals.push((final_state(&whole), s["crush_events"].clone()));
    }
    assert_eq!(finals[0], finals[1], "1 and 2 threads");
    std::fs::remove_dir_all(&dir).ok();
}

/// The paper's Fig. 8 in short (250 grains, σ0 = 2.0 GPa so that grains crush within a short
/// run, 20 → 50 MPa; measured once: confined 2 → 2 crushed grains in 5 s, removed 2 → 16 in
/// 26 s): the shipped crush-epoxy scene, whose failed cement stays
/// confined between the grains, keeps its grains intact while its cement fails (at the centre
/// or the contact edge, soft cement), whereas the same pack with the failed cement removed
/// (`after_failure = "contact"`) crushes like the uncemented one.
#[test]
fn cemented_grains_stay_intact_while_the_cement_fails() {
    let dir = tmpdir("fig8short");
    let text = std::fs::read_to_string(root().join("scenarios/crush-epoxy.toml")).unwrap();
    let (before, after) = text.split_once("characteristic_strength = ").unwrap();
    let after = after.split_once('\n').unwrap().1;
    let mut text = format!("{before}characteristic_strength = \"2.0 GPa\"\n{after}");
    for p in [55, 60, 65, 70, 75, 80, 85, 90, 95, 100] {
        text = text.replace(&format!("[[stage]]\nkind = \"compact\"\npressure = \"{p} MPa\"\n\n"), "");
    }
    assert!(text.contains("after_failure = \"confined\"") && !text.contains("\"55 MPa\""));
    let confined = dir.join("confined.toml");
    std::fs::write(&confined, &text).unwrap();
    let contact = dir.join("contact.toml");
    std::fs::write(&contact, text.replace("after_failure = \"confined\"", "after_failure = \"contact\"")).unwrap();
    let crushed_after_cementation = |scene: &Path, name: &str| {
        let out = dir.join(name);
        let o = run(scene, &out, 1, &[]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let s = json(&out.join("summary.json"));
        let curve = s["curve"].as_array().unwrap();
        let at = |p: f64| {
            curve.iter().find(|c| (c["target_pressure"].as_f64().unwrap_or(0.0) - p).abs() < 1.0).unwrap()
                ["crushed_grains"]
                .as_u64()
                .unwrap()
        };
        let last = curve.last().unwrap();
        (
            at(20e6),
            last["crushed_grains"].as_u64().unwrap(),
            last["broken_bonds"].as_u64().unwrap(),
            s["bond_failures"].clone(),
        )
    };
    let (c20, c50, broken, failures) = crushed_after_cementation(&confined, "confined");
    let (r20, r50, removed_broken, _) = crushed_after_cementation(&contact, "contact");
    assert_eq!(c20, r20, "the same history up to the cement stage");
    // the cement fails in both, where soft cement fails
    assert!(broken > 100 && removed_broken > 100, "{broken} {removed_broken}");
    let soft = failures["center"].as_u64().unwrap() + failures["contact_edge"].as_u64().unwrap();
    assert!(soft as f64 >= 0.9 * broken as f64, "{failures}");
    // removed cement: the grains crush on; confined cracked cement: (almost) none do
    assert!(r50 >= r20 + 5, "without the cement the pack crushes: {r20} → {r50}");
    assert!(c50 - c20 <= (r50 - r20) / 4, "cracked cement keeps the grains intact: {c20} → {c50} vs {r20} → {r50}");
    std::fs::remove_dir_all(&dir).ok();
}

//! Cemented runs through the CLI: bonds form at a cement stage and break under further
//! loading; the run is bit-identical for 1 and 2 threads and across a restart; the MCAP
//! `/bonds` and `/bond_events` channels decode with the official reader; bad cement stages
//! exit 2 naming the key.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::{assert_bad_scenes_exit_2, json, root, run_scene, shipped_head, tmpdir, venv_with};

/// The shipped cemented scene cut short: 5 and 10 MPa, epoxy, a checkpoint, 12 and 15 MPa.
fn short_cement_scene(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(root().join("scenarios/cement-epoxy.toml")).unwrap();
    let head = shipped_head("cement-epoxy");
    let cement = text.split("[[stage]]                  # the epoxy sets at 20 MPa").nth(1).unwrap();
    let cement = cement.split("[[stage]]").next().unwrap();
    let stages = format!(
        "[[stage]]\nkind = \"compact\"\npressure = \"5 MPa\"\n\n[[stage]]\nkind = \"compact\"\npressure = \"10 MPa\"\n\n\
[[stage]]{cement}[[stage]]\nkind = \"checkpoint\"\nfile = \"cemented.ckpt\"\n\n\
[[stage]]\nkind = \"compact\"\npressure = \"12 MPa\"\n\n[[stage]]\nkind = \"compact\"\npressure = \"15 MPa\"\n\n\
[output]\nframe_interval = 3000\n"
    );
    let path = dir.join("cemented.toml");
    std::fs::write(&path, format!("{head}{stages}")).unwrap();
    path
}

fn run(scene: &Path, out: &Path, threads: usize, extra: &[&str]) -> std::process::Output {
    run_scene(scene, out, 300, threads, extra)
}

/// Positions, velocities and every bond's state of the run's final checkpoint, as bits.
fn final_state(dir: &Path) -> (Vec<[u64; 3]>, Vec<[u64; 3]>, String, usize) {
    let c = scenarios::checkpoint::read(&dir.join("checkpoint.ckpt")).unwrap();
    let p = &c.state.sim.particles;
    let bits = |v: &[glam::DVec3]| v.iter().map(|x| x.to_array().map(f64::to_bits)).collect::<Vec<_>>();
    let bonds = format!("{:?}", c.state.sim.bonds);
    (bits(&p.position), bits(&p.velocity), bonds, c.state.sim.bonds.broken.len())
}

#[test]
fn a_cemented_run_is_bit_identical_across_threads_and_a_restart() {
    let dir = tmpdir("cement");
    let scene = short_cement_scene(&dir);
    let mut finals = Vec::new();
    for threads in [1, 2] {
        let whole = dir.join(format!("whole{threads}"));
        let o = run(&scene, &whole, threads, &[]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let s = json(&whole.join("summary.json"));
        let report = &s["cement"][0]["report"];
        let formed = report["bonds_formed"].as_u64().unwrap();
        assert!(formed > 300, "{report}");
        // the cement volume adds up
        let (req, dep) =
            (report["cement_volume_requested"].as_f64().unwrap(), report["cement_volume_deposited"].as_f64().unwrap());
        assert!((dep / req - 1.0).abs() < 1e-6, "{req} vs {dep}");
        let curve = s["curve"].as_array().unwrap();
        // the cemented state: the pack the cement stage left, every bond intact, at the
        // pressure of the stage end before it, with the bonded pairs counted as its contacts
        let cemented = &s["cement"][0]["state"];
        let stage = cemented["stage"].as_u64().unwrap();
        let before = curve.iter().rfind(|c| c["stage"].as_u64().unwrap() < stage).unwrap();
        assert_eq!(cemented["kind"], "cement", "{cemented}");
        assert_eq!((cemented["bonds"].as_u64(), cemented["broken_bonds"].as_u64()), (Some(formed), Some(0)));
        assert_eq!(cemented["porosity"], before["porosity"], "cementation moves no grain");
        assert!(cemented["contacts"].as_u64().unwrap() >= formed.max(before["contacts"].as_u64().unwrap()));
        assert!(cemented["coordination"].as_f64().unwrap() > before["coordination"].as_f64().unwrap());
        assert!((cemented["pressure"].as_f64().unwrap() / before["pressure"].as_f64().unwrap() - 1.0).abs() < 1e-3);
        let last = curve.last().unwrap();
        assert!(last["broken_bonds"].as_u64().unwrap() > 0, "bonds should break under further loading");
        assert!(last["bonds"].as_u64().unwrap() + last["broken_bonds"].as_u64().unwrap() == formed);
        let failures: u64 = s["bond_failures"].as_object().unwrap().values().map(|v| v.as_u64().unwrap()).sum();
        assert_eq!(failures, last["broken_bonds"].as_u64().unwrap());
        // soft cement yields at the centre or the contact edge (the paper's prediction 3)
        let f = &s["bond_failures"];
        let soft = f["center"].as_u64().unwrap() + f["contact_edge"].as_u64().unwrap();
        assert!(soft as f64 >= 0.7 * failures as f64, "{f}");
        let resumed = dir.join(format!("resumed{threads}"));
        let ckpt = whole.join("cemented.ckpt");
        let o = run(&scene, &resumed, threads, &["--restart", ckpt.to_str().unwrap()]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let r = json(&resumed.join("summary.json"));
        assert_eq!(s["curve"], r["curve"], "threads {threads}");
        assert_eq!(s["bond_failures"], r["bond_failures"]);
        assert_eq!(final_state(&whole), final_state(&resumed), "threads {threads}");
        finals.push(final_state(&whole));
    }
    assert_eq!(finals[0], finals[1], "1 and 2 threads");
    // the official reader decodes the bond channels
    let py = venv_with("pyenv-mcap", &["mcap==1.2.2"]).join("python");
    let out = Command::new(py)
        .arg(root().join("tests/python/read_mcap.py"))
        .arg(dir.join("whole2/trajectory.mcap"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let m: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(m["counts"]["/bonds"], m["counts"]["/particles"], "{m}");
    let b = &m["last_bonds"];
    for k in [
        "pairs",
        "state",
        "contact_radius",
        "cement_radius",
        "gap",
        "normal_stiffness",
        "shear_stiffness",
        "twisting_stiffness",
        "bending_stiffness",
    ] {
        assert!(b[k].as_u64().is_some(), "/bonds lacks {k}: {b}");
    }
    assert_eq!(b["pairs"].as_u64().unwrap(), 2 * b["state"].as_u64().unwrap());
    assert!(b["max_normal_stiffness"].as_f64().unwrap() > 1e5);
    assert!(m["bond_event_count"].as_u64().unwrap() > 0);
    let e = &m["bond_events"][0];
    for k in ["time", "step", "ids", "location", "failure_mode", "stress_ratio"] {
        assert!(!e[k].is_null(), "/bond_events lacks {k}: {e}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_cement_stages_exit_2_naming_the_key() {
    let dir = tmpdir("badcement");
    let base = std::fs::read_to_string(short_cement_scene(&dir)).unwrap();
    let first_two = "[[stage]]\nkind = \"compact\"\npressure = \"5 MPa\"\n\n[[stage]]\nkind = \"compact\"\npressure = \"10 MPa\"\n\n";
    let cases = [
        (first_two, "", "stage[1].kind"),
        ("volume_fraction = 0.10", "volume_fraction = 1.5", "stage[3].volume_fraction"),
        ("volume_fraction = 0.10", "volume_fraction = 0", "stage[3].volume_fraction"),
        ("fidelity = \"table\"", "fidelity = \"exactish\"", "stage[3].fidelity"),
        ("tensile_strength = \"60 MPa\", ", "", "stage[3].strength.tensile_strength"),
        ("criterion = \"strength_triple\"", "criterion = \"von_mises\"", "stage[3].strength.criterion"),
        ("fidelity = \"table\"", "fidelity = \"table\"\nafter_failure = \"gone\"", "stage[3].after_failure"),
        ("fidelity = \"table\"", "fidelity = \"table\"\ngaps = \"some\"", "stage[3].gaps"),
        ("fidelity = \"table\"", "fidelity = \"table\"\ncrack_friction = 0.5", "stage[3].crack_friction"),
        (
            "fidelity = \"table\"",
            "fidelity = \"table\"\nafter_failure = \"confined\"\ncrack_friction = -0.1",
            "stage[3].crack_friction",
        ),
    ];
    assert_bad_scenes_exit_2(&dir, &base, &cases, |scene, out| run(scene, out, 1, &[]));
    std::fs::remove_dir_all(&dir).ok();
}

/// The same with the failed cement confined (`after_failure = "confined"`): cracked bonds stay
/// in the pair loop, and the run is still bit-identical for 1 and 2 threads and across a
/// restart from a checkpoint taken before they cracked.
#[test]
fn a_run_with_cracked_cement_is_bit_identical_across_threads_and_a_restart() {
    let dir = tmpdir("cracked");
    let scene = short_cement_scene(&dir);
    let text = std::fs::read_to_string(&scene).unwrap();
    let (before, after) = text.split_once("strength_source = ").unwrap();
    let (source, after) = after.split_once('\n').unwrap();
    std::fs::write(&scene, format!("{before}strength_source = {source}\nafter_failure = \"confined\"\n{after}"))
        .unwrap();
    let mut finals = Vec::new();
    for threads in [1, 2] {
        let whole = dir.join(format!("whole{threads}"));
        let o = run(&scene, &whole, threads, &[]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let s = json(&whole.join("summary.json"));
        let last = s["curve"].as_array().unwrap().last().unwrap().clone();
        let cracked = last["cracked_bonds"].as_u64().unwrap();
        assert!(cracked > 0 && cracked == last["broken_bonds"].as_u64().unwrap(), "{last}");
        finals.push((s["curve"].clone(), final_state(&whole)));
    }
    assert_eq!(finals[0], finals[1], "1 and 2 threads");
    let resumed = dir.join("resumed");
    let ckpt = dir.join("whole2/cemented.ckpt");
    let o = run(&scene, &resumed, 2, &["--restart", ckpt.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!((json(&resumed.join("summary.json"))["curve"].clone(), final_state(&resumed)), finals[1]);
    std::fs::remove_dir_all(&dir).ok();
}

//! `cemdem tradeoff SCENE --out DIR`: every setting runs, the JSON has the reference and a row
//! per setting with its time and errors, the Markdown and the Pareto plot are written; the
//! reference has zero error against itself; the settings after it have a step budget; the unit
//! notes are printed once; `cemdem figure` redraws the study; a scene without `--out` exits 2.

mod common;
use common::{cemdem, root, tmpdir, GLASS};

const SCENE: &str = r#"
[scene]
name = "tradeoff-test"
seed = 1
MATERIAL
[pack]
particles = 160
radius_min = 1.0e-4
radius_max = 1.5e-4
initial_fraction = 0.35
[damping]
local = 0.7
[loading]
unbalanced_force = 0.01
[[stage]]
kind = "compact"
pressure = "20 MPa"
[[stage]]
kind = "cement"
bulk_modulus = "6.8 GPa"
shear_modulus = "2.0 GPa"
volume_fraction = 0.1
strength = { criterion = "strength_triple", tensile_strength = "60 MPa", compressive_strength = "100 MPa", shear_strength = "35 MPa" }
[[stage]]
kind = "probe"
modes = ["isotropic", "shear"]
[[stage]]
kind = "compact"
pressure = "30 MPa"
"#;

#[test]
fn a_scene_tradeoff_writes_every_setting_with_its_time_and_errors() {
    let dir = tmpdir("tradeoff");
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, SCENE.replace("MATERIAL\n", GLASS)).unwrap();
    let out = dir.join("out");
    let o = cemdem()
        .env("CEMDEM_TABLE_DIR", root().join("target/tables"))
        .arg("tradeoff")
        .arg(&scene)
        .arg("--out")
        .arg(&out)
        .args(["--threads", "2", "--quiet"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    // the scene's unit conversions are reported once, not again for each of its runs
    assert_eq!(err.matches("units read as").count(), 1, "{err}");
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("tradeoff.json")).unwrap()).unwrap();
    let rows = doc["rows"].as_array().unwrap();
    let names: Vec<&str> = rows.iter().map(|r| r["setting"]["name"].as_str().unwrap()).collect();
    for want in
        ["reference", "table-r1", "table-r2", "fit", "punch", "safety-half", "particles-half", "seed-2", "seed-3"]
    {
        assert!(names.contains(&want), "{want} missing from {names:?}");
    }
    assert_eq!(doc["reference"]["setting"]["fidelity"], "exact");
    for k in ["bulk_modulus", "shear_modulus", "porosity_at_max_pressure"] {
        assert_eq!(doc["reference"]["errors"][k], 0.0, "{k}");
    }
    for r in rows.iter().filter(|r| r.get("failed").is_none()) {
        assert!(r["seconds"].as_f64().unwrap() > 0.0);
        let e = r["errors"]["bulk_modulus"].as_f64().unwrap();
        assert!(e.is_finite() && e >= 0.0);
    }
    // the settings after the reference run with a step budget (the reference's longest stage
    // scaled), written into their scenes; the reference with the scene's own
    assert!(doc["reference"]["setting"]["step_budget"].is_null());
    for r in &rows[1..] {
        let budget = r["setting"]["step_budget"].as_u64().unwrap();
        let name = r["setting"]["name"].as_str().unwrap();
        let text = std::fs::read_to_string(out.join("runs").join(format!("{name}.toml"))).unwrap();
        let line = format!("max_steps_per_stage = {}", budget.min(2_000_000));
        assert!(budget >= 1000 && text.contains(&line), "{name}: {line} not in\n{text}");
    }
    // the scatter is the larger change of the two seed rows, per output
    let seed_rows: Vec<_> =
        rows.iter().filter(|r| r["setting"]["name"].as_str().unwrap().starts_with("seed-")).collect();
    assert_eq!(seed_rows.len(), 2);
    assert_ne!(seed_rows[0]["setting"]["seed"], seed_rows[1]["setting"]["seed"]);
    for k in ["bulk_modulus", "porosity_at_max_pressure"] {
        let largest = seed_rows.iter().map(|r| r["errors"][k].as_f64().unwrap()).fold(0.0, f64::max);
        assert_eq!(doc["scatter"][k].as_f64(), Some(largest), "{k}");
    }
    // the punch bound neglects the cement's compliance: stiffer than exact by far
    let punch = rows.iter().find(|r| r["setting"]["name"] == "punch").unwrap();
    let table = rows.iter().find(|r| r["setting"]["name"] == "table-r1").unwrap();
    assert!(punch["errors"]["bulk_modulus"].as_f64().unwrap() > table["errors"]["bulk_modulus"].as_f64().unwrap());
    assert!(std::fs::read_to_string(out.join("tradeoff.md")).unwrap().contains("| table-r1 |"));
    assert!(out.join("tradeoff.png").metadata().unwrap().len() > 5_000);
    // `cemdem figure` redraws a study's table and plot from its JSON
    let md = std::fs::read_to_string(out.join("tradeoff.md")).unwrap();
    std::fs::remove_file(out.join("tradeoff.png")).unwrap();
    std::fs::remove_file(out.join("tradeoff.md")).unwrap();
    let o = cemdem().arg("figure").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("tradeoff.png").metadata().unwrap().len() > 5_000);
    assert_eq!(std::fs::read_to_string(out.join("tradeoff.md")).unwrap(), md);
    // a scene needs --out
    let o = cemdem().arg("tradeoff").arg(&scene).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
}

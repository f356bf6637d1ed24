//! Runs at the extremes of their parameters complete stably or stop early with a diagnosis
//! that names the cause and the setting — never garbage (every curve and moduli number finite),
//! never a hang (each run under `timeout`): cement from 1e-4 to 10 times the grain's shear
//! modulus, νc = 0.499, a trace and all of the pore space of cement, 500 MPa; a pressure no
//! grain survives and a time step too large are stopped with their reason.

mod common;
use common::{cemdem, root, tmpdir, GLASS};

const BASE: &str = r#"
[scene]
name = "extreme"
seed = 1
MATERIAL
[pack]
particles = 100
radius_min = 1.0e-4
radius_max = 1.5e-4
initial_fraction = 0.35
[time]
safety = SAFETY
[damping]
local = 0.7
[loading]
unbalanced_force = 0.01
[[stage]]
kind = "compact"
pressure = "20 MPa"
[[stage]]
kind = "cement"
shear_modulus = "GC"
poisson = NUC
volume_fraction = VF
strength = { criterion = "strength_triple", tensile_strength = "60 MPa", compressive_strength = "100 MPa", shear_strength = "35 MPa" }
[[stage]]
kind = "probe"
modes = ["isotropic", "shear"]
[[stage]]
kind = "compact"
pressure = "PMAX"
"#;

/// The head of a scene of 100 glass beads (0.2–0.3 mm) from a random loose pack, with
/// Cundall's local damping: `[scene]`, `[material]`, `[pack]`, `[damping]`.
fn small_glass_pack(name: &str) -> String {
    format!(
        r#"
[scene]
name = "{name}"
seed = 1
{GLASS}
[pack]
particles = 100
radius_min = 1.0e-4
radius_max = 1.5e-4
initial_fraction = 0.35
[damping]
local = 0.7"#
    )
}

fn finite_numbers(v: &serde_json::Value, path: &str) {
    match v {
        serde_json::Value::Number(n) => assert!(n.as_f64().unwrap().is_finite(), "{path}"),
        serde_json::Value::Array(a) => {
            a.iter().enumerate().for_each(|(i, x)| finite_numbers(x, &format!("{path}[{i}]")))
        }
        serde_json::Value::Object(o) => o.iter().for_each(|(k, x)| finite_numbers(x, &format!("{path}.{k}"))),
        _ => {}
    }
}

/// `cemdem run SCENE --out OUT --threads 2 ARGS…` under `timeout 300` (exit 124: it hung),
/// with the repository's table cache.
fn run_scene(scene: &std::path::Path, out: &std::path::Path, args: &[&str]) -> std::process::Output {
    std::process::Command::new("timeout")
        .arg("300")
        .arg(cemdem().get_program())
        .env("CEMDEM_TABLE_DIR", root().join("target/tables"))
        .arg("run")
        .arg(scene)
        .arg("--out")
        .arg(out)
        .args(["--threads", "2"])
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn extreme_runs_complete_or_stop_with_a_diagnosis() {
    let dir = tmpdir("extremes");
    // (name, Gc, νc, volume fraction, final pressure, safety, expected diagnosis or None)
    let cases = [
        ("soft-cement", "2.62 MPa", "0.3", "0.1", "100 MPa", "0.15", None),
        ("stiff-cement", "262 GPa", "0.3", "0.1", "100 MPa", "0.15", None),
        ("incompressible-cement", "2 GPa", "0.499", "0.1", "100 MPa", "0.15", None),
        ("trace-of-cement", "2 GPa", "0.3", "1e-4", "100 MPa", "0.15", None),
        ("500-MPa", "2 GPa", "0.3", "0.1", "500 MPa", "0.15", None),
        ("all-the-pores", "2 GPa", "0.3", "1.0", "100 MPa", "0.15", Some("too much cement")),
        ("crushing-pressure", "2 GPa", "0.3", "0.1", "50 GPa", "0.15", Some("overlap")),
        ("time-step-too-large", "2 GPa", "0.3", "0.1", "100 MPa", "0.9", Some("time.safety")),
    ];
    for (name, gc, nuc, vf, pmax, safety, expected) in cases {
        let text = BASE
            .replace("MATERIAL\n", GLASS)
            .replace("\"GC\"", &format!("\"{gc}\""))
            .replace("NUC", nuc)
            .replace("VF", vf)
            .replace("\"PMAX\"", &format!("\"{pmax}\""))
            .replace("SAFETY", safety);
        let scene = dir.join(format!("{name}.toml"));
        std::fs::write(&scene, text).unwrap();
        let out = dir.join(name);
        let o = run_scene(&scene, &out, &["--quiet"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_ne!(o.status.code(), Some(124), "{name}: hung");
        match expected {
            None => {
                assert!(o.status.success(), "{name}: {err}");
                let doc: serde_json::Value =
                    serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
                finite_numbers(&doc["curve"], &format!("{name}.curve"));
                finite_numbers(&doc["moduli"], &format!("{name}.moduli"));
                let last = doc["curve"].as_array().unwrap().last().unwrap()["pressure"].as_f64().unwrap();
                let target = if pmax == "500 MPa" { 500e6 } else { 100e6 };
                assert!((last / target - 1.0).abs() < 0.02, "{name}: ended at {last:e} Pa");
            }
            Some(why) => {
                assert_eq!(o.status.code(), Some(1), "{name}: {err}");
                assert!(err.contains(why), "{name}: expected '{why}' in: {err}");
                // summary.json means a finished run; what it finished is in partial_summary.json
                assert!(!out.join("summary.json").exists(), "{name}: a failed run wrote a summary");
                let doc: serde_json::Value =
                    serde_json::from_slice(&std::fs::read(out.join("partial_summary.json")).unwrap()).unwrap();
                finite_numbers(&doc, name);
                assert_eq!(doc["status"], "stopped", "{name}");
                let stopped = &doc["stopped"];
                assert!(stopped["reason"].as_str().unwrap().contains(why), "{name}: {stopped}");
                assert_eq!(stopped["cause"], if why == "too much cement" { "cement" } else { "unstable" }, "{name}");
                // an unstable pack is not measured where it stopped
                assert_eq!(stopped["state"].is_null(), stopped["cause"] == "unstable", "{name}: {stopped}");
                // the curve holds the compact stages finished before the one that stopped, each
                // at its target (1%): nothing of the failing stage's state
                let stage = stopped["stage"].as_u64().unwrap() as usize;
                // stages 1–3: compact to 20 MPa, cement, probe (no curve point)
                let targets: Vec<f64> =
                    [20e6, f64::NAN, f64::NAN][..stage - 1].iter().copied().filter(|p| !p.is_nan()).collect();
                let curve = doc["curve"].as_array().unwrap();
                assert_eq!(curve.len(), targets.len(), "{name}: stopped in stage {stage}");
                for (point, target) in curve.iter().zip(&targets) {
                    let p = point["pressure"].as_f64().unwrap();
                    assert!((p / target - 1.0).abs() < 0.01, "{name}: {p:e} Pa for {target:e}");
                }
                let expected_stage = match why {
                    "too much cement" => 2,
                    "overlap" => 4,
                    _ => stage, // a step too large may show in any stage
                };
                assert_eq!(stage, expected_stage, "{name}: {stopped}");
                if !curve.is_empty() {
                    // the finished stages' figure, from the partial summary
                    let o = cemdem().arg("figure").arg(&out).output().unwrap();
                    assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
                    assert!(out.join("porosity_vs_pressure.png").is_file(), "{name}");
                }
            }
        }
    }
}

/// Grains ten times weaker than glass crush into fragments whose fines (the 52.8% of each
/// broken grain that no fragment keeps: solid, no load, no room) soon exceed the pore space
/// the grains leave. Past that point the porosity counting them as solid would be negative:
/// the run stops there (exit 1, cause `crushing`), naming the settings to change, and every
/// porosity it reports is positive. (Without the check this scene ran to 100 MPa and reported
/// a porosity of −0.85.)
#[test]
fn grains_too_weak_stop_when_their_fines_fill_the_pores() {
    let dir = tmpdir("weak-grains");
    let head = small_glass_pack("weak-grains");
    let text = format!(
        r#"{head}
[loading]
unbalanced_force = 0.01
[crushing]
weibull_modulus = 5.0
characteristic_strength = "0.254 GPa"
reference_diameter = "0.25 mm"
min_radius = "0.05 mm"
[[stage]]
kind = "compact"
pressure = "1 MPa"
[[stage]]
kind = "compact"
pressure = "20 MPa"
[[stage]]
kind = "compact"
pressure = "100 MPa"
"#
    );
    let scene = dir.join("weak.toml");
    std::fs::write(&scene, text).unwrap();
    let out = dir.join("out");
    let o = run_scene(&scene, &out, &["--quiet"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("fines") && err.contains("crushing.characteristic_strength"), "{err}");
    assert!(!out.join("summary.json").exists());
    let doc: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("partial_summary.json")).unwrap()).unwrap();
    finite_numbers(&doc, "weak-grains");
    assert_eq!(doc["stopped"]["cause"], "crushing", "{}", doc["stopped"]);
    for point in doc["curve"].as_array().unwrap() {
        assert!(point["porosity"].as_f64().unwrap() > 0.0, "{point}");
    }
}

/// Strong viscous damping lowers the stable time step: at the default `time.safety` (0.15 of
/// the Rayleigh time) a 300-grain glass pack with restitution 0.1 blew up on its way to
/// 100 MPa (bisected: stable only up to 0.089; README "Engine"). The step now carries the
/// damping's factor (`engine::contact::damping::time_step_factor`), says so, and the runs
/// complete, each stage at its target.
#[test]
fn strongly_damped_packs_run_stably_at_the_default_safety() {
    let dir = tmpdir("low-restitution");
    let shipped = std::fs::read_to_string(root().join("scenarios/hydrostatic-uncemented.toml")).unwrap();
    for e in ["0.1", "0.001"] {
        let text = shipped.replacen("restitution = 0.5 ", &format!("restitution = {e} "), 1);
        assert_ne!(text, shipped, "the shipped scene's restitution line changed");
        let scene = dir.join(format!("e{e}.toml"));
        std::fs::write(&scene, text).unwrap();
        let out = dir.join(format!("e{e}"));
        let o = run_scene(&scene, &out, &["--particles", "300"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "e = {e}: {err}");
        assert!(err.contains("stable-step factor"), "e = {e}: {err}");
        let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
        finite_numbers(&doc["curve"], &format!("e{e}.curve"));
        let last = doc["curve"].as_array().unwrap().last().unwrap()["pressure"].as_f64().unwrap();
        assert!((last / 100e6 - 1.0).abs() < 0.01, "e = {e}: ended at {last:e} Pa");
    }
}

/// A low target settles at the default gain: the pack's stiffness falls more slowly than its
/// pressure, so a fixed relative gain corrects harder the lower the target, and at 30 kPa the
/// default (500/s per unit relative error) used to over-correct at nearly every check — a
/// 100-grain pack crossed its target at 97% of its checks and stopped as an overshooting servo.
/// The servo now holds its gain to what the pack's stiffness allows
/// (`StressServo::limited_by_stiffness`). A stage that runs out of steps stops with its state in
/// `partial_summary.json`, as the message gives it; a negative gain is refused.
#[test]
fn a_low_target_settles_at_the_default_gain_held_by_the_packs_stiffness() {
    let dir = tmpdir("low-target");
    let scene_with = |stage_keys: &str| {
        format!(
            r#"{}
[[stage]]
kind = "compact"
pressure = "30 kPa"
{stage_keys}
"#,
            small_glass_pack("low-target")
        )
    };
    let run = |name: &str, stage_keys: &str| {
        let scene = dir.join(format!("{name}.toml"));
        std::fs::write(&scene, scene_with(stage_keys)).unwrap();
        let out = dir.join(name);
        let o = run_scene(&scene, &out, &["--quiet"]);
        (o, out)
    };
    let (o, out) = run("default-gain", "max_steps = 400000");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let p = doc["curve"][0]["pressure"].as_f64().unwrap();
    assert!((p / 30e3 - 1.0).abs() < 0.01, "ended at {p:e} Pa");
    // the curve point says how low the stiffness held the gain
    let held = doc["curve"][0]["servo_gain_held"].as_f64().unwrap_or(f64::NAN);
    assert!(held > 0.0 && held < 500.0, "servo_gain_held {}", doc["curve"][0]);

    let (o, out) = run("out-of-steps", "max_steps = 2000");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("did not reach equilibrium within 2000 steps"), "{err}");
    let doc: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("partial_summary.json")).unwrap()).unwrap();
    assert_eq!(doc["stopped"]["cause"], "not_equilibrated", "{}", doc["stopped"]);
    // the pack where it stopped, as the message gives it (the curve holds finished stages only)
    let at_stop = &doc["stopped"]["state"];
    assert_eq!((at_stop["stage"].as_u64(), at_stop["equilibrated"].as_bool()), (Some(1), Some(false)), "{at_stop}");
    assert_eq!(at_stop["steps"], doc["stopped"]["step"], "{at_stop}");
    let pressure = at_stop["pressure"].as_f64().unwrap();
    assert!(err.contains(&format!("pressure {pressure:.4e} Pa")), "{pressure} Pa at the stop: {err}");

    let (o, out) = run("negative-gain", "servo_gain = -100");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("stage[1].servo_gain"), "{err}");
    assert!(!out.exists(), "a refused scene wrote {out:?}");
}

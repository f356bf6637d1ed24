//! Strain stages: an oedometric and a triaxial test strain their axis as asked, hold their
//! lateral condition, and record the stress–strain path a test is read by, consistent with the
//! cell and the porosity and continued bit for bit from a mid-stage checkpoint.

mod common;

use common::Grab;
use scenarios::runner::{self, RunOptions, StrainPath};
use scenarios::{checkpoint, Overrides, Scene};

/// The stages, after the scene's head (`common::glass_beads`).
const STAGES: &str = r#"
[[stage]]
kind = "compact"
pressure = 10e6
[[stage]]
kind = "strain"
axis = "z"
strain = -0.004
rate = 5.0
lateral = "oedometric"
[[stage]]
kind = "strain"
axis = "x"
strain = -0.006
rate = 5.0
lateral = "triaxial"
[output]
frame_interval = 100000
"#;

fn scene_text() -> String {
    common::glass_beads("strain-paths", 3, 200) + STAGES
}

fn check_path(path: &StrainPath, target: f64, axis: usize, start_porosity: f64, end: &scenarios::CurvePoint) {
    let pts = &path.points;
    assert!(pts.len() > runner::STRAIN_PATH_POINTS / 2, "{} points", pts.len());
    // sampled in order of strain, and ending at the target (within a servo check's increment)
    assert!(pts.windows(2).all(|w| w[1].axial_strain.abs() >= w[0].axial_strain.abs()));
    assert!(pts[0].axial_strain.abs() < 0.02 * target.abs(), "{}", pts[0].axial_strain);
    let last = pts.last().unwrap();
    assert!(last.axial_strain.abs() >= target.abs() && last.axial_strain.abs() < 1.02 * target.abs());
    // the last point is the stage's end: the curve point's state
    assert_eq!(last.step, end.steps);
    assert_eq!(last.stress, [end.stress[0][0], end.stress[1][1], end.stress[2][2]]);
    assert_eq!(last.porosity, end.porosity);
    for p in pts {
        // the cell's volume change against the porosity's: the grains' volume is fixed, so
        // (1 − φ0)/(1 − φ) = V/V0
        let from_porosity = (1.0 - start_porosity) / (1.0 - p.porosity) - 1.0;
        let v = p.volumetric_strain.expect("recorded from the stage's start");
        assert!((v - from_porosity).abs() < 1e-12, "{v} vs {from_porosity}");
        let lateral = (p.stress.iter().sum::<f64>() - p.stress[axis]) / 2.0;
        assert!((p.deviatoric_stress - (p.stress[axis] - lateral)).abs() <= 1e-9 * p.pressure.abs());
    }
}

#[test]
fn strain_stages_record_their_stress_strain_path() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::from_toml(&scene_text(), "strain-paths").unwrap();
    let options = RunOptions {
        checkpoint_dir: Some(dir.path().to_path_buf()),
        checkpoint_every: Some(200),
        ..Default::default()
    };
    // the checkpoint written last (every 10 servo checks) before the 200th check of stage 3,
    // when part of its path is sampled
    let mut grab = Grab::new(dir.path().to_path_buf(), 3, 200);
    let whole = runner::run(&scene, Overrides::default(), &options, &mut grab).unwrap();
    let [compacted, oedometric, triaxial] = &whole.curve[..] else { panic!("three stage ends: {:?}", whole.curve) };
    let [oedo, tri] = &whole.strain_paths[..] else { panic!("two paths") };
    assert_eq!((oedo.stage, oedo.axis.as_str(), oedo.lateral.as_str()), (2, "z", "oedometric"));
    assert_eq!((tri.stage, tri.axis.as_str(), tri.lateral.as_str()), (3, "x", "triaxial"));
    check_path(oedo, -0.004, 2, compacted.porosity, oedometric);
    check_path(tri, -0.006, 0, oedometric.porosity, triaxial);
    // the servo strains the axis at a constant rate of its length, L = L0 e^{−rate t}: the
    // stage takes ln(1/(1 − 0.004))/rate of time, and up to two servo checks' steps (20 each)
    // more: the servo sets its rate at the stage's first check, and the stage ends at the
    // first check past its strain
    let steps = (oedometric.steps - compacted.steps) as f64;
    let by_rate = -(1.0f64 - 0.004).ln() / 5.0 / whole.time_step;
    assert!(steps >= by_rate && steps <= by_rate + 40.0, "{steps} steps, {by_rate} by the rate");
    // the inertial number ε̇ d √(ρ/p) at the start: radii uniform in 0.1–0.15 mm, so d ≈ 0.25 mm
    // (within the sample's scatter), at the pressure the compaction left; quasi-static
    let by_hand = 5.0 * 2.5e-4 * (2500.0 / compacted.pressure).sqrt();
    let i = oedo.inertial_number.unwrap();
    assert!((i / by_hand - 1.0).abs() < 0.05 && i < 1e-3, "{i} vs {by_hand}");
    // oedometric: the sides do not move, so the volume changes as the axis does
    for p in &oedo.points {
        assert!((p.volumetric_strain.unwrap() - p.axial_strain).abs() < 1e-12, "{p:?}");
    }
    // shortening a confined pack loads its axis: q grows by more than the start's anisotropy
    let q = |p: &StrainPath, k: usize| p.points[k].deviatoric_stress;
    assert!(q(oedo, oedo.points.len() - 1) > q(oedo, 0) + 0.1 * compacted.pressure);
    assert!(q(tri, tri.points.len() - 1) > q(tri, 0) + 0.1 * compacted.pressure);
    // triaxial: each side is servoed to the mean lateral stress the stage started at (the
    // oedometric stage left them unequal) and, once there, held within the scene's stress
    // tolerance (`loading.pressure_tolerance`, 1%)
    let start = &oedometric.stress;
    let held = (start[1][1] + start[2][2]) / 2.0;
    let band = scene.loading.pressure_tolerance;
    for p in &tri.points[tri.points.len() / 10..] {
        for side in [p.stress[1], p.stress[2]] {
            assert!((side / held - 1.0).abs() < band, "lateral {side} against {held}");
        }
    }
    // a restart in the middle of the triaxial stage records the same path, to the bit
    let mid = checkpoint::read(grab.copied.as_ref().unwrap()).unwrap();
    assert_eq!(mid.state.stage, 2, "taken during stage 3");
    let sampled = mid.state.progress.as_ref().expect("in the middle of the stage").path.len();
    assert!(sampled > 1 && sampled < tri.points.len() / 2, "with part of the path: {sampled} points");
    let again = tempfile::tempdir().unwrap();
    let options = RunOptions { checkpoint_dir: Some(again.path().to_path_buf()), ..Default::default() };
    let resumed = runner::resume(&scene, mid, &options, &mut engine::observer::NullObserver).unwrap();
    assert_eq!(whole.strain_paths, resumed.strain_paths);
    assert_eq!(whole.curve, resumed.curve);
}

/// A strain stage whose strain needs more steps than its budget stops at its start, saying
/// how many it needs and what to change, instead of running the budget out first.
#[test]
fn a_strain_beyond_the_step_budget_stops_at_the_stages_start() {
    let text = scene_text()
        .replace("[material]", "[loading]\nmax_steps_per_stage = 20000\n[material]")
        .replace("pressure = 10e6", "pressure = 10e6\nmax_steps = 300000");
    let scene = Scene::from_toml(&text, "strain-budget").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let options = RunOptions { checkpoint_dir: Some(dir.path().to_path_buf()), ..Default::default() };
    let stopped =
        runner::run_or_stop(&scene, Overrides::default(), &options, &mut engine::observer::NullObserver).unwrap_err();
    let message = stopped.error.to_string();
    assert!(matches!(stopped.error, runner::RunError::StageCannotFinish { stage: 2, kind: "strain", .. }), "{message}");
    assert_eq!(stopped.error.cause(), "not_equilibrated");
    assert!(message.contains("at its start") && message.contains("loading.max_steps_per_stage = 20000"), "{message}");
    // the estimate: ln(1/(1 − 0.004))/rate over the time step (the servo strains the axis at
    // a constant rate of its length; checked against the run in the test above)
    let needed: f64 = message.split("needs ≈ ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    let completed = stopped.completed.as_ref().unwrap();
    let compacted = &completed.curve[0];
    assert_eq!(stopped.step, compacted.steps, "no step of the strain stage was run");
    let dt = completed.time_step;
    let by_hand = -(1.0f64 - 0.004).ln() / 5.0 / dt;
    assert!((needed / by_hand - 1.0).abs() < 1e-3, "{needed} vs {by_hand}");
}

/// Stretching a pack until it comes apart leaves a gas: a relax stage after it (holding the
/// stress, or the cell) stops at its start saying so — before, holding the stress divided by a
/// zero target and the cell became NaN, and either hold ran its whole step budget out.
#[test]
fn a_relax_stage_on_a_gas_stops_at_its_start() {
    for hold in ["stress", "strain"] {
        let text = scene_text().split("[[stage]]\nkind = \"strain\"").next().unwrap().to_string()
            + "[[stage]]\nkind = \"strain\"\naxis = \"x\"\nstrain = 0.02\nrate = 50.0\nlateral = \"oedometric\"\n"
            + &format!("[[stage]]\nkind = \"relax\"\nhold = \"{hold}\"\n");
        let scene = Scene::from_toml(&text, "stretched-apart").unwrap();
        let dir = tempfile::tempdir().unwrap();
        let options = RunOptions { checkpoint_dir: Some(dir.path().to_path_buf()), ..Default::default() };
        let stopped = runner::run_or_stop(&scene, Overrides::default(), &options, &mut engine::observer::NullObserver)
            .unwrap_err();
        let message = stopped.error.to_string();
        assert!(
            matches!(stopped.error, runner::RunError::StageCannotFinish { stage: 3, kind: "relax", .. }),
            "{message}"
        );
        assert!(message.contains("a gas") && message.contains("compact it to a target first"), "{message}");
        assert_eq!(message.contains("no stress to hold"), hold == "stress", "{message}");
        let completed = stopped.completed.as_ref().unwrap();
        let stretched = completed.curve.last().unwrap();
        assert_eq!(stretched.kind, "strain");
        assert!(stretched.coordination < 1.0 && stretched.pressure < 1e-6 * 10e6, "{stretched:?}");
        assert_eq!(stopped.step, stretched.steps, "no step of the relax stage was run");
    }
}

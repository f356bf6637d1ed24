//! `cemdem run --restart` contracts: a run continued from a checkpoint is bit-identical to
//! one that never stopped (1 and 2 threads); bad checkpoints and staged-scene mistakes exit 2
//! naming the reason, with nothing written.

use std::path::{Path, PathBuf};

mod common;
use common::{assert_bad_scenes_exit_2, cemdem, json, run_scene, shipped_head, tmpdir};

/// The shipped hydrostatic scene cut to 1, 2, 5 MPa, a checkpoint stage, then 10 and 20 MPa.
fn staged_scene(dir: &Path) -> PathBuf {
    let head = shipped_head("hydrostatic-uncemented");
    let stages =
        "[[stage]]\nkind = \"compact\"\npressure = 1e6\n\n[[stage]]\nkind = \"compact\"\npressure = \"2 MPa\"\n\n\
[[stage]]\nkind = \"compact\"\npressure = 5e6\n\n[[stage]]\nkind = \"checkpoint\"\nfile = \"after_3.ckpt\"\n\n\
[[stage]]\nkind = \"compact\"\npressure = 10e6\n\n[[stage]]\nkind = \"compact\"\npressure = 20e6\n\n\
[output]\nframe_interval = 3000\n";
    let path = dir.join("staged.toml");
    std::fs::write(&path, format!("{head}{stages}")).unwrap();
    path
}

fn run(scene: &Path, out: &Path, threads: usize, extra: &[&str]) -> std::process::Output {
    run_scene(scene, out, 300, threads, extra)
}

/// The staged scene in `dir` and the directory of its finished run (2 threads).
fn finished_staged_run(dir: &Path) -> (PathBuf, PathBuf) {
    let scene = staged_scene(dir);
    let whole = dir.join("whole");
    let o = run(&scene, &whole, 2, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    (scene, whole)
}

/// Vectors as the bits of their components.
type Bits = Vec<[u64; 3]>;

/// Positions, velocities, spins, step and time of the run's final checkpoint, as bits.
fn final_state(dir: &Path) -> (Bits, Bits, Bits, u64, u64) {
    let c = scenarios::checkpoint::read(&dir.join("checkpoint.ckpt")).unwrap();
    let p = &c.state.sim.particles;
    let bits = |v: &[glam::DVec3]| v.iter().map(|x| x.to_array().map(f64::to_bits)).collect::<Vec<_>>();
    (
        bits(&p.position),
        bits(&p.velocity),
        bits(&p.angular_velocity),
        c.state.sim.step_count,
        c.state.sim.time.to_bits(),
    )
}

#[test]
fn a_restarted_run_is_bit_identical_to_an_uninterrupted_one() {
    let dir = tmpdir("restart");
    let scene = staged_scene(&dir);
    let mut finals = Vec::new();
    for threads in [1, 2] {
        let whole = dir.join(format!("whole{threads}"));
        let o = run(&scene, &whole, threads, &[]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(whole.join("after_3.ckpt").exists());
        let resumed = dir.join(format!("resumed{threads}"));
        let ckpt = whole.join("after_3.ckpt");
        let o = run(&scene, &resumed, threads, &["--restart", ckpt.to_str().unwrap()]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let (a, b) = (json(&whole.join("summary.json")), json(&resumed.join("summary.json")));
        assert_eq!(a["curve"].as_array().unwrap().len(), 5);
        // the whole curve, the stages before the checkpoint included, to the bit (JSON floats
        // round-trip exactly)
        assert_eq!(a["curve"], b["curve"], "threads {threads}");
        assert_eq!(b["restarted_from"]["step"], a["curve"][2]["steps"]);
        assert_eq!(final_state(&whole), final_state(&resumed), "threads {threads}");
        finals.push(final_state(&whole));
    }
    assert_eq!(finals[0], finals[1], "1 and 2 threads");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_checkpoints_exit_2_with_the_reason() {
    let dir = tmpdir("badckpt");
    let (scene, whole) = finished_staged_run(&dir);
    let good = std::fs::read(whole.join("after_3.ckpt")).unwrap();
    let mut flipped = good.clone();
    let k = flipped.len() / 2;
    flipped[k] ^= 0x10;
    let mut version = good.clone();
    version[8] = 99;
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("flipped", flipped, "checksum"),
        ("truncated", good[..good.len() * 2 / 3].to_vec(), "truncated"),
        ("version", version, "format version 99"),
        ("text", b"hello, not a checkpoint\n".to_vec(), "not a cemdem checkpoint"),
        ("empty", Vec::new(), "not a cemdem checkpoint"),
    ];
    for (name, bytes, reason) in cases {
        let path = dir.join(format!("{name}.ckpt"));
        std::fs::write(&path, bytes).unwrap();
        let out = dir.join(format!("out_{name}"));
        let o = run(&scene, &out, 1, &["--restart", path.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(reason) && err.contains(&format!("{name}.ckpt")), "{name}: {err}");
        assert!(!out.exists(), "{name}: nothing may be written");
    }
    // a checkpoint of another scene — one of the stages its run had begun differs — or of
    // other overrides
    let other = dir.join("other.toml");
    let text = std::fs::read_to_string(&scene).unwrap();
    assert!(text.contains("pressure = \"2 MPa\""));
    std::fs::write(&other, text.replace("pressure = \"2 MPa\"", "pressure = \"3 MPa\"")).unwrap();
    let ckpt = whole.join("after_3.ckpt");
    let o = run(&other, &dir.join("out_other"), 1, &["--restart", ckpt.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("another scene") && err.contains("stages[1]"), "{err}");
    assert!(err.contains("only the stages from 5 on may change"), "{err}");
    assert!(!dir.join("out_other").exists(), "a refused restart wrote its output");
    let o = cemdem()
        .arg("run")
        .arg(&scene)
        .arg("--out")
        .arg(dir.join("out_n"))
        .args(["--particles", "400", "--quiet", "--restart"])
        .arg(&ckpt)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("overrides"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The stages a checkpoint's run had not begun may change (a stopped run restarted with the
/// setting its diagnosis names, a finished run given more stages): the restart goes on with the
/// new scene's stages, says so, and equals a fresh run of the new scene bit for bit — the
/// state at the checkpoint is what the new scene's run reaches there too.
#[test]
fn a_restart_goes_on_with_changed_stages_its_run_had_not_begun() {
    let dir = tmpdir("restart-changed");
    let (scene, whole) = finished_staged_run(&dir);
    // stage 5 changed, a stage 7 added (the checkpoint was made after stage 4)
    let text = std::fs::read_to_string(&scene).unwrap();
    let changed = text
        .replace("pressure = 10e6", "pressure = 12e6")
        .replace("\n[output]", "\n[[stage]]\nkind = \"compact\"\npressure = 30e6\nservo_gain = 100\n\n[output]");
    assert!(changed.contains("12e6") && changed.contains("30e6"));
    let other = dir.join("changed.toml");
    std::fs::write(&other, changed).unwrap();
    let ckpt = whole.join("after_3.ckpt");
    let restarted = dir.join("restarted");
    // asked for: without --allow-changed-stages it is another scene (exit 2, nothing written)
    let o = run(&other, &restarted, 2, &["--restart", ckpt.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("another scene") && err.contains("stages[4].") && err.contains("--allow-changed-stages"),
        "{err}"
    );
    assert!(!restarted.exists(), "a refused restart wrote its output");
    let o = run(&other, &restarted, 2, &["--restart", ckpt.to_str().unwrap(), "--allow-changed-stages"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("differs from the checkpoint's from stage 5 on"), "{err}");
    let fresh = dir.join("fresh");
    let o = run(&other, &fresh, 1, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (a, b) = (json(&restarted.join("summary.json")), json(&fresh.join("summary.json")));
    assert_eq!(a["curve"], b["curve"]);
    let targets: Vec<f64> =
        a["curve"].as_array().unwrap().iter().map(|p| p["target_pressure"].as_f64().unwrap()).collect();
    assert_eq!(targets, [1e6, 2e6, 5e6, 12e6, 20e6, 30e6]);
    assert_eq!(final_state(&restarted), final_state(&fresh));
    // a restart writes its own checkpoint as it starts (one that stops before its first stage
    // end can be restarted from its own directory): a finished run restarted with nothing left
    // to run still leaves one, of the state it was given
    let again = dir.join("again");
    let o = run(&scene, &again, 1, &["--restart", whole.join("checkpoint.ckpt").to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(final_state(&again), final_state(&whole));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn staged_scene_mistakes_exit_2_naming_the_stage_key() {
    let dir = tmpdir("badstage");
    let base = std::fs::read_to_string(staged_scene(&dir)).unwrap();
    let cases = [
        ("kind = \"compact\"\npressure = 5e6", "kind = \"compress\"\npressure = 5e6", "stage[3].kind"),
        ("pressure = 5e6", "", "stage[3].pressure"),
        ("pressure = 5e6", "pressure = -5e6", "stage[3].pressure"),
        ("pressure = 5e6", "pressure = 5e6\nholdd = 1", "stage[3].holdd"),
        ("kind = \"compact\"\npressure = 1e6", "kind = \"relax\"", "stage[1].kind"),
    ];
    assert_bad_scenes_exit_2(&dir, &base, &cases, |scene, out| run(scene, out, 1, &[]));
    std::fs::remove_dir_all(&dir).ok();
}

/// Ctrl-C (SIGINT) stops a run at its next servo check with a checkpoint of that state: exit
/// 130, `partial_summary.json` with the cause `interrupted` and no `summary.json`; restarted
/// from that checkpoint, the run ends bit-identical to one never interrupted (the interrupt
/// lands mid-stage, wherever the machine's speed puts it).
#[test]
fn an_interrupted_run_stops_with_a_checkpoint_and_restarts_bit_identical() {
    let dir = tmpdir("interrupt");
    let scene = staged_scene(&dir);
    let args = |out: &Path| {
        let mut c = cemdem();
        c.arg("run").arg(&scene).arg("--out").arg(out).args(["--particles", "2000", "--threads", "2", "--quiet"]);
        c
    };
    let whole = dir.join("whole");
    let o = args(&whole).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cut = dir.join("cut");
    let child = args(&cut).stderr(std::process::Stdio::piped()).spawn().unwrap();
    // the handler is installed before the trajectory is created
    let started = std::time::Instant::now();
    while !cut.join("trajectory.mcap").exists() {
        assert!(started.elapsed().as_secs() < 60, "the run did not start");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    std::thread::sleep(std::time::Duration::from_millis(500));
    let kill = std::process::Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(kill.success());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(err.contains("--restart") && err.contains("checkpoint.ckpt"), "{err}");
    assert!(!cut.join("summary.json").exists());
    let partial = json(&cut.join("partial_summary.json"));
    assert_eq!(
        (partial["status"].as_str(), partial["stopped"]["cause"].as_str()),
        (Some("stopped"), Some("interrupted"))
    );
    let stage = partial["stopped"]["stage"].as_u64().unwrap() as usize;
    assert!(stage < 6, "interrupted in stage {stage}: the run had ended");
    let resumed = dir.join("resumed");
    let ckpt = cut.join("checkpoint.ckpt");
    let o = args(&resumed).args(["--restart", ckpt.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(json(&whole.join("summary.json"))["curve"], json(&resumed.join("summary.json"))["curve"]);
    assert_eq!(final_state(&whole), final_state(&resumed));
    std::fs::remove_dir_all(&dir).ok();
}

/// A restart mid-stage goes on with the servo's gain as the pack's stiffness held it: a pack
/// unloaded from 1 MPa to 10 kPa at the default gain (which the stiffness holds lower there),
/// interrupted (SIGINT) during the unloading and restarted from its checkpoint, ends bit-identical
/// to a run never interrupted.
#[test]
fn a_restart_goes_on_at_the_gain_the_packs_stiffness_held() {
    use std::io::{BufRead, BufReader};
    let dir = tmpdir("held-gain");
    let scene = dir.join("unload.toml");
    let head = shipped_head("hydrostatic-uncemented");
    let stages = "[[stage]]\nkind = \"compact\"\npressure = \"1 MPa\"\n\n[[stage]]\nkind = \"compact\"\npressure = \"10 kPa\"\n\n\
[output]\nframe_interval = 20000\n";
    std::fs::write(&scene, format!("{head}{stages}")).unwrap();
    let args = |out: &Path| {
        let mut c = cemdem();
        c.arg("run").arg(&scene).arg("--out").arg(out).args(["--particles", "300", "--threads", "2"]);
        c
    };
    let whole = dir.join("whole");
    let o = args(&whole).arg("--quiet").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cut = dir.join("cut");
    let mut child = args(&cut).stderr(std::process::Stdio::piped()).spawn().unwrap();
    // interrupt once the first stage has ended (its line printed), during the unloading
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    for line in lines.by_ref() {
        if line.unwrap().starts_with("stage 1/2") {
            break;
        }
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    let kill = std::process::Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(kill.success());
    let rest: Vec<String> = lines.map(|l| l.unwrap()).collect();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{rest:?}");
    let partial = json(&cut.join("partial_summary.json"));
    assert_eq!(partial["stopped"]["stage"].as_u64(), Some(2), "{}", partial["stopped"]);
    let ckpt = cut.join("checkpoint.ckpt");
    let c = scenarios::checkpoint::read(&ckpt).unwrap();
    let gain = c.state.progress.as_ref().and_then(|p| p.servo).map(|s| s.gain).unwrap();
    assert!(gain < 500.0, "the checkpoint's servo gain {gain}: not held by the stiffness");
    let resumed = dir.join("resumed");
    let o = args(&resumed).args(["--quiet", "--restart", ckpt.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(json(&whole.join("summary.json"))["curve"], json(&resumed.join("summary.json"))["curve"]);
    assert_eq!(final_state(&whole), final_state(&resumed));
    std::fs::remove_dir_all(&dir).ok();
}

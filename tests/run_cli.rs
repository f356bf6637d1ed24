//! `cemdem run` and `cemdem bench` contracts: the hydrostatic scenario at CI size, the MCAP
//! trajectory decoded by the official Python reader (installed by the test), a truncated file
//! and a real kill, and the bench's step-0 pressure against the kit's `pressure.py`.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

mod common;
use common::{cemdem, root, tmpdir, venv_with};

/// A virtual environment with the official `mcap` reader, created once per test run.
fn python_with_mcap() -> &'static Path {
    static PY: OnceLock<PathBuf> = OnceLock::new();
    PY.get_or_init(|| venv_with("pyenv-mcap", &["mcap==1.2.2"]).join("python"))
}

fn read_mcap(path: &Path, truncated: bool) -> serde_json::Value {
    let mut c = Command::new(python_with_mcap());
    c.arg(root().join("tests/python/read_mcap.py")).arg(path);
    if truncated {
        c.arg("--truncated");
    }
    let out = c.output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn hydrostatic_scenario_runs_at_ci_size_and_writes_summary_and_trajectory() {
    let out = tmpdir("hydro");
    let status = cemdem()
        .arg("run")
        .arg(root().join("scenarios/hydrostatic-uncemented.toml"))
        .arg("--out")
        .arg(&out)
        .args(["--particles", "300", "--threads", "2", "--quiet"])
        .output()
        .unwrap();
    assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let curve = s["curve"].as_array().unwrap();
    let targets = [1e6, 2e6, 5e6, 10e6, 20e6, 50e6, 100e6];
    assert_eq!(curve.len(), targets.len());
    let mut last_porosity = 1.0;
    for (c, t) in curve.iter().zip(targets) {
        let p = c["pressure"].as_f64().unwrap();
        assert!((p / t - 1.0).abs() <= 0.01, "servo: {p} vs {t}");
        let phi = c["porosity"].as_f64().unwrap();
        assert!(phi < last_porosity && phi > 0.2, "porosity {phi}");
        last_porosity = phi;
        assert!(c["coordination"].as_f64().unwrap() > 3.0);
        assert_eq!(c["stress"].as_array().unwrap().len(), 3);
    }
    assert_eq!(s["version"], env!("CARGO_PKG_VERSION"));
    assert!(s["seed"].is_u64());
    // the official reader decodes every channel
    let m = read_mcap(&out.join("trajectory.mcap"), false);
    for topic in ["/particles", "/contacts", "/series", "/scene", "/stages"] {
        assert!(m["counts"][topic].as_u64().unwrap_or(0) > 0, "{topic}: {m}");
    }
    assert_eq!(m["counts"]["/stages"], 7);
    assert_eq!(m["schemas"]["/scene"][0], "foxglove.SceneUpdate");
    assert_eq!(m["first_particles"]["n"], 300);
    assert!(m["metadata"]["scene"].as_array().unwrap().contains(&serde_json::json!("toml")));
    // every output (atomic renames included) has the permissions of the plainly created MCAP
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        for name in ["summary.json", "checkpoint.ckpt", "porosity_vs_pressure.png"] {
            assert_eq!(mode(&out.join(name)), mode(&out.join("trajectory.mcap")), "{name}");
        }
    }
    // VTK export, read back by meshio
    let vtk = out.join("vtk");
    let e = cemdem().arg("export").arg(out.join("trajectory.mcap")).arg("--vtk").arg(&vtk).output().unwrap();
    assert!(e.status.success(), "{}", String::from_utf8_lossy(&e.stderr));
    assert!(vtk.join("trajectory.pvd").exists());
    let py = python_with_mcap();
    assert!(Command::new(py)
        .args(["-m", "pip", "install", "-q", "meshio==5.3.5", "numpy"])
        .status()
        .unwrap()
        .success());
    let r = Command::new(py).arg(root().join("tests/python/read_vtu.py")).arg(&vtk).output().unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(v["points"], 300, "{v}");
    assert_eq!(v["cells"]["vertex"], 300);
    for field in
        ["radius", "velocity", "angular_velocity", "force", "stress", "id", "generation", "parent_id", "grain_pressure"]
    {
        assert!(v["point_data"].as_array().unwrap().contains(&serde_json::json!(field)), "{field}: {v}");
    }
    assert_eq!(v["point_shapes"]["stress"], serde_json::json!([300, 9]), "{v}");
    assert_eq!(v["point_shapes"]["force"], serde_json::json!([300, 3]), "{v}");
    // the compacted pack's grains are in compression, and the pressure field is the trace
    assert_eq!(v["grain_pressure_is_stress_trace"], true, "{v}");
    assert!(v["mean_grain_pressure"].as_f64().unwrap() > 1e6, "{v}");
    assert!(v["min_radius"].as_f64().unwrap() >= 1e-4);
    assert!(v["field_data"].as_array().unwrap().contains(&serde_json::json!("TimeValue")), "{v}");
    // the network, contacts across a periodic face included (as half lines to the image)
    assert!(v["contact_lines"].as_u64().unwrap() > 300, "{v}");
    assert!(v["periodic_half_lines"].as_u64().unwrap() > 0, "{v}");
    for field in ["normal_force", "bond_state", "id_i", "id_j", "periodic"] {
        assert!(v["contact_cell_data"].as_array().unwrap().contains(&serde_json::json!(field)), "{field}: {v}");
    }
    // the cell's outline (the servo tilts it slightly), every grain centre inside it
    assert_eq!(v["cell_edges"], 12, "{v}");
    // the last frame ends the 100 MPa stage: Σ p_i V_i / V_cell is the pack's pressure
    let pack = curve.last().unwrap()["pressure"].as_f64().unwrap();
    let from_grains = v["pack_pressure_from_grains"].as_f64().unwrap();
    assert!((from_grains / pack - 1.0).abs() < 1e-6, "{from_grains} vs {pack}: {v}");
    assert_eq!(v["grains_inside_cell"], true, "{v}");
    // three parts per time step; one stage-end frame per stage
    assert_eq!(v["pvd_datasets"].as_u64().unwrap(), 3 * v["frames"].as_u64().unwrap());
    assert_eq!(v["stage_end_datasets"].as_u64().unwrap(), 3 * m["counts"]["/stages"].as_u64().unwrap(), "{v}");
    // --stage-ends: only the equilibrated states, one per stage
    let ends = out.join("vtk-ends");
    let e = cemdem()
        .arg("export")
        .arg(out.join("trajectory.mcap"))
        .arg("--vtk")
        .arg(&ends)
        .arg("--stage-ends")
        .output()
        .unwrap();
    assert!(e.status.success(), "{}", String::from_utf8_lossy(&e.stderr));
    let written = std::fs::read_dir(&ends)
        .unwrap()
        .filter(|f| f.as_ref().unwrap().file_name().to_string_lossy().starts_with("frame_"))
        .count();
    assert_eq!(written as u64, m["counts"]["/stages"].as_u64().unwrap());
    assert_eq!(v["frames"], m["counts"]["/particles"]);
    // a truncated copy still yields its complete messages
    let bytes = std::fs::read(out.join("trajectory.mcap")).unwrap();
    let cut = out.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).unwrap();
    let t = read_mcap(&cut, true);
    let n = t["counts"]["/particles"].as_u64().unwrap_or(0);
    assert!(n >= 1 && n < m["counts"]["/particles"].as_u64().unwrap(), "{t}");
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn killed_run_leaves_a_readable_trajectory() {
    let out = tmpdir("kill");
    let mut child = cemdem()
        .arg("run")
        .arg(root().join("scenarios/hydrostatic-uncemented.toml"))
        .arg("--out")
        .arg(&out)
        .args(["--particles", "1500", "--quiet"])
        .spawn()
        .unwrap();
    let traj = out.join("trajectory.mcap");
    // wait for a few frames, then kill -9
    let start = std::time::Instant::now();
    while start.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(500));
        if std::fs::metadata(&traj).map(|m| m.len() > 3_000_000).unwrap_or(false) {
            break;
        }
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!out.join("summary.json").exists(), "a killed run must not leave a summary");
    let t = read_mcap(&traj, true);
    assert!(t["counts"]["/particles"].as_u64().unwrap_or(0) >= 1, "{t}");
    assert_eq!(t["first_particles"]["n"], 1500);
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn bench_step0_pressure_matches_the_kit_reference() {
    let pack = root().join("../shared/bench/packs/pack_10000.txt");
    if !pack.exists() {
        panic!("the shared bench kit is missing at {}", pack.display());
    }
    let out = cemdem()
        .args(["bench", "--pack"])
        .arg(&pack)
        .args(["--steps", "20", "--threads", "2", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for k in [
        "particles",
        "steps",
        "seconds",
        "particle_steps_per_second",
        "initial_pressure",
        "final_pressure",
        "final_kinetic_energy",
        "threads",
        "bytes_per_particle",
    ] {
        assert!(!v[k].is_null(), "missing {k}");
    }
    let r = Command::new("python3").arg(root().join("../shared/bench/pressure.py")).arg(&pack).output().unwrap();
    let reference: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    let (p, q) = (v["initial_pressure"].as_f64().unwrap(), reference["initial_pressure"].as_f64().unwrap());
    assert!((p / q - 1.0).abs() < 1e-9, "{p} vs {q}");
    // bad input
    let bad = cemdem().args(["bench", "--pack", "/nonexistent", "--steps", "1", "--json"]).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
}

/// `bench --bonds` cements the kit's pack before timing, every contact by default and the
/// bridged gaps too with `--bond-gaps bridged`: the JSON reports the bonds (those across gaps
/// among them), the fidelity and the formation time, and the pack before the cement is the
/// plain bench's.
#[test]
fn bench_with_bonds_reports_its_bonds() {
    let pack = root().join("../shared/bench/packs/pack_10000.txt");
    let run = |extra: &[&str]| {
        let out = cemdem()
            .env("CEMDEM_TABLE_DIR", root().join("target/tables"))
            .args(["bench", "--pack"])
            .arg(&pack)
            .args(["--steps", "5", "--threads", "2", "--json"])
            .args(extra)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    let (plain, bonded) = (run(&[]), run(&["--bonds", "--bond-gaps", "bridged"]));
    assert!(plain["bonds"].is_null(), "an uncemented bench has no bonds: {plain}");
    let bonds = bonded["bonds"].as_u64().unwrap();
    let gaps = bonded["bonds_across_gaps"].as_u64().unwrap();
    assert!(bonds > 0 && gaps > 0 && gaps < bonds, "{bonds} bonds, {gaps} across gaps");
    assert!(bonded["bonds_intact"].as_u64().unwrap() <= bonds);
    assert_eq!(bonded["fidelity"], "table");
    assert!(bonded["bond_formation_seconds"].as_f64().unwrap() > 0.0);
    assert_eq!(bonded["initial_pressure"], plain["initial_pressure"]);
    assert!(bonded["final_pressure"].as_f64().unwrap().is_finite());
    assert_eq!(bonded["bond_gaps"], "bridged");
    // the default, the contacts only: no bonds across gaps, every contact bonded
    let contacts_only = run(&["--bonds"]);
    assert_eq!(contacts_only["bond_gaps"], "none");
    assert_eq!(contacts_only["bonds_across_gaps"], 0);
    let contacts = bonded["contacts_at_cementation"].as_u64().unwrap();
    assert_eq!(contacts_only["contacts_at_cementation"].as_u64().unwrap(), contacts);
    assert_eq!(contacts_only["bonds"].as_u64().unwrap(), contacts, "{contacts_only}");
    // the scene rule: every contact and the gaps (those below 1e-6 R_eq count as point contacts)
    assert!(bonds >= contacts + gaps, "{bonds} bonds, {contacts} contacts, {gaps} across gaps");
    for (flag, value) in [("--fidelity", "best"), ("--bond-gaps", "some")] {
        let bad = cemdem()
            .args(["bench", "--pack"])
            .arg(&pack)
            .args(["--steps", "1", "--bonds", flag, value])
            .output()
            .unwrap();
        assert_eq!(bad.status.code(), Some(2), "{}", String::from_utf8_lossy(&bad.stderr));
        assert!(String::from_utf8_lossy(&bad.stderr).contains(flag));
    }
}

/// `bench --bonds --fidelity exact` solves every bond's integral equations before the first
/// step (minutes on the kit's packs): it says so, with the contacts it will cement and a lower
/// bound on the wait, before it starts (the test stops it there).
#[test]
fn an_exact_bench_announces_its_formation_cost_before_it_starts() {
    use std::io::BufRead;
    let pack = root().join("../shared/bench/packs/pack_10000.txt");
    let mut child = cemdem()
        .args(["bench", "--pack"])
        .arg(&pack)
        .args(["--steps", "5", "--threads", "2", "--json", "--bonds", "--fidelity", "exact"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = std::io::BufReader::new(child.stderr.take().unwrap());
    // read on a thread, so that a missing note fails within a minute instead of waiting out
    // the whole exact formation (≈ 10 min on this pack)
    let (send, receive) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let note = stderr.lines().map_while(Result::ok).find(|l| l.contains("--fidelity exact"));
        send.send(note).ok();
    });
    let note = receive.recv_timeout(std::time::Duration::from_secs(60)).ok().flatten();
    child.kill().ok();
    child.wait().ok();
    let note = note.expect("no note within 60 s, before the exact formation");
    assert!(note.contains("contacts to cement") && note.contains("min on 2 thread(s)"), "{note}");
}

#[test]
fn bad_scenes_exit_2_naming_the_key() {
    let dir = tmpdir("badscene");
    let text = std::fs::read_to_string(root().join("scenarios/hydrostatic-uncemented.toml")).unwrap();
    for (from, to, key) in [
        ("friction = 0.5", "friction = -0.5", "material.friction"),
        ("particles = 4000", "particles = 4000\nparticle = 3", "particle"),
        ("frame_interval = 2000", "frame_interval = 0", "output.frame_interval"),
    ] {
        let scene = dir.join("s.toml");
        std::fs::write(&scene, text.replace(from, to)).unwrap();
        let o = cemdem().arg("run").arg(&scene).arg("--out").arg(dir.join("o")).arg("--quiet").output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(String::from_utf8_lossy(&o.stderr).contains(key), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(!dir.join("o").join("summary.json").exists());
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// A pack too small for its periodic cell (the cell narrower than twice the pair cutoff, so a
/// grain could touch two images of one neighbour) is refused before any step: exit 2 naming
/// `pack.particles`, the number of grains to use, and nothing written; one that compaction
/// makes too small stops with the same diagnosis.
#[test]
fn a_pack_too_small_for_its_periodic_cell_is_refused_or_stopped_with_the_diagnosis() {
    let dir = tmpdir("tinypack");
    let out = dir.join("o");
    let run = |particles: &str| {
        let o = cemdem()
            .args(["run", "hydrostatic-uncemented", "--particles", particles, "--quiet", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let (code, err) = run("5");
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("pack.particles") && err.contains("twice the pair cutoff"), "{err}");
    assert!(err.contains("use at least"), "{err}");
    assert!(!out.exists(), "left behind: {:?}", std::fs::read_dir(&out).map(|d| d.count()));
    // 12 grains fit at the start and no longer once compaction narrows the cell: the run
    // stops with that diagnosis (exit 1), keeping its trajectory so far; an earlier run's
    // summary in the directory goes (it would pass for this run's)
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("summary.json"), "{\"status\": \"completed\"}").unwrap();
    let (code, err) = run("12");
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("pack too small for its periodic cell") && err.contains("use at least"), "{err}");
    assert!(out.join("trajectory.mcap").exists() && !out.join("summary.json").exists());
    // what it finished (no stage here) and why it stopped
    let partial: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("partial_summary.json")).unwrap()).unwrap();
    assert_eq!(
        (partial["status"].as_str(), partial["stopped"]["cause"].as_str()),
        (Some("stopped"), Some("pack_too_small"))
    );
    assert_eq!((partial["stopped"]["stage"].as_u64(), partial["curve"].as_array().map(Vec::len)), (Some(1), Some(0)));
    assert!(err.contains("partial_summary.json"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The studies that run a scene several times (`tradeoff`, `compare`) refuse a pack too small
/// for its cell before their first run, as `run` does: exit 2 with the cause (the key and the
/// grains to use, not only which run failed), and no directory of theirs left behind.
#[test]
fn a_study_of_a_pack_too_small_is_refused_before_it_writes() {
    let dir = tmpdir("tinystudy");
    let out = dir.join("o");
    let studies: [&[&str]; 2] = [
        &["tradeoff", "cement-epoxy", "--particles", "5", "--quiet", "--out"],
        &["compare", "hydrostatic-uncemented", "crush-epoxy", "--particles", "5", "--quiet", "--out"],
    ];
    for args in studies {
        let o = cemdem().args(args).arg(&out).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("pack.particles") && err.contains("use at least"), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} left {:?}", std::fs::read_dir(&out).map(|d| d.count()));
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// `view` and `export` refuse a file that is not an MCAP trajectory (empty, text, the magic
/// alone) with exit 2 naming it, and write no recording or `.pvd`.
#[test]
fn view_and_export_refuse_a_file_that_is_not_mcap() {
    let dir = tmpdir("not-mcap");
    for (name, bytes) in [
        ("empty.mcap", &b""[..]),
        ("text.mcap", &b"hello, not a trajectory\n"[..]),
        ("magic.mcap", &b"\x89MCAP0\r\n"[..]),
    ] {
        let f = dir.join(name);
        std::fs::write(&f, bytes).unwrap();
        let vtk = dir.join(format!("{name}.vtk"));
        let o = cemdem().arg("export").arg(&f).arg("--vtk").arg(&vtk).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "export {name}: {}", String::from_utf8_lossy(&o.stderr));
        assert!(String::from_utf8_lossy(&o.stderr).contains(name));
        assert!(!vtk.join("trajectory.pvd").exists());
        let rrd = dir.join(format!("{name}.rrd"));
        let o = cemdem().arg("view").arg(&f).arg("--save").arg(&rrd).output().unwrap();
        if String::from_utf8_lossy(&o.stderr).contains("built without the `viewer` feature") {
            continue;
        }
        assert_eq!(o.status.code(), Some(2), "view {name}: {}", String::from_utf8_lossy(&o.stderr));
        assert!(String::from_utf8_lossy(&o.stderr).contains(name));
        assert!(!rrd.exists(), "view {name} left {}", rrd.display());
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Without a terminal (`run` here has a pipe for stderr) `run` prints one line per finished
/// stage (pressure in MPa, porosity, Z, steps, wall time); a pack too small to split says so
/// and `summary.json` records the parallelism the pair loop actually used.
#[test]
fn a_run_without_a_terminal_prints_a_line_per_stage_and_the_parallelism_it_used() {
    let out = tmpdir("lines");
    let o = cemdem()
        .arg("run")
        .arg("hydrostatic-uncemented")
        .arg("--out")
        .arg(&out)
        .args(["--particles", "300", "--threads", "2"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("stage ")).collect();
    assert_eq!(lines.len(), 7, "{err}");
    for l in &lines {
        assert!(l.contains(" MPa") && l.contains("porosity") && l.contains("Z = ") && l.contains("step"), "{l}");
    }
    let p: f64 = lines[6]
        .strip_prefix("stage 7/7 (compact): p = ")
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("{}", lines[6]));
    assert!((p / 100.0 - 1.0).abs() < 0.01, "{}", lines[6]);
    assert!(err.contains("block(s) of the pair loop's schedule"), "{err}");
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let p = &s["parallelism"];
    assert_eq!(p["threads_requested"], 2);
    assert_eq!(p["threads_used_by_pair_loop"], p["schedule_blocks"].as_u64().unwrap().min(2), "{p}");
    std::fs::remove_dir_all(&out).ok();
}

//! Rerun contracts: `cemdem view TRAJ.mcap --save FILE.rrd` and `cemdem run --save FILE.rrd`
//! write recordings that the official Rerun CLI of the crate's version (`pip install
//! rerun-sdk==0.36.3`, installed by the test) verifies and lists with the particle, contact,
//! bond and time-series entities; bad viewer flags exit 2 and write nothing.
#![cfg(feature = "viewer")]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

const RERUN_VERSION: &str = "0.36.3";

mod common;
use common::{cemdem, root, tmpdir, venv_with};

/// The official `rerun` CLI, from `pip install rerun-sdk==RERUN_VERSION` in a venv made once.
fn rerun_cli() -> &'static Path {
    static CLI: OnceLock<PathBuf> = OnceLock::new();
    CLI.get_or_init(|| {
        let cli = venv_with("pyenv-rerun", &[&format!("rerun-sdk=={RERUN_VERSION}")]).join("rerun");
        // no usage reports from the test machine
        Command::new(&cli).args(["analytics", "disable"]).output().unwrap();
        let v = Command::new(&cli).arg("--version").output().unwrap();
        let v = String::from_utf8_lossy(&v.stdout);
        assert!(v.contains(RERUN_VERSION), "rerun --version: {v}");
        cli
    })
}

/// `rerun rrd verify` passes, and `rerun rrd print` lists these rows per entity path of the
/// recording store (its chunk summaries, e.g. `… with 68 rows (…) - /pack/grains - data
/// columns: [Points3D:colors …]`): entity → (rows, columns).
/// (`verify` off for a stream cut by Ctrl-C, which has no footer.)
fn rrd_entities_of(rrd: &Path, verify: bool) -> BTreeMap<String, (u64, String)> {
    if verify {
        let v = Command::new(rerun_cli()).args(["rrd", "verify"]).arg(rrd).output().unwrap();
        assert!(v.status.success(), "rrd verify: {}", String::from_utf8_lossy(&v.stderr));
    }
    let print = Command::new(rerun_cli()).args(["rrd", "print"]).arg(rrd).output().unwrap();
    assert!(print.status.success(), "rrd print: {}", String::from_utf8_lossy(&print.stderr));
    let mut out: BTreeMap<String, (u64, String)> = BTreeMap::new();
    for line in String::from_utf8_lossy(&print.stdout).lines().filter(|l| l.starts_with("Chunk(")) {
        let rows: u64 = line.split(" with ").nth(1).and_then(|r| r.split(' ').next()).unwrap().parse().unwrap();
        let rest = line.split(") - ").nth(1).unwrap();
        let (entity, columns) = rest.split_once(" - data columns: ").unwrap();
        let e = out.entry(entity.to_string()).or_default();
        e.0 += rows;
        e.1.push_str(columns);
    }
    out
}

fn rrd_entities(rrd: &Path) -> BTreeMap<String, (u64, String)> {
    rrd_entities_of(rrd, true)
}

fn run_small(out: &Path, extra: &[&str]) -> std::process::Output {
    cemdem()
        .arg("run")
        .arg(root().join("scenarios/hydrostatic-uncemented.toml"))
        .arg("--out")
        .arg(out)
        .args(["--particles", "300", "--threads", "2", "--quiet"])
        .args(extra)
        .output()
        .unwrap()
}

fn frames_in(mcap: &Path) -> u64 {
    // `cemdem export` counts the frames with the same reader `view` uses; the MCAP test in
    // run_cli.rs checks that count against the official Python reader
    let vtk = mcap.with_extension("vtk");
    let e = cemdem().arg("export").arg(mcap).arg("--vtk").arg(&vtk).output().unwrap();
    assert!(e.status.success());
    std::fs::read_dir(&vtk)
        .unwrap()
        .filter(|f| f.as_ref().unwrap().file_name().to_string_lossy().starts_with("frame_"))
        .count() as u64
}

#[test]
fn saved_recordings_are_read_by_the_official_rerun_cli_with_pack_bond_and_series_entities() {
    let out = tmpdir("rerun");
    let live = out.join("live.rrd");
    let r = run_small(&out, &["--save", live.to_str().unwrap()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(out.join("summary.json").exists() && out.join("porosity_vs_pressure.png").exists());
    let traj = out.join("trajectory.mcap");
    let frames = frames_in(&traj);
    assert!(frames > 10, "{frames} frames");
    let replay = out.join("replay.rrd");
    let v = cemdem().arg("view").arg(&traj).arg("--save").arg(&replay).output().unwrap();
    assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stderr));
    for rrd in [&replay, &live] {
        let e = rrd_entities(rrd);
        let names: Vec<&String> = e.keys().collect();
        // one row per frame for the pack, the network and every series
        for entity in [
            "/pack/grains",
            "/pack/contacts",
            "/pack/bonds",
            "/pack/crushed",
            "/pack/cell",
            "/plots/pressure/MPa",
            "/plots/porosity",
            "/plots/coordination/all",
            "/plots/coordination/mechanical",
            "/plots/damage/crushed_grains",
            "/plots/damage/broken_bonds",
        ] {
            let (rows, columns) =
                e.get(entity).unwrap_or_else(|| panic!("{entity} missing in {}: {names:?}", rrd.display()));
            // + the static row of the series style or the bond-state annotation context
            let statics = u64::from(entity.starts_with("/plots") || entity == "/pack/bonds");
            let expected = frames + statics;
            assert_eq!(*rows, expected, "{entity} in {}: {columns}", rrd.display());
        }
        assert!(e["/pack/grains"].1.contains("Points3D:positions") && e["/pack/grains"].1.contains("Points3D:radii"));
        assert!(e["/pack/bonds"].1.contains("AnnotationContext:context"), "bond states carry class labels");
        assert!(e["/pack/contacts"].1.contains("LineStrips3D:strips"));
        assert_eq!(e["/log/stages"].0, 7, "a log line per stage");
        assert!(e.contains_key("/about"));
    }
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn a_truncated_trajectory_replays_its_complete_frames() {
    let out = tmpdir("rerun-cut");
    let r = run_small(&out, &[]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let bytes = std::fs::read(out.join("trajectory.mcap")).unwrap();
    let cut = out.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let rrd = out.join("cut.rrd");
    let v = cemdem().arg("view").arg(&cut).arg("--save").arg(&rrd).output().unwrap();
    assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stderr));
    assert!(String::from_utf8_lossy(&v.stderr).contains("ends early"));
    let e = rrd_entities(&rrd);
    let full = frames_in(&out.join("trajectory.mcap"));
    let rows = e["/pack/grains"].0;
    assert!(rows >= 1 && rows < full, "{rows} of {full}");
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn bad_viewer_flags_exit_2_and_write_nothing() {
    let out = tmpdir("rerun-bad");
    let missing = out.join("missing.mcap");
    let rrd = out.join("x.rrd");
    let (m, r) = (missing.display().to_string(), rrd.display().to_string());
    let scene = root().join("scenarios/hydrostatic-uncemented.toml").display().to_string();
    let o = out.join("o").display().to_string();
    let view =
        |extra: &[&str]| -> Vec<String> { ["view", m.as_str()].iter().chain(extra).map(|x| x.to_string()).collect() };
    let run = |extra: &[&str]| -> Vec<String> {
        ["run", scene.as_str(), "--out", o.as_str()].iter().chain(extra).map(|x| x.to_string()).collect()
    };
    let txt = out.join("x.txt").display().to_string();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (view(&["--save", &r]), "no such file"),
        (view(&["--save", &txt]), ".rrd"),
        (view(&["--save", "/nonexistent/dir/x.rrd"]), "does not exist"),
        (view(&["--connect", "localhost"]), "HOST:PORT"),
        (view(&["--every", "0", "--save", &r]), "--every"),
        (run(&["--rerun", "--save", &r]), "choose one"),
        (run(&["--save", &r, "--max-contacts", "0"]), "--max-contacts"),
    ];
    for (args, needle) in cases {
        let o = cemdem().args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: '{err}' lacks '{needle}'");
        assert!(!err.contains("panicked"), "{err}");
    }
    assert!(!rrd.exists() && !out.join("x.rrd.partial").exists() && !out.join("o").exists(), "nothing written");
    std::fs::remove_dir_all(&out).ok();
}

/// `run --rerun-connect` streams live over gRPC: the official `rerun --port P --save FILE`
/// receives every frame and writes a recording it reads back.
#[test]
fn live_stream_reaches_a_running_rerun_server() {
    let out = tmpdir("rerun-live");
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let received = out.join("received.rrd");
    let mut server = Command::new(rerun_cli())
        .args(["--port", &port.to_string(), "--save"])
        .arg(&received)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // wait until it listens
    let t0 = std::time::Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(t0.elapsed().as_secs() < 60, "rerun server did not start");
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let addr = format!("127.0.0.1:{port}");
    let r = run_small(&out.join("run"), &["--rerun-connect", &addr]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    std::thread::sleep(std::time::Duration::from_secs(2));
    stop_server(&mut server);
    let frames = frames_in(&out.join("run").join("trajectory.mcap"));
    let e = rrd_entities_of(&received, false);
    assert_eq!(e["/pack/grains"].0, frames);
    assert_eq!(e["/plots/pressure/MPa"].0, frames + 1);
    std::fs::remove_dir_all(&out).ok();
}

/// End a `rerun --save` server so that it closes its file: Ctrl-C to it and to the viewer
/// binary the Python wrapper started, then SIGTERM, then SIGKILL, each after a bounded wait (a
/// server that ignores SIGINT once hung this test for minutes).
fn stop_server(server: &mut std::process::Child) {
    let pid = server.id().to_string();
    for signal in ["-INT", "-TERM", "-KILL"] {
        Command::new("pkill").args([signal, "-P", &pid]).status().ok();
        Command::new("kill").args([signal, &pid]).status().ok();
        let t0 = std::time::Instant::now();
        while t0.elapsed().as_secs() < 15 {
            if server.try_wait().unwrap().is_some() {
                // the wrapper is gone; give its child a moment to finish the file
                std::thread::sleep(std::time::Duration::from_millis(500));
                return;
            }
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
    }
    panic!("the rerun server did not stop");
}

/// A free local port: bound, then released (nothing listens on it afterwards).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// `run --rerun-connect` and `view --connect` with no viewer listening: the run's own results
/// are written, the stream gives up within its timeout and says that no viewer answered.
#[test]
fn a_stream_to_no_viewer_gives_up_and_keeps_the_run() {
    let dir = tmpdir("no-viewer");
    let addr = format!("127.0.0.1:{}", free_port());
    let out = dir.join("run");
    let t = std::time::Instant::now();
    let o = run_small(&out, &["--rerun-connect", &addr]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(t.elapsed().as_secs() < 120, "took {:?}", t.elapsed());
    assert!(stderr.contains("no Rerun viewer took the stream"), "{stderr}");
    for f in ["summary.json", "trajectory.mcap", "porosity_vs_pressure.png"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let o = cemdem().arg("view").arg(out.join("trajectory.mcap")).args(["--connect", &addr]).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && stderr.contains("no Rerun viewer took the stream"), "{stderr}");
    std::fs::remove_dir_all(&dir).ok();
}

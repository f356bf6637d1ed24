//! Helpers shared by the CLI contract tests.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::Command;

/// The `[material]` table of the glass beads the test scenes use (the paper's K = 49.9,
/// G = 26.2 GPa).
pub const GLASS: &str = "[material]
bulk_modulus = 49.9e9
shear_modulus = 26.2e9
density = 2500.0
friction = 0.5
restitution = 0.5
";

pub fn cemdem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_cemdem"))
}

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A fresh directory under the system temp dir, unique to this test process.
pub fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cemdem-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `target/<name>` made a Python virtual environment holding `packages` (pip specs); returns
/// its `bin` directory. Idempotent: pip skips what is installed.
pub fn venv_with(name: &str, packages: &[&str]) -> PathBuf {
    let venv = root().join("target").join(name);
    let bin = venv.join("bin");
    if !bin.join("python").exists() {
        let ok = Command::new("python3").args(["-m", "venv"]).arg(&venv).status().unwrap().success();
        assert!(ok, "python3 -m venv {} failed", venv.display());
    }
    let ok = Command::new(bin.join("python"))
        .args(["-m", "pip", "install", "-q"])
        .args(packages)
        .status()
        .unwrap()
        .success();
    assert!(ok, "pip install {packages:?} failed");
    bin
}

/// `cemdem run SCENE --out OUT --particles N --threads T --quiet EXTRA…`, contact-law tables
/// cached in `target/tables` (shared by the tests, built once).
pub fn run_scene(
    scene: &std::path::Path,
    out: &std::path::Path,
    particles: usize,
    threads: usize,
    extra: &[&str],
) -> std::process::Output {
    cemdem()
        .env("CEMDEM_TABLE_DIR", root().join("target/tables"))
        .arg("run")
        .arg(scene)
        .arg("--out")
        .arg(out)
        .args(["--particles", &particles.to_string(), "--threads", &threads.to_string(), "--quiet"])
        .args(extra)
        .output()
        .unwrap()
}

/// A JSON file, parsed.
pub fn json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

/// The shipped scene `scenarios/NAME.toml` up to its first stage: the scene, material, pack and
/// other tables a test keeps while it writes stages of its own.
pub fn shipped_head(name: &str) -> String {
    let text = std::fs::read_to_string(root().join(format!("scenarios/{name}.toml"))).unwrap();
    text.split("[[stage]]").next().unwrap().to_string()
}

/// For each `(from, to, key)`: `base` with its first `from` replaced by `to`, written to
/// `dir/s.toml` and run by `run(scene, out)`, must exit 2 naming `key` and write nothing.
pub fn assert_bad_scenes_exit_2(
    dir: &std::path::Path,
    base: &str,
    cases: &[(&str, &str, &str)],
    run: impl Fn(&std::path::Path, &std::path::Path) -> std::process::Output,
) {
    for (from, to, key) in cases {
        assert!(base.contains(from), "{key}: the base scene has no {from:?}");
        let scene = dir.join("s.toml");
        std::fs::write(&scene, base.replacen(from, to, 1)).unwrap();
        let out = dir.join("o");
        let o = run(&scene, &out);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{key}: {err}");
        assert!(err.contains(key), "{key}: {err}");
        assert!(!out.exists(), "{key}: nothing may be written");
    }
}

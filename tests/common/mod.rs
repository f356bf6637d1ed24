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

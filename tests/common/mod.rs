//! Helpers shared by the CLI contract tests.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::Command;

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

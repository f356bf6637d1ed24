//! What the scenarios' integration tests share.
#![allow(dead_code)]

use engine::observer::Observer;
use scenarios::runner;
use std::path::PathBuf;

/// Copies the run's `checkpoint.ckpt` (the last one written, e.g. every K steps) to
/// `mid.ckpt` at servo check `at_check` of stage `stage`: a checkpoint from the middle of it.
pub struct Grab {
    pub dir: PathBuf,
    pub stage: usize,
    pub at_check: usize,
    pub checks: usize,
    pub copied: Option<PathBuf>,
}

impl Grab {
    pub fn new(dir: PathBuf, stage: usize, at_check: usize) -> Self {
        Grab { dir, stage, at_check, checks: 0, copied: None }
    }
}

impl Observer for Grab {
    fn progress(&mut self, stage: usize, _pressure: f64, _steps: u64) {
        if stage == self.stage {
            self.checks += 1;
            if self.checks == self.at_check {
                let to = self.dir.join("mid.ckpt");
                std::fs::copy(self.dir.join(runner::CHECKPOINT_FILE), &to).unwrap();
                self.copied = Some(to);
            }
        }
    }
}

/// The head of a small scene of glass beads, 0.1–0.15 mm (`[scene]`, `[material]`, `[pack]`):
/// a test adds its stages.
pub fn glass_beads(name: &str, seed: u64, particles: usize) -> String {
    format!(
        r#"
[scene]
name = "{name}"
seed = {seed}
[material]
bulk_modulus = 49.9e9
shear_modulus = 26.2e9
density = 2500.0
friction = 0.5
[pack]
particles = {particles}
radius_min = 1e-4
radius_max = 1.5e-4
"#
    )
}

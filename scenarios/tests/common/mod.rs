//! What the scenarios' integration tests share.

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

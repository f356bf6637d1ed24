//! Why a run stopped ([`RunError`], one word for it in [`RunError::cause`]) and what it had
//! finished when it did ([`Stopped`]).

use super::{CurvePoint, RunSummary};
use crate::scene::SceneError;

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error("pack: {0}")]
    Pack(#[from] engine::pack::PackError),
    #[error("unstable run: {0}")]
    Unstable(String),
    /// the fines of crushed grains no longer fit in the pore space
    /// ([`engine::simulation::Simulation::check_fines`])
    #[error("crushing beyond the model: {0}")]
    Crushing(String),
    /// compaction narrowed the periodic cell below twice the pair cutoff
    #[error("pack too small for its periodic cell: {0}")]
    PackTooSmall(String),
    #[error("stage {stage} ({kind}, target {target}) did not reach equilibrium within {steps} steps: pressure {pressure:.4e} Pa, unbalanced-force ratio {}, coordination {coordination:.2}; {advice}", ratio_text(*.ufr))]
    NotEquilibrated {
        stage: usize,
        kind: String,
        target: String,
        steps: u64,
        pressure: f64,
        ufr: f64,
        coordination: f64,
        advice: String,
    },
    /// a stage that cannot finish, seen at its start: a strain beyond its step budget, a relax
    /// stage with no stress to hold
    #[error("stage {stage} ({kind}): {message}")]
    StageCannotFinish { stage: usize, kind: &'static str, message: String },
    #[error("cannot write checkpoint {path}: {source}")]
    Checkpoint { path: String, source: std::io::Error },
    #[error("contact-law table: {0}")]
    Table(String),
    #[error("stage {stage} (cement): {message}")]
    Cement { stage: usize, message: String },
    #[error("stage {stage} (probe): {message}")]
    Probe { stage: usize, message: String },
    /// asked to stop from outside ([`RunOptions::interrupt`](super::RunOptions::interrupt))
    #[error("interrupted at step {step} (stage {stage}){}", match checkpoint { Some(c) => format!(": the state is in {c}; continue with --restart {c}"), None => String::new() })]
    Interrupted { stage: usize, step: u64, checkpoint: Option<String> },
}

impl RunError {
    /// The kind of stop, one word (`summary.json`'s `"stopped"."cause"`).
    pub fn cause(&self) -> &'static str {
        match self {
            RunError::Scene(_) => "scene",
            RunError::Pack(_) => "pack",
            RunError::Unstable(_) => "unstable",
            RunError::PackTooSmall(_) => "pack_too_small",
            RunError::Crushing(_) => "crushing",
            RunError::NotEquilibrated { .. } | RunError::StageCannotFinish { .. } => "not_equilibrated",
            RunError::Checkpoint { .. } => "checkpoint",
            RunError::Table(_) => "table",
            RunError::Cement { .. } => "cement",
            RunError::Probe { .. } => "probe",
            RunError::Interrupted { .. } => "interrupted",
        }
    }
}

/// An unbalanced-force ratio for a message: undefined without contact forces.
fn ratio_text(ufr: f64) -> String {
    if ufr.is_finite() {
        format!("{ufr:.3e}")
    } else {
        "undefined (no contact forces)".into()
    }
}

/// A run that stopped before its last stage: why, where, and the summary of what it had
/// finished (the stages completed before the one that failed; `None` when it stopped before
/// its first stage, e.g. on a scene error).
#[derive(Debug)]
pub struct Stopped {
    pub error: RunError,
    pub completed: Option<Box<RunSummary>>,
    /// the stage it stopped in (1-based) and its kind
    pub stage: usize,
    pub stage_kind: &'static str,
    /// the step it stopped at
    pub step: u64,
    /// the pack where it stopped, measured as a curve point is (the stopped stage's kind, not
    /// equilibrated); None before the first stage, for an unstable stop, and where a measure
    /// is not finite
    pub state: Option<CurvePoint>,
}

impl Stopped {
    pub(super) fn before_start(error: RunError) -> Box<Self> {
        Box::new(Stopped { error, completed: None, stage: 0, stage_kind: "", step: 0, state: None })
    }
}

//! Checkpoints of a run: written at stage ends (and every `checkpoint_every` steps), read for
//! `--restart`, and matched to the scene a restart runs ([`checkpoint_matches`]).

use super::{effective_scene, Overrides, RunError, RunOptions, RunState};
use crate::checkpoint::{self, Checkpoint};
use crate::scene::Scene;
use std::path::Path;

/// Read a checkpoint file (for `--restart`).
pub fn read_checkpoint(path: &Path) -> Result<Checkpoint, checkpoint::CheckpointError> {
    checkpoint::read(path)
}

/// Write `state` as the checkpoint `name` in the run's checkpoint directory (none: nothing).
pub(super) fn save_checkpoint(
    scene: &Scene,
    overrides: Overrides,
    options: &RunOptions,
    state: &mut RunState,
    name: &str,
) -> Result<(), RunError> {
    let Some(dir) = &options.checkpoint_dir else { return Ok(()) };
    let path = dir.join(name);
    state.last_checkpoint_step = state.sim.step_count;
    let c = Checkpoint {
        cemdem_version: env!("CARGO_PKG_VERSION").into(),
        scene: scene.canonical_json().to_string(),
        overrides,
        state: state.clone(),
    };
    checkpoint::write(&path, &c).map_err(|e| RunError::Checkpoint { path: path.display().to_string(), source: e })
}

/// Whether the run of `checkpoint` can go on under `scene` with `overrides`. What made the
/// checkpoint's state must be the same: the overrides, the scene outside its stages, and every
/// stage the state has begun (a stage under way at a mid-stage checkpoint included). The
/// stages it has not begun may differ, be added or be removed: a run stopped with a diagnosis
/// restarts from its last stage-end checkpoint with the setting the diagnosis names, and a
/// finished run goes on with more stages — the same state as a fresh run of the new scene
/// reaches there, so the restarted run equals that run bit for bit (the CLI asks for
/// `--allow-changed-stages` to accept it). `Ok(Some(..))`: where the stages first differ from
/// the checkpoint's scene; `Err` says how it differs where it may not.
pub fn checkpoint_matches(
    scene: &Scene,
    overrides: Overrides,
    checkpoint: &Checkpoint,
) -> Result<Option<ChangedStages>, String> {
    if checkpoint.overrides != overrides {
        return Err(format!(
            "the checkpoint was made with overrides {:?}, this run asks for {:?}",
            checkpoint.overrides, overrides
        ));
    }
    let mine = effective_scene(scene, overrides).map_err(|e| e.to_string())?.canonical_json();
    let text = mine.to_string();
    if text == checkpoint.scene {
        return Ok(None);
    }
    let theirs: serde_json::Value = serde_json::from_str(&checkpoint.scene).unwrap_or_default();
    let without_stages = |v: &serde_json::Value| {
        let mut v = v.clone();
        if let Some(o) = v.as_object_mut() {
            o.remove("stages");
        }
        v
    };
    if let Some(differs) = first_difference(&without_stages(&theirs), &without_stages(&mine), "") {
        return Err(format!("the checkpoint was made by another scene (first difference at {differs})"));
    }
    let stages = |v: &serde_json::Value| v["stages"].as_array().cloned().unwrap_or_default();
    let (theirs, mine) = (stages(&theirs), stages(&mine));
    let begun = checkpoint.state.stage + usize::from(checkpoint.state.progress.is_some());
    if mine.len() < begun {
        return Err(format!("the checkpoint's run had begun {begun} stages, this scene has {}", mine.len()));
    }
    for (i, (t, m)) in theirs.iter().zip(&mine).enumerate().take(begun) {
        if let Some(differs) = first_difference(t, m, &format!("stages[{i}]")) {
            return Err(format!(
                "the checkpoint was made by another scene (first difference at {differs}, in a stage its run had begun; only the stages from {} on may change)",
                begun + 1
            ));
        }
    }
    let first = (begun..theirs.len().max(mine.len())).find(|&i| theirs.get(i) != mine.get(i));
    Ok(first.map(|i| {
        let at = match (theirs.get(i), mine.get(i)) {
            (Some(t), Some(m)) => first_difference(t, m, &format!("stages[{i}]")),
            _ => None,
        };
        let at = at.unwrap_or_else(|| format!("stages (length {} vs {})", theirs.len(), mine.len()));
        ChangedStages { first: i + 1, at }
    }))
}

/// Where a scene's stages first differ from a checkpoint's, past the stages its run had begun.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ChangedStages {
    /// the first differing stage, counted from 1
    pub first: usize,
    /// the first differing key (`stages[i].…`, counted from 0 as in the canonical scene)
    pub at: String,
}

fn first_difference(a: &serde_json::Value, b: &serde_json::Value, path: &str) -> Option<String> {
    use serde_json::Value::*;
    match (a, b) {
        (Object(x), Object(y)) => {
            for (k, v) in x {
                let p = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                match y.get(k) {
                    Some(w) => {
                        if let Some(d) = first_difference(v, w, &p) {
                            return Some(d);
                        }
                    }
                    None => return Some(p),
                }
            }
            y.keys().find(|k| !x.contains_key(*k)).map(|k| format!("{path}.{k}"))
        }
        (Array(x), Array(y)) => {
            if x.len() != y.len() {
                return Some(format!("{path} (length {} vs {})", x.len(), y.len()));
            }
            x.iter().zip(y).enumerate().find_map(|(i, (v, w))| first_difference(v, w, &format!("{path}[{i}]")))
        }
        _ => (a != b).then(|| path.to_string()),
    }
}

//! Scenes (TOML) and the runner that turns a scene's stages into a run.
//!
//! A scene declares only what it needs; every other parameter has the documented default of
//! its struct. Unknown keys and out-of-range values are errors naming the key path
//! (`stage[2].pressure`) and the range.

pub mod checkpoint;
pub mod runner;
pub mod scene;
pub mod stage;
pub mod units;

pub use runner::{run, run_or_stop, CurvePoint, Overrides, RunError, RunOptions, RunState, RunSummary, Stopped};
pub use scene::{Scene, SceneError};
pub use stage::Stage;

//! A checkpoint taken in the middle of a stage (`checkpoint_every`) continues bit for bit.

mod common;

use common::Grab;
use scenarios::runner::{self, RunOptions};
use scenarios::{checkpoint, Overrides, Scene};

/// The stages, after the scene's head (`common::glass_beads`).
const STAGES: &str = r#"
[[stage]]
kind = "compact"
pressure = 1e6
[[stage]]
kind = "compact"
pressure = 3e6
[[stage]]
kind = "relax"
hold = "stress"
[output]
frame_interval = 1000
"#;

fn scene_text() -> String {
    common::glass_beads("mid-stage", 4, 300) + STAGES
}

#[test]
fn a_mid_stage_checkpoint_continues_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::from_toml(&scene_text(), "mid-stage").unwrap();
    let options =
        RunOptions { checkpoint_dir: Some(dir.path().to_path_buf()), checkpoint_every: Some(40), ..Default::default() };
    // the checkpoint written last before the tenth servo check of stage 2
    let mut grab = Grab::new(dir.path().to_path_buf(), 2, 10);
    let whole = runner::run(&scene, Overrides::default(), &options, &mut grab).unwrap();
    let final_whole = checkpoint::read(&dir.path().join(runner::CHECKPOINT_FILE)).unwrap();
    let mid = checkpoint::read(grab.copied.as_ref().unwrap()).unwrap();
    assert_eq!(mid.state.stage, 1, "taken during stage 2");
    assert!(mid.state.progress.is_some(), "in the middle of the stage");
    assert_eq!(runner::checkpoint_matches(&scene, Overrides::default(), &mid), Ok(None));
    // the stage under way is one its run had begun: it may not change; the next one may
    let under_way = Scene::from_toml(&scene_text().replace("pressure = 3e6", "pressure = 4e6"), "m").unwrap();
    let e = runner::checkpoint_matches(&under_way, Overrides::default(), &mid).unwrap_err();
    assert!(e.contains("stages[1]") && e.contains("from 3 on may change"), "{e}");
    let next = Scene::from_toml(&scene_text().replace("hold = \"stress\"", "hold = \"strain\""), "m").unwrap();
    let changed = runner::checkpoint_matches(&next, Overrides::default(), &mid).unwrap().unwrap();
    assert_eq!((changed.first, changed.at.as_str()), (3, "stages[2].hold"));
    let again = tempfile::tempdir().unwrap();
    let options = RunOptions {
        checkpoint_dir: Some(again.path().to_path_buf()),
        checkpoint_every: Some(40),
        ..Default::default()
    };
    let resumed = runner::resume(&scene, mid, &options, &mut engine::observer::NullObserver).unwrap();
    assert_eq!(whole.curve, resumed.curve);
    let final_resumed = checkpoint::read(&again.path().join(runner::CHECKPOINT_FILE)).unwrap();
    let (a, b) = (&final_whole.state.sim.particles, &final_resumed.state.sim.particles);
    assert_eq!(a, b, "every per-particle array, to the bit");
    assert_eq!(final_whole.state.sim.neighbors, final_resumed.state.sim.neighbors);
    assert_eq!(final_whole.state.sim.step_count, final_resumed.state.sim.step_count);
}

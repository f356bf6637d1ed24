//! Outputs of runs. The engine reports to an observer; these modules turn its frames into
//! files and views: MCAP trajectories, VTK for ParaView, Rerun recordings and live streams.

pub mod frame;
pub mod mcap_sink;
#[cfg(feature = "viewer")]
pub mod rerun_sink;
pub mod trajectory;
pub mod viewer_options;
pub mod vtk;

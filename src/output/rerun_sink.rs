//! Rerun output: a live stream to a viewer (`cemdem run --rerun`), a replay of a recorded
//! trajectory (`cemdem view`), or an `.rrd` recording (`--save`). Built on the `rerun` crate;
//! its version must equal the viewer's (`pip install rerun-sdk==0.36.3`).
//!
//! Entities (SI, except lengths in the 3D views: millimetres):
//! * `/pack/grains` — `Points3D` at the grains' true radii, coloured by `--color-by`:
//!   `pressure` (mean stress in the grain, viridis from 0 to the frame's 98th percentile),
//!   `speed` (same scale rule) or `generation` (crushed fragments; 0 = intact);
//! * `/pack/contacts` — `LineStrips3D` from each grain to its partner (minimum image), width and
//!   colour by normal force (pale yellow → red up to the frame's 98th percentile): force chains;
//! * `/pack/bonds` — `LineStrips3D` of cemented pairs, class id = bond state (annotation
//!   context: intact, broken at centre, at contact edge, at cement edge); empty without cement;
//! * `/pack/crushed` — `Points3D` of crushed grains (generation > 0); empty when none;
//! * `/pack/cell` — the periodic cell's outline, 12 `LineStrips3D` edges (sheared with the cell);
//! * `/plots/pressure/MPa`, `/plots/porosity`, `/plots/coordination/{all,mechanical}`,
//!   `/plots/damage/{crushed_grains,broken_bonds}`, `/plots/energy/{kinetic,elastic}_J`,
//!   `/plots/unbalanced_force` — `Scalars`;
//! * `/log/stages` — a `TextLog` line per loading stage; `/about` — version, seed and scene.
//!
//! Timelines: `step` (sequence) and `sim_time` (simulated seconds). The blueprint opens on two
//! 3D views (grains; force network) above the pressure, porosity, coordination and damage
//! plots. Large packs: `max_contacts` keeps the strongest contacts of a frame (all grains are
//! always drawn: a point batch is cheap), and `view --every K` skips frames.

use super::frame::{BondState, ContactGeometry, Frame, CELL_EDGES};
use super::viewer_options::{ColorBy, Destination, ViewerOptions};
use anyhow::Context;
use plotters::style::colors::colormaps::{ColorMap, ViridisRGB};
use rerun::blueprint::components::PanelState;
use rerun::blueprint::{Blueprint, BlueprintActivation, BlueprintPanel, Horizontal, SelectionPanel, Spatial3DView};
use rerun::blueprint::{TimePanel, TimeSeriesView, Vertical};
use rerun::{RecordingStream, RecordingStreamBuilder};
use std::path::{Path, PathBuf};

/// Lengths of the 3D entities are logged in millimetres: the viewer's camera and grid suit
/// scenes of order one unit, and a pack is a few millimetres across. (A scale transform on
/// `/pack` is not used: the viewer frames its default camera on the untransformed extent.)
const MM: f64 = 1000.0;

/// The viewer version this build speaks to (the `rerun` crate's).
pub const RERUN_VERSION: &str = "0.36.3";

/// A Rerun recording being written or streamed.
pub struct RerunSink {
    rec: RecordingStream,
    options: ViewerOptions,
    /// a saved recording is written to `<file>.partial` and renamed when finished
    save: Option<(PathBuf, PathBuf)>,
    /// the viewer address of a `--connect`/`--rerun-connect` stream
    connect: Option<String>,
}

/// How long the end of a stream waits for a viewer to take what is left.
pub const FLUSH_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(10);

fn srgb(c: plotters::style::RGBColor) -> rerun::Color {
    rerun::Color::from_rgb(c.0, c.1, c.2)
}

/// The `q`-quantile (0..1) of the finite values, or 0 for none.
fn quantile(values: &[f64], q: f64) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return 0.0;
    }
    let k = ((v.len() - 1) as f64 * q).round() as usize;
    let (_, x, _) = v.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    *x
}

/// Pale yellow (weak) to red (strong) for `s` in [0, 1].
fn force_color(s: f64) -> rerun::Color {
    let s = s.clamp(0.0, 1.0);
    let lerp = |a: f64, b: f64| (a + (b - a) * s).round() as u8;
    rerun::Color::from_rgb(lerp(255.0, 200.0), lerp(236.0, 16.0), lerp(150.0, 16.0))
}

fn generation_color(g: u32) -> rerun::Color {
    match g {
        0 => rerun::Color::from_rgb(150, 175, 205),
        1 => rerun::Color::from_rgb(255, 160, 40),
        2 => rerun::Color::from_rgb(230, 60, 30),
        _ => rerun::Color::from_rgb(140, 20, 20),
    }
}

impl RerunSink {
    /// Open the stream and log what does not change: coordinates, legends, about, blueprint.
    pub fn open(
        destination: &Destination,
        options: ViewerOptions,
        recording_name: &str,
        about_markdown: &str,
    ) -> anyhow::Result<Self> {
        let builder = RecordingStreamBuilder::new("cemdem").recording_name(recording_name);
        let connect = match destination {
            Destination::Connect(url) => Some(url.clone()),
            _ => None,
        };
        let (rec, save) = match destination {
            Destination::Spawn => (
                builder.spawn().map_err(|e| {
                    anyhow::anyhow!(
                        "could not start the Rerun viewer ({e}); install it with `pip install rerun-sdk=={RERUN_VERSION}` \
                         (the same version as this build), or write a recording with --save FILE.rrd"
                    )
                })?,
                None,
            ),
            Destination::Connect(url) => (
                builder.connect_grpc_opts(url.clone()).with_context(|| format!("cannot connect to a viewer at {url}"))?,
                None,
            ),
            Destination::Save(path) => {
                let partial = partial_path(path);
                let rec = builder.save(&partial).with_context(|| format!("cannot write {}", partial.display()))?;
                (rec, Some((partial, path.clone())))
            }
        };
        let sink = Self { rec, options, save, connect };
        sink.log_static(about_markdown)?;
        Ok(sink)
    }

    fn log_static(&self, about_markdown: &str) -> anyhow::Result<()> {
        let rec = &self.rec;
        rec.log_static("/pack", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
        let classes: Vec<(u16, &str, rerun::datatypes::Rgba32)> = BondState::ALL
            .iter()
            .map(|s| {
                let c = match s {
                    BondState::Contact => [255, 236, 150],
                    BondState::Intact => [120, 200, 120],
                    BondState::BrokenAtCentre => [230, 40, 40],
                    BondState::BrokenAtContactEdge => [255, 150, 0],
                    BondState::BrokenAtCementEdge => [200, 60, 220],
                    BondState::BrokenInside => [60, 120, 255],
                    BondState::BrokenByCrushing => [90, 90, 90],
                    BondState::BrokenAsAWhole => [150, 100, 60],
                };
                (*s as u16, s.label(), rerun::datatypes::Rgba32::from_rgb(c[0], c[1], c[2]))
            })
            .collect();
        rec.log_static("/pack/bonds", &rerun::AnnotationContext::new(classes))?;
        let series = |path: &str, name: &str, rgb: [u8; 3]| -> anyhow::Result<()> {
            rec.log_static(
                path,
                &rerun::SeriesLines::new()
                    .with_names([name])
                    .with_colors([rerun::Color::from_rgb(rgb[0], rgb[1], rgb[2])])
                    .with_widths([2.0]),
            )?;
            Ok(())
        };
        series("/plots/pressure/MPa", "pressure (MPa)", [230, 90, 60])?;
        series("/plots/porosity", "porosity", [80, 160, 230])?;
        series("/plots/coordination/all", "coordination Z", [120, 200, 120])?;
        series("/plots/coordination/mechanical", "mechanical Z (no rattlers)", [40, 130, 60])?;
        series("/plots/damage/crushed_grains", "crushed grains", [255, 160, 40])?;
        series("/plots/damage/broken_bonds", "broken bonds", [200, 60, 220])?;
        series("/plots/energy/kinetic_J", "kinetic energy (J)", [200, 200, 80])?;
        series("/plots/energy/elastic_J", "elastic energy (J)", [160, 120, 220])?;
        series("/plots/unbalanced_force", "unbalanced force ratio", [180, 180, 180])?;
        rec.log_static("/about", &rerun::TextDocument::from_markdown(about_markdown))?;
        self.blueprint().send(rec, BlueprintActivation { make_active: true, make_default: true })?;
        Ok(())
    }

    /// Two 3D views (grains; force network) above a row of plots.
    fn blueprint(&self) -> Blueprint {
        let grains = Spatial3DView::new(format!("Grains, mm (colour: {})", self.options.color_by.label()))
            .with_origin("/pack")
            .with_contents(["+ $origin/grains", "+ $origin/crushed", "+ $origin/cell"]);
        let network = Spatial3DView::new("Force network and bonds, mm").with_origin("/pack").with_contents([
            "+ $origin/contacts",
            "+ $origin/bonds",
            "+ $origin/cell",
        ]);
        let plot = |name: &str, origin: &str| TimeSeriesView::new(name).with_origin(origin).into();
        let plots = Horizontal::new([
            plot("Pressure (MPa)", "/plots/pressure"),
            plot("Porosity", "/plots/porosity"),
            plot("Coordination", "/plots/coordination"),
            plot("Damage (crushed grains, broken bonds)", "/plots/damage"),
        ]);
        // the 3D views side by side above a row of plots: landscape views, so the default
        // camera (framed on the vertical field of view) shows the whole cell
        Blueprint::new(
            Vertical::new([Horizontal::new([grains.into(), network.into()]).into(), plots.into()])
                .with_row_shares([0.64, 0.36]),
        )
        .with_blueprint_panel(BlueprintPanel::from_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::from_state(PanelState::Collapsed))
        .with_time_panel(TimePanel::new().with_state(PanelState::Collapsed).with_timeline("sim_time"))
    }

    /// Log one frame on the `step` and `sim_time` timelines.
    pub fn log_frame(&mut self, f: &Frame) -> anyhow::Result<()> {
        let rec = &self.rec;
        let p = &f.particles;
        rec.set_time_sequence("step", p.step as i64);
        rec.set_duration_secs("sim_time", p.time);
        let n = f.len();
        let network = f.contact_geometry();
        let positions: Vec<[f32; 3]> = (0..n).map(|i| f.position(i).map(|x| (x * MM) as f32)).collect();
        let radii: Vec<f32> = p.radii.iter().map(|&r| (r * MM) as f32).collect();
        let colors: Vec<rerun::Color> = match self.options.color_by {
            ColorBy::Generation => p.generation.iter().map(|&g| generation_color(g)).collect(),
            by => {
                let field: Vec<f64> = if by == ColorBy::Speed {
                    (0..n).map(|i| f.speed(i)).collect()
                } else {
                    f.grain_pressure_of(&network)
                };
                let top = quantile(&field, 0.98);
                let top = if top > 0.0 { top } else { 1.0 };
                field
                    .iter()
                    .map(|&v| srgb(ViridisRGB.get_color_normalized(v.min(top) as f32, 0.0, top as f32)))
                    .collect()
            }
        };
        rec.log(
            "/pack/grains",
            &rerun::Points3D::new(positions.iter().copied()).with_radii(radii).with_colors(colors),
        )?;
        let crushed: Vec<usize> = (0..n).filter(|&i| p.generation[i] > 0).collect();
        rec.log(
            "/pack/crushed",
            &rerun::Points3D::new(crushed.iter().map(|&i| positions[i]))
                .with_radii(crushed.iter().map(|&i| (1.05 * p.radii[i] * MM) as f32))
                .with_colors(crushed.iter().map(|&i| generation_color(p.generation[i]))),
        )?;
        self.log_network(f, network, &positions)?;
        // the outline's 12 edges (a sheared cell drawn sheared)
        let corners = f.cell_corners().map(|c| c.map(|x| (x * MM) as f32));
        rec.log(
            "/pack/cell",
            &rerun::LineStrips3D::new(CELL_EDGES.iter().map(|[a, b]| [corners[*a], corners[*b]]))
                .with_colors([rerun::Color::from_rgb(200, 200, 200)])
                .with_radii([rerun::components::Radius::new_ui_points(1.0)]),
        )?;
        if let Some(s) = &f.series {
            let scalar = |path: &str, v: f64| rec.log(path, &rerun::Scalars::single(v));
            scalar("/plots/pressure/MPa", s.pressure / 1e6)?;
            scalar("/plots/porosity", s.porosity)?;
            scalar("/plots/coordination/all", s.coordination)?;
            scalar("/plots/coordination/mechanical", s.mechanical_coordination)?;
            scalar("/plots/damage/crushed_grains", s.crushed_grains as f64)?;
            scalar("/plots/damage/broken_bonds", s.broken_bonds as f64)?;
            scalar("/plots/energy/kinetic_J", s.kinetic_energy)?;
            scalar("/plots/energy/elastic_J", s.elastic_energy)?;
            scalar("/plots/unbalanced_force", s.unbalanced_force_ratio)?;
        }
        Ok(())
    }

    /// Contacts (the strongest `max_contacts`) and bonds as segments from grain to partner.
    fn log_network(&self, f: &Frame, mut all: Vec<ContactGeometry>, positions: &[[f32; 3]]) -> anyhow::Result<()> {
        let mut contacts: Vec<ContactGeometry> = std::mem::take(&mut all);
        let mut bonds = f.bond_geometry();
        if contacts.len() > self.options.max_contacts {
            let k = self.options.max_contacts;
            contacts.select_nth_unstable_by(k, |a, b| b.normal_force.total_cmp(&a.normal_force));
            contacts.truncate(k);
        }
        let forces: Vec<f64> = contacts.iter().map(|c| c.normal_force).collect();
        let top = quantile(&forces, 0.98);
        let top = if top > 0.0 { top } else { 1.0 };
        let mean_radius = MM * f.particles.radii.iter().sum::<f64>() / f.len().max(1) as f64;
        let segment = |c: &ContactGeometry| {
            let a = positions[c.i];
            let b = [0, 1, 2].map(|d| a[d] + (c.branch[d] * MM) as f32);
            vec![a, b]
        };
        self.rec.log(
            "/pack/contacts",
            &rerun::LineStrips3D::new(contacts.iter().map(segment))
                .with_radii(
                    contacts.iter().map(|c| (mean_radius * (0.02 + 0.15 * (c.normal_force / top).min(1.5))) as f32),
                )
                .with_colors(contacts.iter().map(|c| force_color(c.normal_force / top))),
        )?;
        bonds.truncate(self.options.max_contacts);
        self.rec.log(
            "/pack/bonds",
            &rerun::LineStrips3D::new(bonds.iter().map(segment))
                .with_radii(bonds.iter().map(|_| (0.15 * mean_radius) as f32))
                .with_class_ids(bonds.iter().map(|c| c.bond_state as u16)),
        )?;
        Ok(())
    }

    /// A line in the stage log from an end-of-stage summary (`StageReport` as JSON), at the
    /// step and time the stage ended.
    pub fn log_stage(&self, report: &serde_json::Value) -> anyhow::Result<()> {
        let num = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
        self.rec.set_time_sequence("step", report["steps"].as_u64().unwrap_or(0) as i64);
        self.rec.set_duration_secs("sim_time", num(&report["time"]));
        let text = format!(
            "stage {} ({}): target {:.3e} Pa, reached {:.3e} Pa, porosity {:.4}, coordination {:.3}",
            report["stage"].as_u64().unwrap_or(0),
            report["kind"].as_str().unwrap_or("?"),
            num(&report["target_pressure"]),
            num(&report["measures"]["pressure"]),
            num(&report["measures"]["porosity"]),
            num(&report["measures"]["coordination"]),
        );
        self.rec.log("/log/stages", &rerun::TextLog::new(text).with_level(rerun::TextLogLevel::INFO))?;
        Ok(())
    }

    /// Flush everything; a saved recording gets its final name.
    /// Flush and close the stream. A stream to a viewer waits at most [`FLUSH_TIMEOUT`]: with
    /// no viewer listening it says so instead of hanging (the run's own outputs are written
    /// before this is called).
    pub fn finish(self) -> anyhow::Result<()> {
        if let Some(url) = &self.connect {
            if let Err(e) = self.rec.flush_with_timeout(FLUSH_TIMEOUT) {
                let msg = format!(
                    "no Rerun viewer took the stream at {url} within {} s ({e}); start one with `rerun` \
                     (pip install rerun-sdk=={RERUN_VERSION}; it listens on 127.0.0.1:9876), then replay the \
                     run with `cemdem view DIR/trajectory.mcap --connect 127.0.0.1:9876`",
                    FLUSH_TIMEOUT.as_secs()
                );
                // closing a stream that no one reads would wait for it again: let the process end drop it
                std::mem::forget(self.rec);
                anyhow::bail!(msg);
            }
            drop(self.rec);
            return Ok(());
        }
        self.rec.flush_blocking().map_err(|e| anyhow::anyhow!("flushing the Rerun stream failed: {e}"))?;
        drop(self.rec);
        if let Some((partial, path)) = self.save {
            std::fs::rename(&partial, &path)
                .with_context(|| format!("cannot rename {} to {}", partial.display(), path.display()))?;
        }
        Ok(())
    }
}

fn partial_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(".partial");
    path.with_file_name(name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantile_ignores_non_finite_values() {
        assert_eq!(quantile(&[1.0, f64::NAN, 3.0, 2.0], 1.0), 3.0);
        assert_eq!(quantile(&[], 0.5), 0.0);
    }
}

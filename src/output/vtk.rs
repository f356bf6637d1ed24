//! VTK export of a recorded trajectory for ParaView and OVITO, in the layout of YADE's
//! `VTKRecorder` (grains, interactions and the box as separate data sets). Per frame `k`:
//!
//! * `frame_k.vtu` — the grains: one point and one vertex cell per grain, with the point
//!   fields `radius` (m), `velocity` (m/s), `angular_velocity` (rad/s), `force` (the net force
//!   on the grain, N), `stress` (the grain's average stress tensor, the symmetric part of
//!   `(1/V) Σ f ⊗ x`, nine components, Pa, compression positive), `grain_pressure` (its trace / 3, Pa), `id`,
//!   `generation` (0 intact, ≥ 1 fragment) and `parent_id`. Fields a trajectory written by an
//!   older version lacks are left out.
//! * `contacts_k.vtu` — the contact and bond network as line cells with the cell fields
//!   `normal_force` (N, compression positive; 0 on bond lines), `bond_state` (0 a contact
//!   without cement, else the bond's state code), `id_i`, `id_j` and `periodic`. A pair whose
//!   minimum image crosses a periodic face is drawn as two half lines, each from one grain
//!   to the middle of the branch towards its partner's image (as OVITO draws periodic bonds),
//!   both with `periodic = 1`; the others are one line between the two centres.
//! * `cell_k.vtu` — the periodic cell's outline, 12 line cells (a sheared cell is drawn
//!   sheared).
//!
//! and, for the whole run, `trajectory.pvd` (every frame, the three files as parts 0, 1, 2
//! of each time step) and `stage_ends.pvd` (only the frames that end a stage: the
//! equilibrated states). With `stage_ends_only` only those frames are written. Each `.vtu`
//! carries `TimeValue` (s) and `step` as field data.
//!
//! Data arrays are binary (`format="binary"`: base64 of a UInt64 byte count followed by the
//! little-endian values): 10.7 characters per Float64 where ASCII takes up to 24, and no
//! text formatting; the test reads them back with Python's `meshio`. Hand-written XML (vtkio 0.6 pulls
//! nom 3 and other unmaintained crates).

use super::frame::{Frame, CELL_EDGES};
use super::trajectory::Trajectory;
use anyhow::Context;
use base64::Engine as _;
use std::fmt::Write as _;
use std::path::Path;

/// Which frames [`export`] writes.
#[derive(Clone, Copy, Debug, Default)]
pub struct ExportOptions {
    /// only the frames that end a stage (the `/stages` reports' steps)
    pub stage_ends_only: bool,
    pub quiet: bool,
}

/// What [`export`] wrote.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ExportCount {
    /// frames written (`frame_k.vtu`, with their contacts and cell files)
    pub frames: usize,
    /// of which end a stage
    pub stage_ends: usize,
}

/// Export the particle frames of `mcap_path` into `out_dir`. A truncated trajectory exports
/// its complete frames and reports where it stopped.
pub fn export(mcap_path: &Path, out_dir: &Path, options: ExportOptions) -> anyhow::Result<ExportCount> {
    if !mcap_path.is_file() {
        anyhow::bail!("cannot read {}: no such file", mcap_path.display());
    }
    let file = Trajectory::open(mcap_path)?;
    let bar = (!options.quiet).then(|| crate::progress::frames_bar("exporting", file.frame_count()));
    std::fs::create_dir_all(out_dir).with_context(|| format!("cannot create {}", out_dir.display()))?;
    let mut all = Collection::default();
    let mut ends = Collection::default();
    let mut read = 0u64;
    let info = file.for_each_frame(|f| {
        read += 1;
        if let Some(b) = &bar {
            b.set_position(read);
        }
        if options.stage_ends_only && f.stage_end.is_none() {
            return Ok(());
        }
        let k = all.frames;
        let names = [format!("frame_{k:05}.vtu"), format!("contacts_{k:05}.vtu"), format!("cell_{k:05}.vtu")];
        write_grains(&out_dir.join(&names[0]), &f)?;
        write_network(&out_dir.join(&names[1]), &f)?;
        write_cell(&out_dir.join(&names[2]), &f)?;
        let label = f.stage_end.as_ref().map(|r| {
            format!("stage {} ({}) ends", r["stage"].as_u64().unwrap_or(0), r["kind"].as_str().unwrap_or("?"))
        });
        all.push(f.particles.time, &names, label.as_deref());
        if let Some(label) = label {
            ends.push(f.particles.time, &names, Some(&label));
        }
        Ok(())
    })?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    if let Some(why) = &info.truncated {
        eprintln!(
            "warning: {} ends early ({why}); exported the {} complete frames before it",
            mcap_path.display(),
            all.frames
        );
    }
    let (frames, stage_ends) = (all.frames, ends.frames);
    crate::output::atomic::write_bytes(&out_dir.join("trajectory.pvd"), all.finish().as_bytes())?;
    crate::output::atomic::write_bytes(&out_dir.join("stage_ends.pvd"), ends.finish().as_bytes())?;
    Ok(ExportCount { frames, stage_ends })
}

/// A `.pvd` time series: three parts per time step.
#[derive(Default)]
struct Collection {
    xml: String,
    frames: usize,
}

impl Collection {
    fn push(&mut self, time: f64, files: &[String; 3], label: Option<&str>) {
        if let Some(l) = label {
            let _ = writeln!(self.xml, "<!-- {l} -->");
        }
        for (part, file) in files.iter().enumerate() {
            let _ = writeln!(self.xml, "<DataSet timestep=\"{time:e}\" part=\"{part}\" file=\"{file}\"/>");
        }
        self.frames += 1;
    }

    fn finish(self) -> String {
        format!(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n{}</Collection>\n</VTKFile>\n",
            self.xml
        )
    }
}

/// Little-endian scalar types of the data arrays.
trait VtkScalar: Copy {
    const NAME: &'static str;
    fn put(self, out: &mut Vec<u8>);
}

macro_rules! vtk_scalar {
    ($t:ty, $name:literal) => {
        impl VtkScalar for $t {
            const NAME: &'static str = $name;
            fn put(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
        }
    };
}
vtk_scalar!(f64, "Float64");
vtk_scalar!(i64, "Int64");
vtk_scalar!(i32, "Int32");
vtk_scalar!(u8, "UInt8");

/// One `<DataArray>` in VTK's inline binary encoding: base64 of the byte count (UInt64, as
/// `header_type` says) followed by the values.
fn data_array<T: VtkScalar>(x: &mut String, name: Option<&str>, components: usize, values: &[T]) {
    let mut raw = Vec::with_capacity(8 + std::mem::size_of_val(values));
    raw.extend_from_slice(&(std::mem::size_of_val(values) as u64).to_le_bytes());
    for v in values {
        v.put(&mut raw);
    }
    let name = name.map(|n| format!(" Name=\"{n}\"")).unwrap_or_default();
    let components = if components > 1 { format!(" NumberOfComponents=\"{components}\"") } else { String::new() };
    let _ = writeln!(
        x,
        "<DataArray type=\"{}\"{name}{components} format=\"binary\">{}</DataArray>",
        T::NAME,
        base64::engine::general_purpose::STANDARD.encode(&raw)
    );
}

/// An unstructured grid: points, cells of one kind (VTK type `cell_type`, `corners` points
/// each), and the arrays that `point_data` and `cell_data` write.
struct Grid<'a> {
    points: &'a [f64],
    connectivity: &'a [i64],
    corners: usize,
    cell_type: u8,
    time: f64,
    step: u64,
}

impl Grid<'_> {
    fn write(
        &self,
        path: &Path,
        point_data: impl FnOnce(&mut String),
        cell_data: impl FnOnce(&mut String),
    ) -> anyhow::Result<()> {
        let n_points = self.points.len() / 3;
        let n_cells = self.connectivity.len() / self.corners;
        let mut x = String::new();
        let _ = writeln!(
            x,
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<UnstructuredGrid>\n<FieldData>"
        );
        let _ = writeln!(
            x,
            "<DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">{:e}</DataArray>",
            self.time
        );
        let _ = writeln!(
            x,
            "<DataArray type=\"Int64\" Name=\"step\" NumberOfTuples=\"1\" format=\"ascii\">{}</DataArray>",
            self.step
        );
        let _ = writeln!(x, "</FieldData>\n<Piece NumberOfPoints=\"{n_points}\" NumberOfCells=\"{n_cells}\">");
        let _ = writeln!(x, "<PointData>");
        point_data(&mut x);
        let _ = writeln!(x, "</PointData>\n<CellData>");
        cell_data(&mut x);
        let _ = writeln!(x, "</CellData>\n<Points>");
        data_array(&mut x, None, 3, self.points);
        let _ = writeln!(x, "</Points>\n<Cells>");
        data_array(&mut x, Some("connectivity"), 1, self.connectivity);
        let offsets: Vec<i64> = (1..=n_cells as i64).map(|k| k * self.corners as i64).collect();
        data_array(&mut x, Some("offsets"), 1, &offsets);
        data_array(&mut x, Some("types"), 1, &vec![self.cell_type; n_cells]);
        let _ = writeln!(x, "</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>");
        crate::output::atomic::write_bytes(path, x.as_bytes())
    }
}

const VTK_VERTEX: u8 = 1;
const VTK_LINE: u8 = 3;

fn write_grains(path: &Path, f: &Frame) -> anyhow::Result<()> {
    let p = &f.particles;
    let n = f.len();
    let connectivity: Vec<i64> = (0..n as i64).collect();
    let grid = Grid {
        points: &p.positions,
        connectivity: &connectivity,
        corners: 1,
        cell_type: VTK_VERTEX,
        time: p.time,
        step: p.step,
    };
    grid.write(
        path,
        |x| {
            data_array(x, Some("radius"), 1, &p.radii);
            data_array(x, Some("velocity"), 3, &p.velocities);
            if p.angular_velocities.len() == 3 * n {
                data_array(x, Some("angular_velocity"), 3, &p.angular_velocities);
            }
            if p.forces.len() == 3 * n {
                data_array(x, Some("force"), 3, &p.forces);
            }
            let pressure = if p.stresses.len() == 6 * n {
                // Voigt xx yy zz yz xz xy → the nine components ParaView reads as a tensor
                let full: Vec<f64> = p
                    .stresses
                    .chunks_exact(6)
                    .flat_map(|v| [v[0], v[5], v[4], v[5], v[1], v[3], v[4], v[3], v[2]])
                    .collect();
                data_array(x, Some("stress"), 9, &full);
                p.stresses.chunks_exact(6).map(|s| (s[0] + s[1] + s[2]) / 3.0).collect()
            } else {
                f.grain_pressure_of(&f.contact_geometry())
            };
            data_array(x, Some("grain_pressure"), 1, &pressure);
            data_array(x, Some("id"), 1, &p.ids.iter().map(|&i| i as i64).collect::<Vec<_>>());
            data_array(x, Some("generation"), 1, &p.generation.iter().map(|&g| g as i32).collect::<Vec<_>>());
            if p.parent_ids.len() == n {
                data_array(x, Some("parent_id"), 1, &p.parent_ids.iter().map(|&i| i as i64).collect::<Vec<_>>());
            }
        },
        |_| {},
    )
}

/// The contact and bond network of a frame as line segments (see the module's doc).
#[derive(Default)]
struct Network {
    points: Vec<f64>,
    normal_force: Vec<f64>,
    bond_state: Vec<u8>,
    id_i: Vec<i64>,
    id_j: Vec<i64>,
    periodic: Vec<u8>,
}

impl Network {
    fn segment(&mut self, from: [f64; 3], to: [f64; 3], ids: (u64, u64), force: f64, state: u8, periodic: bool) {
        self.points.extend(from);
        self.points.extend(to);
        self.normal_force.push(force);
        self.bond_state.push(state);
        self.id_i.push(ids.0 as i64);
        self.id_j.push(ids.1 as i64);
        self.periodic.push(u8::from(periodic));
    }

    /// The pair (i, j): one line, or two half lines when its minimum image crosses a face.
    fn pair(&mut self, f: &Frame, i: usize, j: usize, force: f64, state: u8) {
        let (a, b) = (f.position(i), f.position(j));
        let branch = f.branch(i, j);
        let ids = (f.particles.ids[i], f.particles.ids[j]);
        let scale = f.particles.cell_lengths.iter().cloned().fold(0.0, f64::max);
        let direct = (0..3).all(|k| (a[k] + branch[k] - b[k]).abs() <= 1e-9 * scale);
        if direct {
            self.segment(a, b, ids, force, state, false);
        } else {
            let half = branch.map(|x| 0.5 * x);
            self.segment(a, [a[0] + half[0], a[1] + half[1], a[2] + half[2]], ids, force, state, true);
            self.segment(b, [b[0] - half[0], b[1] - half[1], b[2] - half[2]], ids, force, state, true);
        }
    }
}

fn write_network(path: &Path, f: &Frame) -> anyhow::Result<()> {
    let mut net = Network::default();
    for c in &f.contact_geometry() {
        net.pair(f, c.i, c.j, c.normal_force, 0);
    }
    for c in &f.bond_geometry() {
        net.pair(f, c.i, c.j, 0.0, c.bond_state);
    }
    let connectivity: Vec<i64> = (0..(net.points.len() / 3) as i64).collect();
    let grid = Grid {
        points: &net.points,
        connectivity: &connectivity,
        corners: 2,
        cell_type: VTK_LINE,
        time: f.particles.time,
        step: f.particles.step,
    };
    grid.write(
        path,
        |_| {},
        |x| {
            data_array(x, Some("normal_force"), 1, &net.normal_force);
            data_array(x, Some("bond_state"), 1, &net.bond_state);
            data_array(x, Some("id_i"), 1, &net.id_i);
            data_array(x, Some("id_j"), 1, &net.id_j);
            data_array(x, Some("periodic"), 1, &net.periodic);
        },
    )
}

/// The cell's outline: its 8 corners and 12 edges ([`Frame::cell_corners`], [`CELL_EDGES`]).
fn write_cell(path: &Path, f: &Frame) -> anyhow::Result<()> {
    let points: Vec<f64> = f.cell_corners().iter().flatten().copied().collect();
    let connectivity: Vec<i64> = CELL_EDGES.iter().flatten().map(|&c| c as i64).collect();
    let grid = Grid {
        points: &points,
        connectivity: &connectivity,
        corners: 2,
        cell_type: VTK_LINE,
        time: f.particles.time,
        step: f.particles.step,
    };
    grid.write(path, |_| {}, |_| {})
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::frame::two_grains;

    /// A contact inside the cell is one line between the centres; one across the x face is two
    /// half lines from each grain towards its partner's image, meeting the face from both sides.
    #[test]
    fn a_contact_across_a_periodic_face_is_drawn_as_two_half_lines_to_the_image() {
        let mut net = Network::default();
        let inside = two_grains(vec![0.45, 0.5, 0.5, 0.55, 0.5, 0.5], [0.0; 3]);
        net.pair(&inside, 0, 1, 1.0, 0);
        assert_eq!(net.periodic, [0]);
        assert_eq!(net.points, [0.45, 0.5, 0.5, 0.55, 0.5, 0.5]);
        let mut net = Network::default();
        let across = two_grains(vec![0.05, 0.5, 0.5, 0.95, 0.5, 0.5], [0.0; 3]);
        net.pair(&across, 0, 1, 1.0, 0);
        assert_eq!(net.periodic, [1, 1]);
        let p = &net.points;
        // grain at 0.05 towards the image at −0.05: the half line ends on the face x = 0
        assert!((p[0] - 0.05).abs() < 1e-15 && p[3].abs() < 1e-15, "{p:?}");
        assert!((p[6] - 0.95).abs() < 1e-15 && (p[9] - 1.0).abs() < 1e-15, "{p:?}");
        assert_eq!(net.id_i, [7, 7]);
    }

    /// In a sheared cell the minimum image follows the tilted edge: grains at the bottom and top
    /// of a cell with xz tilt 0.3 are neighbours through the z face shifted by the tilt.
    #[test]
    fn a_sheared_cell_uses_the_tilted_minimum_image_and_outline() {
        let f = two_grains(vec![0.35, 0.5, 0.02, 0.05, 0.5, 0.98], [0.0, 0.3, 0.0]);
        let b = f.branch(0, 1);
        // 0.05 − 0.35 − 0.3 (the z image shift carries the tilt) = −0.6 → +0.4 after x wrap
        assert!((b[0] - 0.4).abs() < 1e-12 && b[1].abs() < 1e-12 && (b[2] + 0.04).abs() < 1e-12, "{b:?}");
        let edges = f.cell_edges();
        assert_eq!(edges[2], [0.3, 0.0, 1.0]);
    }
}

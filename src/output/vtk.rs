//! VTK export of a recorded trajectory for ParaView and OVITO: one `.vtu` (XML unstructured
//! grid, ASCII) per frame — particles as vertex cells with `radius`, `velocity`,
//! `angular_velocity`, `id`,
//! `generation`, `grain_pressure` (mean stress in the grain, Pa); contacts as line cells with `normal_force` — and a `.pvd` time series.
//! Hand-written XML (vtkio 0.6 pulls nom 3 and other unmaintained crates); the test reads the
//! files back with Python's `meshio`.

use super::frame::Frame;
use super::trajectory::Trajectory;
use anyhow::Context;
use std::fmt::Write as _;
use std::path::Path;

/// Export every particle frame of `mcap_path` into `out_dir`; returns the number of frames.
/// A truncated trajectory exports its complete frames and reports where it stopped.
pub fn export(mcap_path: &Path, out_dir: &Path, quiet: bool) -> anyhow::Result<usize> {
    if !mcap_path.is_file() {
        anyhow::bail!("cannot read {}: no such file", mcap_path.display());
    }
    let file = Trajectory::open(mcap_path)?;
    let bar = (!quiet).then(|| crate::progress::frames_bar("exporting", file.frame_count()));
    std::fs::create_dir_all(out_dir).with_context(|| format!("cannot create {}", out_dir.display()))?;
    let mut pvd =
        String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n");
    let mut k = 0usize;
    let info = file.for_each_frame(|f| {
        let name = format!("frame_{k:05}.vtu");
        write_vtu(&out_dir.join(&name), &f)?;
        let _ = writeln!(pvd, "<DataSet timestep=\"{:e}\" part=\"0\" file=\"{name}\"/>", f.particles.time);
        k += 1;
        if let Some(b) = &bar {
            b.set_position(k as u64);
        }
        Ok(())
    })?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    if let Some(why) = &info.truncated {
        eprintln!("warning: {} ends early ({why}); exported the {k} complete frames before it", mcap_path.display());
    }
    pvd.push_str("</Collection>\n</VTKFile>\n");
    crate::output::atomic::write_bytes(&out_dir.join("trajectory.pvd"), pvd.as_bytes())?;
    Ok(k)
}

fn join<T: std::fmt::Display>(v: impl Iterator<Item = T>) -> String {
    let mut s = String::new();
    for (i, x) in v.enumerate() {
        if i > 0 {
            s.push(' ');
        }
        let _ = write!(s, "{x}");
    }
    s
}

fn write_vtu(path: &Path, f: &Frame) -> anyhow::Result<()> {
    let n = f.len();
    // contacts as lines, except those that cross a periodic face (they would span the box)
    let contacts = f.contact_geometry();
    let mut lines = Vec::new();
    for c in &contacts {
        let (a, b) = (f.position(c.i), f.position(c.j));
        let crosses = (0..3).any(|k| (a[k] - b[k]).abs() > 0.5 * f.particles.cell_lengths[k]);
        if !crosses {
            lines.push((c.i, c.j, c.normal_force));
        }
    }
    // bonds (intact and broken) as line cells with their state code
    let mut bond_lines = Vec::new();
    for c in &f.bond_geometry() {
        let (a, b) = (f.position(c.i), f.position(c.j));
        let crosses = (0..3).any(|k| (a[k] - b[k]).abs() > 0.5 * f.particles.cell_lengths[k]);
        if !crosses {
            bond_lines.push((c.i, c.j, c.bond_state));
        }
    }
    let p = &f.particles;
    let cells = n + lines.len() + bond_lines.len();
    let mut x = String::new();
    let _ = writeln!(x, "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<UnstructuredGrid>\n<Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{cells}\">");
    let _ = writeln!(x, "<PointData Scalars=\"radius\">");
    let _ = writeln!(
        x,
        "<DataArray type=\"Float64\" Name=\"radius\" format=\"ascii\">{}</DataArray>",
        join(p.radii.iter())
    );
    let _ = writeln!(
        x,
        "<DataArray type=\"Float64\" Name=\"velocity\" NumberOfComponents=\"3\" format=\"ascii\">{}</DataArray>",
        join(p.velocities.iter())
    );
    if p.angular_velocities.len() == 3 * n {
        let _ = writeln!(
            x,
            "<DataArray type=\"Float64\" Name=\"angular_velocity\" NumberOfComponents=\"3\" format=\"ascii\">{}</DataArray>",
            join(p.angular_velocities.iter())
        );
    }
    let _ = writeln!(x, "<DataArray type=\"Int64\" Name=\"id\" format=\"ascii\">{}</DataArray>", join(p.ids.iter()));
    let _ = writeln!(
        x,
        "<DataArray type=\"Int32\" Name=\"generation\" format=\"ascii\">{}</DataArray>",
        join(p.generation.iter())
    );
    if p.parent_ids.len() == p.ids.len() {
        let _ = writeln!(
            x,
            "<DataArray type=\"Int64\" Name=\"parent_id\" format=\"ascii\">{}</DataArray>",
            join(p.parent_ids.iter())
        );
    }
    let _ = writeln!(
        x,
        "<DataArray type=\"Float64\" Name=\"grain_pressure\" format=\"ascii\">{}</DataArray>",
        join(f.grain_pressure_of(&contacts).iter())
    );
    let _ = writeln!(x, "</PointData>\n<CellData>");
    let forces = std::iter::repeat_n(0.0, n).chain(lines.iter().map(|l| l.2)).chain(bond_lines.iter().map(|_| 0.0));
    let _ =
        writeln!(x, "<DataArray type=\"Float64\" Name=\"normal_force\" format=\"ascii\">{}</DataArray>", join(forces));
    let states = std::iter::repeat_n(0u8, n + lines.len()).chain(bond_lines.iter().map(|l| l.2));
    let _ = writeln!(x, "<DataArray type=\"UInt8\" Name=\"bond_state\" format=\"ascii\">{}</DataArray>", join(states));
    let _ = writeln!(x, "</CellData>\n<Points>");
    let _ = writeln!(
        x,
        "<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">{}</DataArray>",
        join(p.positions.iter())
    );
    let _ = writeln!(x, "</Points>\n<Cells>");
    let conn = (0..n)
        .map(|i| i.to_string())
        .chain(lines.iter().map(|l| format!("{} {}", l.0, l.1)))
        .chain(bond_lines.iter().map(|l| format!("{} {}", l.0, l.1)));
    let _ = writeln!(x, "<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">{}</DataArray>", join(conn));
    let offsets = (1..=n).chain((1..=lines.len() + bond_lines.len()).map(|k| n + 2 * k));
    let _ = writeln!(x, "<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">{}</DataArray>", join(offsets));
    let types = std::iter::repeat_n(1u8, n).chain(std::iter::repeat_n(3u8, lines.len() + bond_lines.len()));
    let _ = writeln!(x, "<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">{}</DataArray>", join(types));
    let _ = writeln!(x, "</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>");
    crate::output::atomic::write_bytes(path, x.as_bytes())
}

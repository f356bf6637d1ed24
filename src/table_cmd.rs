//! `cemdem table build | query | info`: stiffness tables on disk.

use crate::contact_cmd::input_error;
use crate::units::{parse_quantity, Dimension};
use crate::InputError;
use clap::{Args, Subcommand};
use contact_laws::table::{ContactTable, TableError, TableKey};
use contact_laws::{Elastic, Geometry, Mode};
use serde_json::json;
use std::path::{Path, PathBuf};

#[derive(Subcommand, Debug)]
pub enum TableCommand {
    /// Build the table of one grain/cement pair (parallel; progress bar on stderr)
    Build(BuildArgs),
    /// Interpolate one bond's properties from a table file
    Query(QueryArgs),
    /// Describe a table file: materials, grids, measured interpolation error, checksum
    Info {
        /// Table file
        file: PathBuf,
    },
}

#[derive(Args, Debug)]
pub struct BuildArgs {
    /// Grain shear modulus G [Pa; suffixes accepted], > 0
    #[arg(long, value_name = "PA", allow_hyphen_values = true)]
    grain_shear_modulus: String,
    /// Grain Poisson's ratio, −1 < ν < 0.5
    #[arg(long, value_name = "NU", allow_hyphen_values = true)]
    grain_poisson: String,
    /// Cement shear modulus Gc [Pa], > 0
    #[arg(long, value_name = "PA", allow_hyphen_values = true)]
    cement_shear_modulus: String,
    /// Cement Poisson's ratio, −1 < νc < 0.5
    #[arg(long, value_name = "NU", allow_hyphen_values = true)]
    cement_poisson: String,
    /// Output file (JSON; written atomically)
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Grid-size multiplier, 1..=8 (1: 14 × 20 × 14 nodes, builds in seconds)
    #[arg(long, default_value_t = 1, value_name = "N")]
    resolution: usize,
}

#[derive(Args, Debug)]
pub struct QueryArgs {
    /// Table file
    file: PathBuf,
    /// Grain radius R [m; suffixes accepted] (for unequal grains: 2R1R2/(R1+R2))
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    grain_radius: String,
    /// Cement radius b [m]
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    cement_radius: String,
    /// Direct-contact radius a [m] (precompacted grains)
    #[arg(long, value_name = "M", conflicts_with = "gap", allow_hyphen_values = true)]
    contact_radius: Option<String>,
    /// Minimum half-gap h0 [m] (separated grains)
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    gap: Option<String>,
    /// Print JSON
    #[arg(long)]
    json: bool,
}

fn quantity(flag: &str, text: &str, dim: Dimension) -> anyhow::Result<f64> {
    Ok(parse_quantity(text, dim).map_err(|e| InputError(format!("{flag}: {e}")))?.si)
}

fn table_error(e: TableError) -> anyhow::Error {
    match e {
        TableError::Contact(c) => input_error(c),
        other => InputError(other.to_string()).into(),
    }
}

pub fn run(cmd: &TableCommand) -> anyhow::Result<()> {
    match cmd {
        TableCommand::Build(a) => build(a),
        TableCommand::Query(q) => query(q),
        TableCommand::Info { file } => info(file),
    }
}

fn build(a: &BuildArgs) -> anyhow::Result<()> {
    let grain = Elastic::new(
        quantity("--grain-shear-modulus", &a.grain_shear_modulus, Dimension::Pressure)?,
        quantity("--grain-poisson", &a.grain_poisson, Dimension::Dimensionless)?,
    );
    let cement = Elastic::new(
        quantity("--cement-shear-modulus", &a.cement_shear_modulus, Dimension::Pressure)?,
        quantity("--cement-poisson", &a.cement_poisson, Dimension::Dimensionless)?,
    );
    // validate the materials through the solver's own checks (names the flag)
    let probe = contact_laws::CementedContact {
        grain,
        cement,
        grain_radius: 1.0,
        cement_radius: 0.5,
        geometry: Geometry::PointContact,
    };
    probe.validate().map_err(input_error)?;
    if !(1..=8).contains(&a.resolution) {
        return Err(
            InputError(format!("--resolution = {}: out of range; valid: 1 ≤ resolution ≤ 8", a.resolution)).into()
        );
    }
    let key = TableKey::new(grain, cement, a.resolution).map_err(input_error)?;
    crate::run_cmd::prepare_output_file("--out", &a.out)?;
    let bar = crate::progress::bar("building table", 0);
    let table = ContactTable::build(key, &|done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    table.save(&a.out).map_err(table_error)?;
    eprintln!("wrote {} ({:.1} s)", a.out.display(), table.payload.build_seconds);
    Ok(())
}

fn load(file: &Path) -> anyhow::Result<ContactTable> {
    ContactTable::load(file).map_err(table_error)
}

fn query(q: &QueryArgs) -> anyhow::Result<()> {
    let table = load(&q.file)?;
    let r = quantity("--grain-radius", &q.grain_radius, Dimension::Length)?;
    let b = quantity("--cement-radius", &q.cement_radius, Dimension::Length)?;
    let a = q.contact_radius.as_ref().map(|a| quantity("--contact-radius", a, Dimension::Length)).transpose()?;
    let h = q.gap.as_ref().map(|h| quantity("--gap", h, Dimension::Length)).transpose()?;
    let geometry = crate::contact_cmd::geometry_from_flags(r, b, a, h)?;
    // the same ranges as `cemdem contact` (the table's own range is checked by the lookup)
    contact_laws::CementedContact {
        grain: table.payload.key.grain,
        cement: table.payload.key.cement,
        grain_radius: r,
        cement_radius: b,
        geometry,
    }
    .validate()
    .map_err(crate::contact_cmd::input_error)?;
    let p = table.lookup(r, b, geometry).map_err(table_error)?;
    let err = table.interpolation_error(geometry);
    if q.json {
        let mode_json = |m: Mode| {
            let x = p.mode(m);
            json!({
                "stiffness": x.stiffness,
                "contact_stiffness": x.contact_stiffness,
                "max_at": x.max_at.name(),
                "r_max": x.r_max,
                "peak_to_mean": x.peak_to_mean,
                "tractions_per_unit_load": x.tractions,
            })
        };
        println!(
            "{}",
            json!({
                "normal": mode_json(Mode::Normal),
                "shear": mode_json(Mode::Shear),
                "torsion": mode_json(Mode::Torsion),
                "bending": mode_json(Mode::Bending),
                "interpolation_error": {
                    "held_out_points": err.held_out_points,
                    "max_stiffness_error": { "normal": err.max_stiffness_error[0], "shear": err.max_stiffness_error[1], "torsion": err.max_stiffness_error[2], "bending": err.max_stiffness_error[3] },
                    "peak_location_mismatch": err.peak_location_mismatch,
                },
                "geometry": geometry,
                "version": env!("CARGO_PKG_VERSION"),
            })
        );
    } else {
        let um = |x: f64| format!("{} µm", (x * 1e10).round() / 1e4);
        let geometry_text = match geometry {
            Geometry::PointContact => "point contact".to_string(),
            Geometry::Precompacted { contact_radius } => format!("direct contact a = {}", um(contact_radius)),
            Geometry::Separated { half_gap } => format!("half-gap h0 = {}", um(half_gap)),
        };
        println!("R = {}, b = {} (b/R = {:.4}), {geometry_text}", um(r), um(b), b / r);
        for m in Mode::ALL {
            let x = p.mode(m);
            let unit = if matches!(m, Mode::Normal | Mode::Shear) { "N/m" } else { "N·m/rad" };
            println!(
                "{:8} stiffness {:.6e} {unit:7}  contact {:.6e} {unit:7}  peak traction at {} = {:.3} × reference",
                m.name(),
                x.stiffness,
                x.contact_stiffness,
                x.max_at.name(),
                x.peak_to_mean
            );
        }
        println!(
            "(stiffness: per grain; contact: two grains in series, half of it. Reference traction: normal, shear the mean load/(πb²); torsion the rim stress 2M/(πb³) of a linear distribution; bending the outer-fibre stress 4M/(πb³))"
        );
        let e = err.max_stiffness_error;
        println!(
            "held-out interpolation error of the stiffnesses (max relative, over {} points): normal {:.1e}, shear {:.1e}, torsion {:.1e}, bending {:.1e}",
            err.held_out_points, e[0], e[1], e[2], e[3]
        );
    }
    Ok(())
}

fn info(file: &Path) -> anyhow::Result<()> {
    let t = load(file)?;
    let k = &t.payload.key;
    println!("table {}", file.display());
    println!("  format version   {}", k.format_version);
    println!("  grain            G = {:e} Pa, ν = {}", k.grain.shear_modulus, k.grain.poisson);
    println!("  cement           Gc = {:e} Pa, νc = {}", k.cement.shear_modulus, k.cement.poisson);
    println!(
        "  resolution       {} (b/R: {} nodes, a/b: {}, h0/R: {})",
        k.resolution,
        k.b_over_r.len(),
        k.a_over_b.len(),
        k.gap_over_r.len()
    );
    println!("  b/R range        [{:e}, {:e}]", k.b_over_r[0], k.b_over_r[k.b_over_r.len() - 1]);
    println!("  a/b range        [{}, {}]", k.a_over_b[0], k.a_over_b[k.a_over_b.len() - 1]);
    println!("  h0/R range       [{:e}, {:e}]", k.gap_over_r[0], k.gap_over_r[k.gap_over_r.len() - 1]);
    for (name, e) in [
        ("point", &t.payload.error_point),
        ("precompacted", &t.payload.error_precompacted),
        ("separated", &t.payload.error_separated),
    ] {
        println!(
            "  error {:13} max stiffness error (normal, shear, torsion, bending) = {:.1e} {:.1e} {:.1e} {:.1e} on {} held-out points; peak-location mismatch {:.1}%",
            name, e.max_stiffness_error[0], e.max_stiffness_error[1], e.max_stiffness_error[2], e.max_stiffness_error[3], e.held_out_points, 100.0 * e.peak_location_mismatch
        );
    }
    println!("  build time       {:.2} s", t.payload.build_seconds);
    println!("  checksum         sha256:{}", t.checksum);
    Ok(())
}

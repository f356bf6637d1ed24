//! `cemdem contact` and `cemdem contact-plot`: one cemented contact, solved and reported.

use crate::units::{parse_quantity, Dimension};
use crate::InputError;
use clap::Args;
use contact_laws::{
    solve, solve_cylinders, CementedContact, ContactError, Elastic, Geometry, Mode, ModeSolution, Parameter,
    SolverOptions,
};
use serde_json::json;

/// Flags shared by `contact` and `contact-plot`.
#[derive(Args, Debug, Clone)]
pub struct ContactArgs {
    /// Grain shear modulus G [Pa; suffixes GPa, MPa, kPa accepted], > 0
    #[arg(long, value_name = "PA", allow_hyphen_values = true)]
    pub grain_shear_modulus: String,
    /// Grain Poisson's ratio ν, −1 < ν < 0.5
    #[arg(long, value_name = "NU", allow_hyphen_values = true)]
    pub grain_poisson: String,
    /// Grain radius R [m; suffixes mm, um, cm accepted], > 0
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub grain_radius: String,
    /// Cement shear modulus Gc [Pa; suffixes accepted], > 0
    #[arg(long, value_name = "PA", allow_hyphen_values = true)]
    pub cement_shear_modulus: String,
    /// Cement Poisson's ratio νc, −1 < νc < 0.5
    #[arg(long, value_name = "NU", allow_hyphen_values = true)]
    pub cement_poisson: String,
    /// Radius b of the cemented disk [m], a < b < R
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub cement_radius: String,
    /// Radius a of the direct (Hertzian) contact formed before cementation [m]; 0 ≤ a < b (default 0)
    #[arg(long, value_name = "M", conflicts_with = "gap", allow_hyphen_values = true)]
    pub contact_radius: Option<String>,
    /// Minimum half-gap h0 between separated grains [m]; 0 ≤ h0 < R (default 0: point contact)
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub gap: Option<String>,
    /// Collocation nodes (16..=4000); default: automatic (192, more for extreme stiffness contrasts)
    #[arg(long, value_name = "N")]
    pub nodes: Option<usize>,
    /// Two cylinders in plane strain (paper Appendix A) instead of spheres: radii become the
    /// cylinder radius and the half-widths of the cemented strip and direct contact; stiffness
    /// is per unit length; normal and shear only
    #[arg(long)]
    pub cylinders: bool,
}

/// Parsed, SI-valued contact problem plus the notes of what was assumed.
#[derive(Clone, Debug)]
pub struct ContactInput {
    pub contact: CementedContact,
    pub options: SolverOptions,
    pub notes: Vec<String>,
    pub cylinders: bool,
}

fn flag_of(p: Parameter) -> &'static str {
    match p {
        Parameter::GrainShearModulus => "--grain-shear-modulus",
        Parameter::GrainPoisson => "--grain-poisson",
        Parameter::GrainRadius => "--grain-radius",
        Parameter::CementShearModulus => "--cement-shear-modulus",
        Parameter::CementPoisson => "--cement-poisson",
        Parameter::CementRadius => "--cement-radius",
        Parameter::ContactRadius => "--contact-radius",
        Parameter::HalfGap => "--gap",
        Parameter::Nodes => "--nodes",
    }
}

/// The contact geometry of the `--grain-radius`, `--cement-radius`, `--contact-radius` and
/// `--gap` flags (SI), checked the same way for every command that takes them (`contact`,
/// `contact-plot`, `table query`): each finite, R > 0, 0 < b, 0 ≤ a < b, 0 ≤ h0 < R, not both
/// a and h0 > 0; a = h0 = 0 is a point contact. The contact laws' own ranges
/// (`CementedContact::validate`) are checked by the caller with the elastic constants.
pub fn geometry_from_flags(
    grain_radius: f64,
    cement_radius: f64,
    contact_radius: Option<f64>,
    gap: Option<f64>,
) -> Result<Geometry, anyhow::Error> {
    let bad = |flag: &str, v: f64, range: &str| -> anyhow::Error {
        InputError(format!("{flag} = {v}: out of range; valid: {range}")).into()
    };
    if !(grain_radius.is_finite() && grain_radius > 0.0) {
        return Err(bad("--grain-radius", grain_radius, "finite and > 0 m"));
    }
    if !(cement_radius.is_finite() && cement_radius > 0.0) {
        return Err(bad("--cement-radius", cement_radius, "finite and > 0 m"));
    }
    let (a, h0) = (contact_radius.unwrap_or(0.0), gap.unwrap_or(0.0));
    if !(a.is_finite() && a >= 0.0 && a < cement_radius) {
        return Err(bad("--contact-radius", a, &format!("finite, 0 ≤ a < cement radius = {cement_radius} m")));
    }
    if !(h0.is_finite() && h0 >= 0.0 && h0 < grain_radius) {
        return Err(bad("--gap", h0, &format!("finite, 0 ≤ h0 < grain radius = {grain_radius} m")));
    }
    if a > 0.0 && h0 > 0.0 {
        return Err(InputError("--contact-radius and --gap exclude each other".into()).into());
    }
    Ok(if a > 0.0 {
        Geometry::Precompacted { contact_radius: a }
    } else if h0 > 0.0 {
        Geometry::Separated { half_gap: h0 }
    } else {
        Geometry::PointContact
    })
}

/// Map a library error to an input error naming the flag.
pub fn input_error(e: ContactError) -> anyhow::Error {
    match e {
        ContactError::InvalidParameter { parameter, value, range } => {
            InputError(format!("{} = {value}: out of range; valid: {range}", flag_of(parameter))).into()
        }
        other => anyhow::Error::new(other),
    }
}

impl ContactArgs {
    pub fn parse(&self) -> Result<ContactInput, anyhow::Error> {
        let mut notes = Vec::new();
        let mut q = |flag: &str, text: &str, dim: Dimension| -> Result<f64, anyhow::Error> {
            let v = parse_quantity(text, dim).map_err(|e| InputError(format!("{flag}: {e}")))?;
            if !v.note.is_empty() {
                notes.push(format!("{flag} {}", v.note));
            }
            Ok(v.si)
        };
        let g = q("--grain-shear-modulus", &self.grain_shear_modulus, Dimension::Pressure)?;
        let nu = q("--grain-poisson", &self.grain_poisson, Dimension::Dimensionless)?;
        let rr = q("--grain-radius", &self.grain_radius, Dimension::Length)?;
        let gc = q("--cement-shear-modulus", &self.cement_shear_modulus, Dimension::Pressure)?;
        let nuc = q("--cement-poisson", &self.cement_poisson, Dimension::Dimensionless)?;
        let b = q("--cement-radius", &self.cement_radius, Dimension::Length)?;
        let a = match &self.contact_radius {
            Some(t) => Some(q("--contact-radius", t, Dimension::Length)?),
            None => None,
        };
        let h0 = match &self.gap {
            Some(t) => Some(q("--gap", t, Dimension::Length)?),
            None => None,
        };
        let geometry = geometry_from_flags(rr, b, a, h0)?;
        let contact = CementedContact {
            grain: Elastic::new(g, nu),
            cement: Elastic::new(gc, nuc),
            grain_radius: rr,
            cement_radius: b,
            geometry,
        };
        contact.validate().map_err(input_error)?;
        let options = SolverOptions { nodes: self.nodes, ..SolverOptions::default() };
        options.validate().map_err(input_error)?;
        Ok(ContactInput { contact, options, notes, cylinders: self.cylinders })
    }
}

/// Where the thin-layer / half-space assumptions of the model weaken.
pub fn model_warnings(c: &CementedContact) -> Vec<String> {
    let mut w = Vec::new();
    let b_over_r = c.cement_radius / c.grain_radius;
    if b_over_r > HALF_SPACE_LIMIT {
        w.push(format!(
            "cement radius b/R = {b_over_r:.3} > {HALF_SPACE_LIMIT}: the grain is no longer well approximated by a half-space (assumption 2 of Dvorkin & Yin)"
        ));
    }
    let h_edge = c.geometry.cement_half_thickness(c.grain_radius, c.cement_radius);
    let thickness_ratio = 2.0 * h_edge / c.cement_radius;
    if thickness_ratio > THIN_LAYER_LIMIT {
        w.push(format!(
            "cement thickness at its edge 2h(b)/b = {thickness_ratio:.3} > {THIN_LAYER_LIMIT}: the thin-layer (elastic foundation) approximation weakens"
        ));
    }
    if let Geometry::Separated { half_gap } = c.geometry {
        if half_gap / c.grain_radius > THICK_GAP_LIMIT {
            w.push(format!(
                "gap h0/R = {:.3} > {THICK_GAP_LIMIT}: a thick cement layer; the foundation model neglects its shear coupling",
                half_gap / c.grain_radius
            ));
        }
    }
    if c.cement.poisson > NEAR_INCOMPRESSIBLE {
        w.push(format!(
            "cement Poisson's ratio {} > {NEAR_INCOMPRESSIBLE}: nearly incompressible; the Winkler foundation modulus 2Gc(1−νc)/(1−2νc) overstates the normal stiffness of a thin layer that can bulge at its edge",
            c.cement.poisson
        ));
    }
    w
}

/// b/R above which the half-space approximation is questionable.
pub const HALF_SPACE_LIMIT: f64 = 0.5;
/// Cement thickness over radius above which the layer is not thin.
pub const THIN_LAYER_LIMIT: f64 = 0.5;
/// h0/R above which a separated layer is thick.
pub const THICK_GAP_LIMIT: f64 = 0.05;
/// Cement Poisson's ratio above which the layer is nearly incompressible.
pub const NEAR_INCOMPRESSIBLE: f64 = 0.45;

/// Solve spheres or cylinders as the flags say.
pub fn solve_input(input: &ContactInput, mode: Mode) -> Result<ModeSolution, anyhow::Error> {
    let solver = if input.cylinders { solve_cylinders } else { solve };
    solver(&input.contact, mode, &input.options).map_err(|e| match e {
        ContactError::UnsupportedMode(m) => InputError(format!("--mode: {m}")).into(),
        other => input_error(other),
    })
}

pub fn stiffness_unit(mode: Mode, cylinders: bool) -> &'static str {
    if cylinders {
        "N/m per m of length"
    } else if mode.is_rotational() {
        "N·m/rad"
    } else {
        "N/m"
    }
}

/// The JSON object of one solve (the `cemdem contact --json` contract).
pub fn solution_json(input: &ContactInput, s: &ModeSolution) -> serde_json::Value {
    let c = &input.contact;
    let warnings = model_warnings(c);
    json!({
        "mode": s.mode.name(),
        "stiffness": s.stiffness,
        "contact_stiffness": s.contact_stiffness,
        "stiffness_unit": stiffness_unit(s.mode, input.cylinders),
        "bodies": if input.cylinders { "cylinders" } else { "spheres" },
        "max_at": s.peak.location.name(),
        "r_max": s.peak.r_over_b,
        "peak_to_mean": s.peak.peak_to_mean,
        "reference_stress_per_unit_load": if input.cylinders { 0.5 / c.cement_radius } else { ModeSolution::reference_stress_per_unit_load(s.mode, c.cement_radius) },
        "profile": { "r": s.profile.r, "stress": s.profile.stress },
        "nodes": s.nodes,
        "warnings": warnings,
        "units_assumed": input.notes,
        "inputs": {
            "grain_shear_modulus": c.grain.shear_modulus,
            "grain_poisson": c.grain.poisson,
            "grain_radius": c.grain_radius,
            "cement_shear_modulus": c.cement.shear_modulus,
            "cement_poisson": c.cement.poisson,
            "cement_radius": c.cement_radius,
            "geometry": c.geometry,
        },
        "version": env!("CARGO_PKG_VERSION"),
    })
}

pub fn run_contact(args: &ContactArgs, mode: &str, json_out: bool) -> anyhow::Result<()> {
    let mode: Mode = mode.parse().map_err(|e: String| InputError(format!("--mode: {e}")))?;
    let input = args.parse()?;
    let s = solve_input(&input, mode)?;
    if json_out {
        println!("{}", serde_json::to_string(&solution_json(&input, &s))?);
        return Ok(());
    }
    for n in &input.notes {
        eprintln!("note: {n}");
    }
    let c = &input.contact;
    println!("cemdem {} — {} mode, {:?}", env!("CARGO_PKG_VERSION"), mode.name(), c.geometry);
    let unit = stiffness_unit(mode, input.cylinders);
    println!("  stiffness per grain     {:.6e} {unit}", s.stiffness);
    println!("  contact stiffness       {:.6e} {unit}  (two grains in series)", s.contact_stiffness);
    let punch = if input.cylinders {
        contact_laws::analytic::rigid_punch_stiffness_cylinders(&c.grain, c.grain_radius, c.cement_radius)
    } else {
        contact_laws::analytic::rigid_punch_stiffness(mode, &c.grain, c.cement_radius)
    };
    println!("  / rigid punch of radius b  {:.6}", s.stiffness / punch);
    println!("  peak traction at        {} (r/b = {:.6})", s.peak.location.name(), s.peak.r_over_b);
    println!("  peak / reference        {:.6}", s.peak.peak_to_mean);
    println!("  nodes                   {}", s.nodes);
    for w in model_warnings(c) {
        println!("  warning: {w}");
    }
    Ok(())
}

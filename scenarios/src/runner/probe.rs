//! The probe stage: the moduli of the current state (left as it was) against the theory on the
//! same pack.

use super::{Context, ModuliRecord, RunError, RunState, Saturated, CHECKPOINT_FILE};
use engine::observer::Observer;
use engine::probe::ProbeError;
use std::ops::ControlFlow;

/// A probe stage: the moduli of the current state (left as it was), with the theory.
pub(super) fn probe_stage(
    ctx: &Context,
    state: &mut RunState,
    p: &crate::stage::ProbeStage,
    observer: &mut dyn Observer,
) -> Result<ModuliRecord, RunError> {
    use engine::probe::{velocities, ProbeSettings, RelaxSettings, StrainMode};
    let scene = ctx.scene;
    let number = state.stage + 1;
    let mut modes = Vec::new();
    if p.isotropic {
        modes.push(StrainMode::Isotropic);
    }
    if p.axial {
        modes.extend((0..3).map(StrainMode::Axial));
    }
    if p.shear {
        modes.extend((0..3).map(StrainMode::Shear));
    }
    let settings = ProbeSettings {
        strain: p.strain,
        modes,
        affine_substeps: 10,
        relax: p.relax.then(|| RelaxSettings {
            unbalanced_force: p.unbalanced_force,
            max_steps: p.max_steps.unwrap_or(scene.loading.max_steps_per_stage),
            check_interval: scene.loading.check_interval,
        }),
    };
    let sim = &state.sim;
    let stop = || if ctx.options.interrupted() { ControlFlow::Break(()) } else { ControlFlow::Continue(()) };
    let result = match engine::probe::probe(sim, &settings, &mut |_, _| stop()) {
        Ok(r) => r,
        Err(ProbeError::Failed(e)) => return Err(RunError::Unstable(format!("stage {number} (probe): {e}"))),
        Err(ProbeError::Stopped) => {
            // the probe works on copies: the state is the stage's start, which a restart probes again
            ctx.save(state, CHECKPOINT_FILE)?;
            return Err(ctx.interruption(state));
        }
    };
    let m = sim.measures();
    let (young, nu, g) = scene.elastic()?;
    let grain = contact_laws::Elastic::new(g, nu);
    let n = sim.particles.len().max(1) as f64;
    let intact = sim.bonds.intact();
    let mut solved = None;
    let (theory, (k_theory, g_theory), theory_inputs) = match state.pack_cement {
        Some(c) if intact > 0 => {
            let cement = contact_laws::Elastic::new(c.shear_modulus, c.poisson);
            let cb = 2.0 * intact as f64 / n;
            let alphas: Vec<f64> = (0..sim.bonds.len())
                .filter(|&b| sim.bonds.is_intact(b))
                .map(|b| sim.bonds.geometry[b].cement_radius / sim.bonds.geometry[b].equivalent_radius)
                .collect();
            let alpha = alphas.iter().sum::<f64>() / alphas.len() as f64;
            let (ln, lt) = contact_laws::analytic::dny94_lambdas(&grain, &cement);
            solved = Some(
                contact_laws::effective_medium::contact_cement_network_solved(
                    &grain,
                    &cement,
                    cb,
                    m.porosity,
                    &alphas,
                    &Default::default(),
                )
                .map_err(|e| RunError::Probe {
                    stage: number,
                    message: format!("the contact-cement theory's solved S_n, S_t: {e}"),
                })?,
            );
            (
                "contact_cement",
                contact_laws::effective_medium::contact_cement_network(&grain, &cement, cb, m.porosity, &alphas),
                serde_json::json!({"coordination": cb, "porosity": m.porosity, "mean_alpha": alpha, "lambda_n": ln, "lambda_t": lt, "fit_window": "0.1 <= lambda <= 1 (Dvorkin, Nur & Yin 1994)"}),
            )
        }
        _ => (
            "digby_walton",
            contact_laws::effective_medium::hertz_mindlin_pack(&grain, m.coordination, m.porosity, result.pressure),
            serde_json::json!({"coordination": m.coordination, "porosity": m.porosity, "pressure": result.pressure}),
        ),
    };
    let rho = result.density;
    let relaxed = result.relaxed;
    let (vp, vs) = match relaxed {
        Some(r) => {
            let (a, b) = velocities(r, rho);
            (Some(a), Some(b))
        }
        None => (None, None),
    };
    let (vp_affine, vs_affine) = velocities(result.affine, rho);
    let rel = |a: f64, b: f64| (a / b - 1.0).abs();
    let consistency =
        rel(result.affine.bulk, result.uniform_strain.bulk).max(rel(result.affine.shear, result.uniform_strain.shear));
    let saturated = p.fluid.and_then(|(kf, rho_f)| {
        let dry = relaxed?;
        let ks = young / (3.0 * (1.0 - 2.0 * nu));
        let phi = m.porosity;
        let k_sat = dry.bulk + (1.0 - dry.bulk / ks).powi(2) / (phi / kf + (1.0 - phi) / ks - dry.bulk / (ks * ks));
        let density = rho + phi * rho_f;
        let sat = engine::probe::Moduli { bulk: k_sat, shear: dry.shear };
        let (vp, vs) = velocities(sat, density);
        Some(Saturated {
            fluid_modulus: kf,
            fluid_density: rho_f,
            bulk_modulus: k_sat,
            shear_modulus: dry.shear,
            density,
            vp,
            vs,
        })
    });
    let record = ModuliRecord {
        stage: number,
        label: p.label.clone(),
        cement_fraction: state.pack_cement.map_or(0.0, |c| c.volume_fraction),
        pressure: result.pressure,
        porosity: m.porosity,
        coordination: m.coordination,
        bonds: intact,
        density: rho,
        bulk_modulus: relaxed.map(|r| r.bulk),
        shear_modulus: relaxed.map(|r| r.shear),
        vp,
        vs,
        bulk_modulus_affine: result.affine.bulk,
        shear_modulus_affine: result.affine.shear,
        vp_affine,
        vs_affine,
        bulk_modulus_uniform_strain: result.uniform_strain.bulk,
        shear_modulus_uniform_strain: result.uniform_strain.shear,
        bulk_modulus_theory: k_theory,
        shear_modulus_theory: g_theory,
        bulk_modulus_theory_solved: solved.map(|s| s.0),
        shear_modulus_theory_solved: solved.map(|s| s.1),
        theory: theory.into(),
        theory_inputs,
        affine_vs_uniform_strain: consistency,
        linearity: result.linearity,
        strain: p.strain,
        relaxed_converged: result.base_converged && result.modes.iter().all(|m| m.converged),
        relax_steps_max: result.modes.iter().flat_map(|m| m.relax_steps).max().unwrap_or(0),
        sign_asymmetry: result.modes.iter().map(|m| m.sign_asymmetry).fold(0.0, f64::max),
        bonds_broken_in_probes: result.bonds_broken_at_rest
            + result.modes.iter().map(|m| m.bonds_broken).sum::<usize>(),
        saturated,
        modes: result.modes,
    };
    let gpa = |x: f64| x / 1e9;
    let relaxed_text = match relaxed {
        Some(r) => format!(
            "relaxed K = {:.3} GPa, G = {:.3} GPa, Vp = {:.0} m/s, Vs = {:.0} m/s; ",
            gpa(r.bulk),
            gpa(r.shear),
            vp.unwrap_or(f64::NAN),
            vs.unwrap_or(f64::NAN)
        ),
        None => String::new(),
    };
    observer.note(&format!(
        "stage {number} (probe \"{}\", cement {:.0}% of the pores): {relaxed_text}affine K = {:.3}, G = {:.3} GPa (uniform-strain sum {:.3}, {:.3}; {:.2e} apart); theory ({theory}) K = {:.3}, G = {:.3} GPa",
        p.label,
        100.0 * record.cement_fraction,
        gpa(result.affine.bulk),
        gpa(result.affine.shear),
        gpa(result.uniform_strain.bulk),
        gpa(result.uniform_strain.shear),
        consistency,
        gpa(k_theory),
        gpa(g_theory),
    ));
    if !record.relaxed_converged && p.relax {
        observer.note(&format!(
            "stage {number} (probe): a relaxation stopped at max_steps before the unbalanced-force ratio reached {:e}; the relaxed moduli are approximate (raise stage[{number}].max_steps)",
            p.unbalanced_force
        ));
    }
    if record.bonds_broken_in_probes > 0 {
        observer.note(&format!(
            "stage {number} (probe): {} bond(s) broke under the probe strain {:e} (the state is restored; use a smaller strain)",
            record.bonds_broken_in_probes, p.strain
        ));
    }
    Ok(record)
}

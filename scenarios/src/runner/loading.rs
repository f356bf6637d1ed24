//! The loading stages (`compact`, `relax`, `strain`): the pack stepped under the stage's servo
//! until its equilibrium or its strain, crushing checked at equilibrium states, and the stage's
//! curve point.

use super::diagnosis::{not_equilibrated, EquilibriumLimits, PackAtStop};
use super::{
    contact_time_step, Context, CrushEnergy, CurvePoint, RunError, RunState, StageProgress, StrainPath,
    StrainPathPoint, TargetSwings, CHECKPOINT_FILE, STRAIN_PATH_POINTS,
};
use crate::scene::{Loading, Scene};
use crate::stage::{Compact, Hold, Lateral, Stage};
use engine::measures::StateMeasures;
use engine::observer::{Observer, StageReport};
use engine::servo::{rows, Control, StressServo};
use engine::{Simulation, VelocityGradient};
use glam::DVec3;

/// The servo gain a stage sets, or `[loading]`'s, 1/s (the servo may run lower where the pack's
/// stiffness holds it: [`StressServo::limited_by_stiffness`]).
fn stage_gain(stage: &Stage, l: &Loading) -> f64 {
    match stage {
        Stage::Compact(c) => c.equilibrium.servo_gain,
        Stage::Relax(r) => r.equilibrium.servo_gain,
        _ => None,
    }
    .unwrap_or(l.servo_gain)
}

/// The stage's servo, from its targets or the state at its start.
fn stage_servo(stage: &Stage, scene: &Scene, sim: &Simulation) -> Option<StressServo> {
    let l = &scene.loading;
    let measured = || rows(&sim.contact_stress());
    match stage {
        Stage::Compact(c) => {
            let mut s = StressServo::stress(DVec3::from_array(c.stress), stage_gain(stage, l), l.max_strain_rate);
            s.shear = c.shear_stress.map(Control::Stress);
            Some(s)
        }
        Stage::Relax(r) if r.hold == Hold::Stress => {
            let m = measured();
            Some(StressServo::stress(DVec3::new(m[0][0], m[1][1], m[2][2]), stage_gain(stage, l), l.max_strain_rate))
        }
        Stage::Relax(_) => None,
        Stage::Checkpoint(_) | Stage::Cement(_) | Stage::Probe(_) | Stage::Snapshot(_) | Stage::Restore(_) => {
            unreachable!("checkpoint, cement, probe, snapshot and restore stages do not step")
        }
        Stage::Strain(s) => {
            let m = measured();
            let lateral_axes: Vec<usize> = (0..3).filter(|k| *k != s.axis).collect();
            let mean_lateral = lateral_axes.iter().map(|&k| m[k][k]).sum::<f64>() / 2.0;
            let lateral = match s.lateral {
                Lateral::Oedometric => Control::Rate(0.0),
                Lateral::Triaxial => Control::Stress(s.lateral_stress.unwrap_or(mean_lateral)),
            };
            let mut diagonal = [lateral; 3];
            diagonal[s.axis] = Control::Rate(s.rate * s.strain.signum());
            let scale = match lateral {
                Control::Stress(t) => t.abs(),
                Control::Rate(_) => (m[0][0] + m[1][1] + m[2][2]).abs() / 3.0,
            };
            let shear = if scale > 0.0 { Control::Stress(0.0) } else { Control::Rate(0.0) };
            Some(StressServo {
                diagonal,
                shear: [shear; 3],
                gain: stage_gain(stage, l),
                max_strain_rate: l.max_strain_rate,
                scale: if scale > 0.0 { scale } else { engine::servo::ZERO_TARGET_SCALE },
            })
        }
    }
}

/// Above this inertial number a strain stage is not quasi-static: the dense-flow regime of
/// GDR MiDi (2004), "On dense granular flows", Eur. Phys. J. E 14, 341.
const QUASI_STATIC_INERTIAL_NUMBER: f64 = 1e-3;

/// `I = ε̇ d √(ρ/p)` of straining the pack at `rate` (mean grain diameter d, grain density ρ,
/// mean stress p; None when the pack carries no compressive stress).
fn inertial_number(sim: &Simulation, density: f64, rate: f64) -> Option<f64> {
    let p = sim.pressure();
    let radii = &sim.particles.radius;
    let d = 2.0 * radii.iter().sum::<f64>() / radii.len() as f64;
    (p > 0.0).then(|| rate * d * (density / p).sqrt())
}

/// The servo converges to a tenth of the tolerance band.
const CONVERGENCE_OF_BAND: f64 = 0.1;

/// Servo checks between two judgements of the servo's gain against the pack's stiffness
/// (besides every check at which the stress crossed its target): each costs a pass over the
/// pairs (`engine::probe::uniform_strain_bulk_modulus`), and judged every check they cost 3–12%
/// of a 1000-grain compaction (measured once).
const STIFFNESS_CHECKS: u64 = 10;

/// Run one stage (not a checkpoint stage, which `drive` handles); returns its curve point.
/// A compact stage's own `friction` holds while it runs (also when it resumes from a
/// checkpoint); every other stage, and everything after the stage, has the material's.
pub(super) fn run_stage(
    ctx: &Context,
    state: &mut RunState,
    stage: &Stage,
    observer: &mut dyn Observer,
) -> Result<CurvePoint, RunError> {
    let material = ctx.scene.material.friction;
    state.sim.law.friction = match stage {
        Stage::Compact(Compact { friction: Some(mu), .. }) => *mu,
        _ => material,
    };
    let point = run_stage_to_equilibrium(ctx, state, stage, observer);
    state.sim.law.friction = material;
    point
}

/// [`run_stage`]'s steps: the stage's loading until its equilibrium (or the diagnosis of a
/// stage that does not get there).
fn run_stage_to_equilibrium(
    ctx: &Context,
    state: &mut RunState,
    stage: &Stage,
    observer: &mut dyn Observer,
) -> Result<CurvePoint, RunError> {
    let scene = ctx.scene;
    let number = state.stage + 1;
    if state.progress.is_none() {
        let sim = &state.sim;
        state.progress = Some(StageProgress {
            start_step: sim.step_count,
            servo: stage_servo(stage, scene, sim),
            axis_length: match stage {
                Stage::Strain(s) => Some(sim.cell.lengths()[s.axis]),
                _ => None,
            },
            last_crush_step: None,
            swings: TargetSwings::default(),
            lowest_held_gain: None,
            cell_volume: matches!(stage, Stage::Strain(_)).then(|| sim.cell.volume()),
            path: Vec::new(),
            inertial_number: match stage {
                Stage::Strain(s) => inertial_number(sim, scene.material.density, s.rate),
                _ => None,
            },
        });
        if let Stage::Strain(s) = stage {
            let inertial = state.progress.as_ref().and_then(|p| p.inertial_number);
            if let Some(i) = inertial.filter(|i| *i > QUASI_STATIC_INERTIAL_NUMBER) {
                observer.note(&format!(
                    "stage {number} (strain): inertial number I = ε̇ d √(ρ/p) = {i:.2e} at its start, above the quasi-static {QUASI_STATIC_INERTIAL_NUMBER:e} (GDR MiDi 2004): the grains' inertia shapes this test; stage[{number}].rate ≤ {:.2e} /s keeps it quasi-static",
                    s.rate * QUASI_STATIC_INERTIAL_NUMBER / i
                ));
            }
        }
    }
    let l = &scene.loading;
    let equilibrium = match stage {
        Stage::Compact(c) => c.equilibrium,
        Stage::Relax(r) => r.equilibrium,
        _ => Default::default(),
    };
    let ufr_limit = equilibrium.unbalanced_force.unwrap_or(l.unbalanced_force);
    let band = equilibrium.pressure_tolerance.unwrap_or(l.pressure_tolerance);
    let max_steps = equilibrium.max_steps.unwrap_or(l.max_steps_per_stage);
    if let Stage::Relax(r) = stage {
        // the same test as the diagnosis of a gas: no load-bearing contact network
        let m = state.sim.measures();
        if m.coordination < 1.0 {
            let held = match r.hold {
                Hold::Stress => "there is no stress to hold, and ",
                Hold::Strain => "",
            };
            return Err(RunError::StageCannotFinish {
                stage: number,
                kind: "relax",
                message: format!(
                    "the pack is a gas at the stage's start (coordination {:.2}, pressure {:.3e} Pa: the stage before left it unloaded), so {held}a pack without a contact network never comes to rest (its grains fly free, the unbalanced-force ratio is undefined): compact it to a target first",
                    m.coordination, m.pressure
                ),
            });
        }
    }
    if let Stage::Strain(s) = stage {
        let progress = state.progress.as_ref().expect("set above");
        let done = state.sim.step_count - progress.start_step;
        // at its start, or resumed: the steps still needed at the current time step
        let strained = progress.axial_strain(&state.sim, s.axis);
        let needed = strain_steps(s, strained, state.sim.dt);
        if done as f64 + needed > max_steps as f64 {
            return Err(strain_not_reached(number, s, strained, done, max_steps, state.sim.dt));
        }
    }
    let frame_interval = scene.output.frame_interval;
    loop {
        let sim = &mut state.sim;
        for k in 0..l.check_interval {
            // the steps that are measured keep their pair forces (frames, and the last step
            // of the interval, which the servo and the equilibrium check read)
            let frame = (sim.step_count + 1) % frame_interval == 0;
            if frame || k + 1 == l.check_interval {
                sim.step_recorded();
            } else {
                sim.step();
            }
            if frame {
                let m = sim.measures();
                observer.frame(sim, &m);
            }
        }
        sim.check_cell_width().map_err(|e| RunError::PackTooSmall(format!("at step {}: {e}", sim.step_count)))?;
        sim.check_dynamics().map_err(RunError::Unstable)?;
        sim.check_fines().map_err(RunError::Crushing)?;
        let sim = &mut state.sim;
        let progress = state.progress.as_mut().expect("set above");
        let stress = rows(&sim.contact_stress());
        let pressure = (stress[0][0] + stress[1][1] + stress[2][2]) / 3.0;
        observer.progress(number, pressure, sim.step_count);
        let crossed = match stage.target_pressure().filter(|t| *t != 0.0) {
            Some(target) => progress.swings.record((pressure - target) / target.abs(), band),
            None => false,
        };
        // the servo's gain held to what the pack's stiffness allows, judged again every
        // STIFFNESS_CHECKS checks and whenever the stress crossed its target (the gain stays in
        // the stage's progress, so a restart goes on with it)
        let check_seconds = l.check_interval as f64 * sim.dt;
        let checks_in_stage = (sim.step_count - progress.start_step) / l.check_interval.max(1);
        if let Some(servo) = progress.servo.as_mut().filter(|s| s.smallest_scale().is_some()) {
            if crossed || checks_in_stage % STIFFNESS_CHECKS == 1 {
                let stiffness = engine::probe::uniform_strain_bulk_modulus(sim);
                let as_set = StressServo { gain: stage_gain(stage, l), ..*servo };
                servo.gain = as_set.limited_by_stiffness(check_seconds, stiffness).gain;
                if servo.gain < as_set.gain {
                    progress.lowest_held_gain =
                        Some(progress.lowest_held_gain.map_or(servo.gain, |g| g.min(servo.gain)));
                }
            }
        }
        let progress = &*progress;
        let mut sample = None;
        let in_stage = sim.step_count - progress.start_step.max(progress.last_crush_step.unwrap_or(0));
        let (done, error) = match (stage, &progress.servo) {
            (Stage::Strain(s), Some(servo)) => {
                sim.strain_rate = servo.velocity_gradient(&stress);
                let strained = progress.axial_strain(sim, s.axis);
                let done = strained.abs() >= s.strain.abs();
                let next_sample = progress.path.len() as f64 * s.strain.abs() / STRAIN_PATH_POINTS as f64;
                sample = (!done && strained.abs() >= next_sample).then(|| path_point(sim, progress, s.axis));
                (done, 0.0)
            }
            (_, servo) => {
                let error = match servo {
                    Some(servo) => {
                        sim.strain_rate = servo.velocity_gradient(&stress);
                        servo.max_relative_error(&stress)
                    }
                    None => 0.0,
                };
                let ok = error <= CONVERGENCE_OF_BAND * band && {
                    let m = sim.measures();
                    m.unbalanced_force_ratio < ufr_limit
                };
                (ok, error)
            }
        };
        // crushing is checked at equilibrium states (a stage's end, and again after every
        // re-equilibration), where the quasi-static forces are meant, not in the transients
        if done {
            if crush_check(state, ctx, observer)? {
                continue;
            }
            if let Stage::Strain(s) = stage {
                let progress = state.progress.as_mut().expect("set above");
                let end = path_point(&state.sim, progress, s.axis);
                let mut points = std::mem::take(&mut progress.path);
                points.push(end);
                state.strain_paths.push(StrainPath {
                    stage: number,
                    axis: ["x", "y", "z"][s.axis].into(),
                    lateral: match s.lateral {
                        Lateral::Oedometric => "oedometric",
                        Lateral::Triaxial => "triaxial",
                    }
                    .into(),
                    inertial_number: progress.inertial_number,
                    points,
                });
            }
            return Ok(finish_stage(state, stage, number, ufr_limit, true, observer));
        }
        if in_stage >= max_steps {
            if let Stage::Strain(s) = stage {
                let strained = progress.axial_strain(sim, s.axis);
                return Err(strain_not_reached(number, s, strained, in_stage, max_steps, sim.dt));
            }
            let m = sim.measures();
            if !matches!(stage, Stage::Strain(_)) && error <= band && m.unbalanced_force_ratio < ufr_limit {
                if crush_check(state, ctx, observer)? {
                    continue;
                }
                return Ok(finish_stage(state, stage, number, ufr_limit, false, observer));
            }
            let limits = EquilibriumLimits {
                band,
                unbalanced_force: ufr_limit,
                safety: scene.time.safety,
                servo_gain: stage_gain(stage, l),
                effective_gain: progress.servo.as_ref().map_or(stage_gain(stage, l), |s| s.gain),
                stage_sets: equilibrium,
            };
            let pack = PackAtStop {
                stress_error: error,
                bulk_stiffness: engine::probe::uniform_strain_bulk_modulus(sim),
                bonds_broken_in_stage: sim.bonds.broken.iter().filter(|e| e.step > progress.start_step).count(),
            };
            return Err(not_equilibrated(number, stage, max_steps, &m, &limits, &pack, &progress.swings));
        }
        if let Some(point) = sample {
            state.progress.as_mut().expect("set above").path.push(point);
        }
        if let Some(every) = ctx.options.checkpoint_every {
            if state.sim.step_count >= state.last_checkpoint_step + every {
                ctx.save(state, CHECKPOINT_FILE)?;
            }
        }
        if ctx.options.interrupted() {
            // mid-stage, at a servo check: the place `checkpoint_every` saves (a restart from
            // it is bit-identical)
            ctx.save(state, CHECKPOINT_FILE)?;
            return Err(ctx.interruption(state));
        }
    }
}

/// Steps a strain stage still needs to go from `strained` to its `strain` at time step `dt`:
/// the servo strains the axis at a constant rate of its current length, `L = L0 e^{±rate t}`.
fn strain_steps(s: &crate::stage::Strain, strained: f64, dt: f64) -> f64 {
    let time = ((1.0 + s.strain) / (1.0 + strained)).ln().abs() / s.rate;
    time / dt
}

/// A strain stage whose strain does not fit its step budget: what it needs, and what to change.
fn strain_not_reached(
    number: usize,
    s: &crate::stage::Strain,
    strained: f64,
    steps: u64,
    max_steps: u64,
    dt: f64,
) -> RunError {
    let total = steps as f64 + strain_steps(s, strained, dt);
    let progress = if steps == 0 {
        "at its start".to_string()
    } else {
        format!("after {steps} steps, its axis strained by {strained:.4e},")
    };
    RunError::StageCannotFinish {
        stage: number,
        kind: "strain",
        message: format!(
            "{progress} the strain {} at rate {} /s needs ≈ {total:.3e} steps of the time step {dt:.3e} s, more than loading.max_steps_per_stage = {max_steps}: raise it to at least {:.0}, or raise stage[{number}].rate (fewer steps, a less quasi-static test) or lower |stage[{number}].strain|",
            s.strain,
            s.rate,
            (1.02 * total / 1000.0).ceil() * 1000.0
        ),
    }
}

/// A strain stage's state now, as a point of its path (the last step must have been
/// recorded: a servo check's).
fn path_point(sim: &Simulation, progress: &StageProgress, axis: usize) -> StrainPathPoint {
    let m = sim.measures();
    let normal = [m.stress[0][0], m.stress[1][1], m.stress[2][2]];
    let lateral = (normal.iter().sum::<f64>() - normal[axis]) / 2.0;
    StrainPathPoint {
        step: sim.step_count,
        axial_strain: progress.axial_strain(sim, axis),
        volumetric_strain: progress.cell_volume.map(|v0| (sim.cell.volume() - v0) / v0),
        stress: normal,
        pressure: m.pressure,
        deviatoric_stress: normal[axis] - lateral,
        porosity: m.porosity,
        coordination: m.coordination,
        bonds: m.bonds,
        broken_bonds: m.broken_bonds,
    }
}

/// Grain crushing at an equilibrium state: the grains whose contacts broke them are replaced by
/// their fragments, and the time step follows the smallest fragment. Returns whether any broke
/// (then the stage re-equilibrates and is checked again: cascades resolve at equilibrium).
fn crush_check(state: &mut RunState, ctx: &Context, observer: &mut dyn Observer) -> Result<bool, RunError> {
    let Some(model) = &ctx.crushing else { return Ok(false) };
    let scene = ctx.scene;
    let sim = &mut state.sim;
    let timer = std::time::Instant::now();
    let crushed = engine::crushing::crush(sim, model, scene.material.density).map_err(RunError::Unstable);
    state.crushing_seconds += timer.elapsed().as_secs_f64();
    let sim = &mut state.sim;
    let (events, before, after) = crushed?;
    if events.is_empty() {
        return Ok(false);
    }
    if state.crush_events.is_empty() {
        observer.note(&format!(
            "step {}: the first grain(s) crushed ({}); the curve counts them from now on",
            sim.step_count,
            events.len()
        ));
    }
    state.crush_energy.push(CrushEnergy { step: sim.step_count, grains: events.len(), before, after });
    state.crush_events.extend(events);
    sim.check_fines().map_err(RunError::Crushing)?;
    if let Some(p) = state.progress.as_mut() {
        p.last_crush_step = Some(sim.step_count);
    }
    let r_min = sim.particles.radius.iter().copied().fold(f64::INFINITY, f64::min);
    let dt = contact_time_step(scene, r_min)?;
    if dt < sim.dt {
        observer.note(&format!(
            "time step lowered from {:.3e} s to {dt:.3e} s for the smallest fragment (radius {r_min:.3e} m)",
            sim.dt
        ));
        sim.dt = dt;
    }
    Ok(true)
}

/// Stop the cell, write the stage-end frame, report the stage; returns its curve point.
fn finish_stage(
    state: &mut RunState,
    stage: &Stage,
    number: usize,
    ufr_limit: f64,
    converged: bool,
    observer: &mut dyn Observer,
) -> CurvePoint {
    if let Some(low) = state.progress.as_ref().and_then(|p| p.lowest_held_gain) {
        observer.note(&format!(
            "stage {number} ({}): the servo ran below its gain where the pack's stiffness required it, down to {low:.2e}/s (at most half the stress error corrected per servo check; see README, \"Low targets and unloading\")",
            stage.kind()
        ));
    }
    let sim = &mut state.sim;
    sim.strain_rate = VelocityGradient::ZERO;
    let m = sim.measures();
    let equilibrated = m.unbalanced_force_ratio < ufr_limit;
    // the equilibrated state gets a frame of its own (unless the last step was a frame step)
    observer.stage_end_frame(sim, &m);
    let report = StageReport {
        stage: number,
        kind: stage.kind().into(),
        target_pressure: stage.target_pressure(),
        steps: sim.step_count,
        time: sim.time,
        measures: m,
        equilibrated,
    };
    observer.stage(sim, &report);
    measured_point(state, number, stage, &m, equilibrated, converged)
}

pub(super) fn measured_point(
    state: &RunState,
    stage_number: usize,
    stage: &Stage,
    m: &StateMeasures,
    eq: bool,
    conv: bool,
) -> CurvePoint {
    let sim = &state.sim;
    let crushed = state.crush_events.iter().filter(|e| e.generation == 0).count();
    CurvePoint {
        crushed_grains: crushed,
        crushed_fraction: crushed as f64 / state.initial_grains.max(1) as f64,
        fragments: sim.particles.state.iter().filter(|s| s.generation > 0).count(),
        stage: stage_number,
        kind: stage.kind().into(),
        target_pressure: stage.target_pressure(),
        pressure: m.pressure,
        porosity: m.porosity,
        coordination: m.coordination,
        mechanical_coordination: m.mechanical_coordination,
        stress: m.stress,
        deviatoric_ratio: if m.pressure != 0.0 { m.deviatoric_stress / m.pressure } else { 0.0 },
        unbalanced_force_ratio: m.unbalanced_force_ratio.is_finite().then_some(m.unbalanced_force_ratio),
        kinetic_energy: m.kinetic_energy,
        elastic_energy: m.elastic_energy,
        contacts: m.contacts,
        bonds: m.bonds,
        broken_bonds: m.broken_bonds,
        cracked_bonds: m.cracked_bonds,
        particles: sim.particles.len(),
        steps: sim.step_count,
        time: sim.time,
        equilibrated: eq,
        converged: conv,
        servo_gain_held: state.progress.as_ref().and_then(|p| p.lowest_held_gain),
    }
}

//! `cemdem bench --pack FILE --steps S [--threads T] --json`: the plain Hertz–Mindlin stepping
//! of `../shared/bench/` (no servo, no output), timed like LIGGGHTS' "Loop time".
//!
//! Physics fixed by the kit: glass E = 66892666287.663445 Pa, ν = 0.27657760090960776,
//! 2500 kg/m³, restitution 0.5, friction 0.5, dt = 1.5e-8 s, skin 2.5e-5 m, periodic fixed box,
//! start at rest with no history.

use crate::InputError;
use engine::contact::HertzMindlin;
use engine::{Pack, Simulation};
use serde_json::json;
use std::path::Path;
use std::time::Instant;

/// The kit's physics (`../shared/bench/README.md`), SI.
#[derive(Clone, Copy, Debug)]
pub struct BenchPhysics {
    pub young: f64,
    pub poisson: f64,
    pub density: f64,
    pub restitution: f64,
    pub friction: f64,
    pub time_step: f64,
    pub skin: f64,
}

impl Default for BenchPhysics {
    fn default() -> Self {
        Self {
            young: 66892666287.663445,
            poisson: 0.27657760090960776,
            density: 2500.0,
            restitution: 0.5,
            friction: 0.5,
            time_step: 1.5e-8,
            skin: 2.5e-5,
        }
    }
}

pub fn run(pack: &Path, steps: u64, threads: usize, json_out: bool) -> anyhow::Result<()> {
    if steps == 0 {
        return Err(InputError("--steps must be ≥ 1".into()).into());
    }
    if threads == 0 || threads > 1024 {
        return Err(InputError(format!("--threads = {threads}: valid 1..=1024")).into());
    }
    let pack = Pack::read(pack).map_err(|e| InputError(e.to_string()))?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    let b = BenchPhysics::default();
    let law = HertzMindlin::new(b.young, b.poisson, b.restitution, b.friction);
    let (sim, seconds, p0) = pool.install(|| {
        let mut sim = Simulation::new(&pack, b.density, law, b.time_step, b.skin);
        let p0 = sim.pressure();
        let t = Instant::now();
        // the last step keeps its pair forces for the final pressure (like LIGGGHTS' thermo)
        for _ in 1..steps {
            sim.step();
        }
        sim.step_recorded();
        (sim, t.elapsed().as_secs_f64(), p0)
    });
    sim.check_finite().map_err(anyhow::Error::msg)?;
    let m = sim.measures();
    let n = sim.particles.len();
    let out = json!({
        "engine": "cemdem",
        "version": env!("CARGO_PKG_VERSION"),
        "particles": n,
        "steps": steps,
        "threads": threads,
        "seconds": seconds,
        "particle_steps_per_second": n as f64 * steps as f64 / seconds,
        "initial_pressure": p0,
        "final_pressure": m.pressure,
        "final_kinetic_energy": m.translational_kinetic_energy,
        "final_coordination": m.coordination,
        "neighbor_pairs": sim.neighbors.pairs(),
        "contacts": m.contacts,
        "bytes_per_particle": sim.bytes_per_particle(),
        "schedule": {
            "blocks": sim.schedule.blocks(),
            "phases": sim.schedule.phases.iter().map(|p| p.len()).collect::<Vec<_>>(),
        },
        "timers": sim.timers,
    });
    if json_out {
        println!("{out}");
    } else {
        println!("{}", serde_json::to_string_pretty(&out)?);
    }
    Ok(())
}

//! `cemdem bench --pack FILE --steps S [--threads T] [--bonds [--fidelity F]] --json`: the plain
//! Hertz–Mindlin stepping of `../shared/bench/` (no servo, no output), timed like LIGGGHTS'
//! "Loop time"; `--bonds` cements the pack first (epoxy on 10% of the pore volume).
//!
//! Physics fixed by the kit: glass E = 66892666287.663445 Pa, ν = 0.27657760090960776,
//! 2500 kg/m³, restitution 0.5, friction 0.5, dt = 1.5e-8 s, skin 2.5e-5 m, periodic fixed box,
//! start at rest with no history.

use crate::InputError;
use contact_laws::fidelity::{BondModel, Fidelity};
use contact_laws::yield_check::YieldCriterion;
use contact_laws::Elastic;
use engine::cementation::{CementSpec, Distribution, GapBonds};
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

/// Time to solve one bond's four modes at `exact` fidelity on one thread, s (`cemdem tradeoff
/// contact-laws`, README "Speed / accuracy": 23.16 ms): for the note that announces the wait.
const EXACT_SECONDS_PER_BOND: f64 = 0.023;

/// `--bonds`: cement every contact of the pack at step 0 with the shipped scene's epoxy on 10%
/// of the pore volume (its distribution rule), at `fidelity`; with `gaps` =
/// [`GapBonds::Bridged`] (`--bond-gaps bridged`) also the gaps its bridges span, as a scene's
/// cement stage does.
fn cement_bench_pack(
    sim: &mut Simulation,
    b: &BenchPhysics,
    fidelity: Fidelity,
    gaps: GapBonds,
) -> anyhow::Result<serde_json::Value> {
    let grain = Elastic::new(b.young / (2.0 * (1.0 + b.poisson)), b.poisson);
    let cement = Elastic::from_bulk_shear(6.8e9, 2.0e9);
    let table = match fidelity {
        Fidelity::Table => Some(
            scenarios::runner::table_for(&scenarios::runner::default_table_dir(), grain, cement, 1, &mut |m| {
                eprintln!("note: {m}")
            })?
            .0,
        ),
        _ => None,
    };
    let model = BondModel { fidelity, grain, cement, solver: Default::default(), table: table.as_ref() };
    let spec = CementSpec {
        name: "epoxy".into(),
        criterion: YieldCriterion::StrengthTriple {
            tensile_strength: 60e6,
            compressive_strength: 100e6,
            shear_strength: 35e6,
        },
        volume_fraction: 0.1,
        distribution: Distribution::EqualVolume,
        gaps,
        model: &model,
        restitution: b.restitution,
        time_step_safety: 1.0,
        after_failure: Default::default(),
    };
    let report = engine::cementation::cement(sim, &spec).map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(
        json!({"bonds": report.bonds_formed, "contacts": report.contacts, "fidelity": fidelity.name(), "formation_seconds": report.formation_seconds, "time_step": sim.dt}),
    )
}

pub fn run(
    pack: &Path,
    steps: u64,
    threads: usize,
    json_out: bool,
    bonds: bool,
    fidelity: &str,
    bond_gaps: &str,
) -> anyhow::Result<()> {
    if steps == 0 {
        return Err(InputError("--steps must be ≥ 1".into()).into());
    }
    let fidelity: Fidelity = fidelity.parse().map_err(|e: String| InputError(format!("--fidelity: {e}")))?;
    let gaps: GapBonds = bond_gaps.parse().map_err(|e: String| InputError(format!("--bond-gaps: {e}")))?;
    if threads == 0 || threads > 1024 {
        return Err(InputError(format!("--threads = {threads}: valid 1..=1024")).into());
    }
    let pack = Pack::read(pack).map_err(|e| InputError(e.to_string()))?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    let b = BenchPhysics::default();
    let law = HertzMindlin::new(b.young, b.poisson, b.restitution, b.friction);
    let (sim, seconds, p0, cemented) = pool.install(|| -> anyhow::Result<_> {
        let mut sim = Simulation::new(&pack, b.density, law, b.time_step, b.skin);
        sim.check_cell_width().map_err(|e| InputError(format!("--pack: {e}")))?;
        let p0 = sim.pressure();
        if bonds && fidelity == Fidelity::Exact {
            // the slowest level, paid once per bond: say what to expect before it starts
            let contacts = sim.measures().contacts;
            let minutes = contacts as f64 * EXACT_SECONDS_PER_BOND / threads as f64 / 60.0;
            eprintln!(
                "note: --fidelity exact solves the contact laws of every bond at formation (≈ {:.0} ms a bond on one thread, README \"Speed / accuracy\"): {contacts} contacts to cement{}, at least ≈ {minutes:.1} min on {threads} thread(s) before the first step; the default, table, takes ≈ 4 µs a bond",
                1e3 * EXACT_SECONDS_PER_BOND,
                if gaps == GapBonds::None { "" } else { " and the gaps the cement bridges" },
            );
        }
        let cemented = if bonds { Some(cement_bench_pack(&mut sim, &b, fidelity, gaps)?) } else { None };
        let t = Instant::now();
        // the last step keeps its pair forces for the final pressure (like LIGGGHTS' thermo)
        for _ in 1..steps {
            sim.step();
        }
        sim.step_recorded();
        Ok((sim, t.elapsed().as_secs_f64(), p0, cemented))
    })?;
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
    let mut out = out;
    if let Some(c) = cemented {
        out["bonds"] = c["bonds"].clone();
        out["bonds_intact"] = json!(sim.bonds.intact());
        // the scene rule bonds the gaps its cement spans, not only the touching contacts
        out["bonds_across_gaps"] = json!(sim.bonds.geometry.iter().filter(|g| g.gap > 0.0).count());
        out["bond_gaps"] = json!(bond_gaps);
        out["contacts_at_cementation"] = c["contacts"].clone();
        out["fidelity"] = c["fidelity"].clone();
        out["bond_formation_seconds"] = c["formation_seconds"].clone();
    }
    if json_out {
        println!("{out}");
    } else {
        println!("{}", serde_json::to_string_pretty(&out)?);
    }
    Ok(())
}

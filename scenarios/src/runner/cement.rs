//! The cement stage: the contact-law table of the grain/cement pair (built once, cached) and the
//! cementation of the pack as it stands.

use super::{loading::measured_point, CementRecord, Context, RunError, RunState};
use engine::observer::{Observer, StageReport};
use std::path::{Path, PathBuf};

/// Where contact-law tables are kept: `CEMDEM_TABLE_DIR`, else `$XDG_CACHE_HOME/cemdem/tables`,
/// else `~/.cache/cemdem/tables`, else `./cemdem-tables`. A table's file name is the hash of
/// everything that made it, and every load checks its key and checksum, so the cache is safe.
pub fn default_table_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("CEMDEM_TABLE_DIR") {
        return PathBuf::from(d);
    }
    if let Some(d) = std::env::var_os("XDG_CACHE_HOME") {
        return PathBuf::from(d).join("cemdem/tables");
    }
    if let Some(h) = std::env::var_os("HOME") {
        return PathBuf::from(h).join(".cache/cemdem/tables");
    }
    PathBuf::from("cemdem-tables")
}

/// Load (or build and save) the table of a grain/cement pair in `dir`.
pub fn table_for(
    dir: &Path,
    grain: contact_laws::Elastic,
    cement: contact_laws::Elastic,
    resolution: usize,
    note: &mut dyn FnMut(&str),
) -> Result<(contact_laws::table::ContactTable, PathBuf), RunError> {
    use contact_laws::table::{ContactTable, TableKey};
    use sha2::Digest;
    let key = TableKey::new(grain, cement, resolution).map_err(|e| RunError::Table(e.to_string()))?;
    let hash = sha2::Sha256::digest(serde_json::to_vec(&key).expect("keys serialise"));
    let name: String = hash.iter().take(8).map(|b| format!("{b:02x}")).collect();
    std::fs::create_dir_all(dir)
        .map_err(|e| RunError::Table(format!("cannot create the table directory {}: {e}", dir.display())))?;
    let path = dir.join(format!("table-{name}.json"));
    if !path.exists() {
        note(&format!(
            "building the contact-law table for this grain/cement pair (resolution {resolution}, ≈ {} s on 2 cores) into {}",
            8 * resolution * resolution,
            path.display()
        ));
    }
    let warnings = std::sync::Mutex::new(Vec::<String>::new());
    let table = ContactTable::load_or_build(&path, key, &|w| warnings.lock().unwrap().push(w.to_string()), &|_, _| {})
        .map_err(|e| RunError::Table(e.to_string()))?;
    for w in warnings.into_inner().unwrap() {
        note(&w);
    }
    Ok((table, path))
}

pub(super) fn cement_stage(
    ctx: &Context,
    state: &mut RunState,
    c: &crate::stage::CementStage,
    observer: &mut dyn Observer,
) -> Result<CementRecord, RunError> {
    use contact_laws::fidelity::{BondModel, Fidelity};
    let scene = ctx.scene;
    let number = state.stage + 1;
    let (_, grain_poisson, grain_shear) = scene.elastic()?;
    let grain = contact_laws::Elastic::new(grain_shear, grain_poisson);
    let cement = contact_laws::Elastic::new(c.shear_modulus, c.poisson);
    let mut note = |m: &str| observer.note(m);
    let table = match c.fidelity {
        Fidelity::Table => {
            let dir = ctx.options.table_dir.clone().unwrap_or_else(default_table_dir);
            Some(table_for(&dir, grain, cement, c.table_resolution, &mut note)?)
        }
        _ => None,
    };
    let model = BondModel {
        fidelity: c.fidelity,
        grain,
        cement,
        solver: contact_laws::SolverOptions::default(),
        table: table.as_ref().map(|t| &t.0),
    };
    let spec = engine::cementation::CementSpec {
        name: c.name.clone(),
        criterion: c.strength,
        volume_fraction: c.volume_fraction,
        distribution: c.distribution,
        gaps: c.gaps,
        model: &model,
        restitution: scene.material.restitution,
        time_step_safety: scene.time.safety,
        after_failure: match c.after_failure {
            crate::stage::AfterFailureChoice::Contact => engine::bonds::AfterFailure::Contact,
            crate::stage::AfterFailureChoice::Confined => {
                engine::bonds::AfterFailure::Confined { friction: c.crack_friction.unwrap_or(scene.material.friction) }
            }
        },
    };
    let report = engine::cementation::cement(&mut state.sim, &spec)
        .map_err(|e| RunError::Cement { stage: number, message: e.to_string() })?;
    for w in &report.warnings {
        observer.note(&format!("stage {number} (cement): {w}"));
    }
    if report.time_step_after < report.time_step_before {
        observer.note(&format!(
            "stage {number} (cement): time step lowered from {:.3e} s to {:.3e} s for the stiffest bond",
            report.time_step_before, report.time_step_after
        ));
    }
    let sim = &state.sim;
    let m = sim.measures();
    let point = measured_point(state, number, &scene.stages[state.stage], &m, true, true);
    observer.stage_end_frame(sim, &m);
    observer.stage(
        sim,
        &StageReport {
            stage: number,
            kind: "cement".into(),
            target_pressure: None,
            steps: sim.step_count,
            time: sim.time,
            measures: m,
            equilibrated: true,
        },
    );
    Ok(CementRecord {
        stage: number,
        name: c.name.clone(),
        shear_modulus: c.shear_modulus,
        poisson: c.poisson,
        fidelity: c.fidelity.name().into(),
        distribution: c.distribution,
        gaps: c.gaps,
        strength: c.strength,
        strength_source: c.strength_source.clone(),
        table: table.map(|t| t.1.display().to_string()),
        report,
        state: Some(point),
    })
}

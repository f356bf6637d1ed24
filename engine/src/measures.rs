//! Stress and state measures of a pack.

use glam::DMat3;
use serde::Serialize;

/// Snapshot of the state (SI). Stress in the geomechanics convention: compression positive.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct StateMeasures {
    /// Love–Weber contact stress `σ = (1/V) Σ_c f_c ⊗ d_c` (f on i, d = x_i − x_j), Pa,
    /// rows: [σxx σxy σxz], ...; compression positive
    pub stress: [[f64; 3]; 3],
    /// `tr σ / 3`, Pa
    pub pressure: f64,
    /// von Mises deviatoric stress `q = √(3/2 s:s)`, `s` the deviator of the symmetrised
    /// stress, Pa (zero under a hydrostatic state)
    pub deviatoric_stress: f64,
    /// `1 − Σ V_particle / V_cell`
    pub porosity: f64,
    /// `2 C / N`
    pub coordination: f64,
    /// `(2C − N₁)/(N − N₀ − N₁)` (Thornton): rattlers with 0 or 1 contacts excluded
    pub mechanical_coordination: f64,
    pub contacts: usize,
    /// translational + rotational, J
    pub kinetic_energy: f64,
    pub translational_kinetic_energy: f64,
    /// Hertz normal + tangential spring energy, J
    pub elastic_energy: f64,
    /// mean |net force| over mean |contact force| (PFC's and YADE's unbalanced force), from
    /// the raw forces before local damping; NaN when the pack has no contact
    pub unbalanced_force_ratio: f64,
    pub volume: f64,
    /// intact cemented bonds (they count among the contacts)
    pub bonds: usize,
    /// bonds broken so far
    pub broken_bonds: usize,
    /// of the broken bonds, those whose cracked cement stays between the grains and carries
    /// compression (`after_failure = "confined"`)
    #[serde(default)]
    pub cracked_bonds: usize,
}

pub(crate) fn mat_to_array(m: DMat3) -> [[f64; 3]; 3] {
    // DMat3 is column-major: row r = (x_axis[r], y_axis[r], z_axis[r])
    let c = m.to_cols_array_2d();
    [[c[0][0], c[1][0], c[2][0]], [c[0][1], c[1][1], c[2][1]], [c[0][2], c[1][2], c[2][2]]]
}

/// `q = √(3/2 s:s)` of a stress given as rows (symmetrised), Pa.
#[allow(clippy::needless_range_loop)] // the tensor's indices a, b
pub fn von_mises(stress: &[[f64; 3]; 3]) -> f64 {
    let p = (stress[0][0] + stress[1][1] + stress[2][2]) / 3.0;
    let mut ss = 0.0;
    for a in 0..3 {
        for b in 0..3 {
            let s = 0.5 * (stress[a][b] + stress[b][a]) - if a == b { p } else { 0.0 };
            ss += s * s;
        }
    }
    (1.5 * ss).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Uniaxial stress σ: q = σ; hydrostatic: q = 0; pure shear τ: q = √3 τ.
    #[test]
    fn von_mises_of_uniaxial_hydrostatic_and_shear_stress() {
        assert!((von_mises(&[[2.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]) - 2.0).abs() < 1e-15);
        assert!(von_mises(&[[5.0, 0.0, 0.0], [0.0, 5.0, 0.0], [0.0, 0.0, 5.0]]).abs() < 1e-15);
        let t = von_mises(&[[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]);
        assert!((t - 3f64.sqrt()).abs() < 1e-15);
    }
}

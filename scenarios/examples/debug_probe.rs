use engine::probe::StrainMode;
fn main() {
    let path = std::env::args().nth(1).unwrap();
    let c = scenarios::runner::read_checkpoint(std::path::Path::new(&path)).unwrap();
    let sim = &c.state.sim;
    println!("bonds {} broken {}", sim.bonds.intact(), sim.bonds.broken.len());
    for mode in [StrainMode::Shear(2)] {
        let mut b = sim.quiet_copy();
        b.restore_damping(sim);
        if std::env::var("DT").is_ok() {
            b.dt = std::env::var("DT").unwrap().parse().unwrap();
        }
        for _ in 0..100 {
            b.step();
        }
        b.step_recorded();
        println!("base relaxed: broken {} ufr {:.3e}", b.bonds.broken.len(), b.measures().unbalanced_force_ratio);
        let mut s = b.quiet_copy();
        if std::env::var("NOPRE").is_ok() {
            for st in s.bonds.state.iter_mut() {
                st.preload_shear = glam::DVec3::ZERO;
            }
        }
        if std::env::var("NOPN").is_ok() {
            for p in s.bonds.preload.iter_mut() {
                *p = 0.0;
            }
        }
        if std::env::var("DT").is_ok() {
            s.dt = std::env::var("DT").unwrap().parse().unwrap();
        }
        s.strain_affinely(&mode.gradient(1e-5), 10).unwrap();
        println!("{mode:?} after affine: broken {} tilts {:?}", s.bonds.broken.len(), s.cell.tilts());
        s.restore_damping(sim);
        if std::env::var("HALF").is_ok() {
            s.dt *= std::env::var("HALF").unwrap().parse::<f64>().unwrap();
        }
        println!("dt {:e}", s.dt);
        for k in 0..3000 {
            s.step_recorded();
            let nb = s.bonds.broken.len();
            if nb > 0 || k % 500 == 0 {
                let m = s.measures();
                println!(
                    "step {k}: broken {nb} ufr {:.3e} p {:.4e} builds {}",
                    m.unbalanced_force_ratio, m.pressure, s.timers.neighbor_builds
                );
                if nb > 0 {
                    println!("{:?}", s.bonds.broken[0]);
                    break;
                }
            }
        }
    }
}

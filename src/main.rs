//! `cemdem`: command-line interface and scenario runner.
//!
//! Data flow: scene → materials → tables → engine → outputs. Today the contact-law solver
//! (`contact`, `contact-plot`) is wired; the engine commands follow the engine issues.

mod bench_cmd;
mod compare_cmd;
mod contact_cmd;
mod output;
mod plot;
mod progress;
mod run_cmd;
mod shipped;
mod table_cmd;
mod tradeoff;
mod tradeoff_scene;
mod units;
mod view_cmd;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// Large arrays (grains, pairs, bonds) on 2 MiB pages where the kernel offers them: fewer
/// translation misses in the pair and bond loops ([`engine::huge_pages`]).
#[global_allocator]
static ALLOCATOR: engine::huge_pages::HugePages = engine::huge_pages::HugePages;

/// Bad user input: reported without a backtrace, exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

/// A run stopped by the user (Ctrl-C, SIGINT): exit code 130, as a shell reports a process
/// ended by SIGINT.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Interrupted(pub String);

#[derive(Parser, Debug)]
#[command(
    name = "cemdem",
    version,
    about = "Distinct element engine for elastic spheres bonded by elastic cement (Dvorkin & Yin 1995)",
    long_about = "cemdem solves the Dvorkin & Yin (1995) contact laws for cemented grains, tabulates them, and runs DEM sphere packs (hydrostatic compaction in a stress-servoed periodic cell).\n\
All values are SI unless a unit suffix is given: moduli accept Pa, kPa, MPa, GPa (26.2GPa); lengths accept m, cm, mm, um, nm (0.1mm). Every conversion is reported.",
    after_help = "Examples:\n  \
cemdem run scenarios/hydrostatic-uncemented.toml --out out/hydrostatic --particles 1000 --threads 2\n  \
cemdem contact --mode normal --grain-shear-modulus 26.2GPa --grain-poisson 0.277 --grain-radius 0.1mm \\\n      \
--cement-shear-modulus 2GPa --cement-poisson 0.3 --cement-radius 0.07mm --contact-radius 0.0105mm --json\n  \
cemdem contact-plot --mode shear --grain-shear-modulus 26.2GPa --grain-poisson 0.277 --grain-radius 1 \\\n      \
--cement-shear-modulus 2GPa --cement-poisson 0.3 --cement-radius 0.33 --out profiles.png"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Solve one cemented contact: stiffness per grain, contact stiffness, traction profile and its peak.
    #[command(
        after_help = "Example:\n  cemdem contact --mode torsion --grain-shear-modulus 26.2e9 --grain-poisson 0.28 --grain-radius 1e-4 \\\n      --cement-shear-modulus 2e9 --cement-poisson 0.3 --cement-radius 3.3e-5 --json"
    )]
    Contact {
        /// Deformation mode: normal, shear, torsion or bending
        #[arg(long)]
        mode: String,
        #[command(flatten)]
        contact: contact_cmd::ContactArgs,
        /// Print one JSON object instead of a readable summary
        #[arg(long)]
        json: bool,
    },
    /// Stiffness tables: build, query, info.
    #[command(
        subcommand,
        after_help = "Examples:\n  cemdem table build --grain-shear-modulus 26.2GPa --grain-poisson 0.277 --cement-shear-modulus 2GPa --cement-poisson 0.37 --out glass_epoxy.json\n  cemdem table query glass_epoxy.json --grain-radius 0.1mm --cement-radius 0.04mm --contact-radius 0.008mm --json\n  cemdem table info glass_epoxy.json"
    )]
    Table(table_cmd::TableCommand),
    /// Measure the speed/accuracy trade: `contact-laws` (the fidelity levels on a bond sample),
    /// or a scene (file or shipped name) run at several fidelities, time-step safety factors
    /// and particle counts, writing DIR/tradeoff.json, tradeoff.md and tradeoff.png.
    #[command(
        after_help = "Examples:\n  cemdem tradeoff contact-laws --bonds 1000\n  cemdem tradeoff moduli-vs-cement --out out/tradeoff --particles 1000 --threads 2"
    )]
    Tradeoff {
        /// What to measure: contact-laws, or a scene
        what: String,
        /// Output directory (scenes)
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Override the scene's particle count (the reference's; the particle-count rows take
        /// a half and a quarter of it)
        #[arg(long)]
        particles: Option<usize>,
        /// Threads of every run (default: every core)
        #[arg(long)]
        threads: Option<usize>,
        /// No progress output
        #[arg(long)]
        quiet: bool,
        /// Bonds drawn from a glass-bead pack with 10% epoxy
        #[arg(long, default_value_t = 1000)]
        bonds: usize,
        /// Random seed of the bond sample
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Table resolutions to measure (comma-separated)
        #[arg(long, value_delimiter = ',', default_values_t = [1usize, 2])]
        resolutions: Vec<usize>,
    },
    /// Run a scene: writes DIR/summary.json, DIR/trajectory.mcap, DIR/checkpoint.ckpt and the figure
    /// (a run that stops, exit 1: DIR/partial_summary.json instead of summary.json).
    #[command(
        after_help = "Examples:\n  cemdem run scenarios/hydrostatic-uncemented.toml --out out/hydro --particles 1000 --threads 2\n  \
cemdem run hydrostatic-uncemented --out out/hydro          # a shipped scene, by name\n  \
cemdem run hydrostatic-uncemented --out out/hydro2 --restart out/hydro/checkpoint.ckpt"
    )]
    Run {
        /// Scene file (TOML), or the name of a shipped scene (`cemdem scenarios`)
        scene: String,
        /// Output directory
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Override the scene's particle count
        #[arg(long)]
        particles: Option<usize>,
        /// Worker threads (results are bit-identical for any count)
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Override the scene's random seed
        #[arg(long)]
        seed: Option<u64>,
        /// No progress output
        #[arg(long)]
        quiet: bool,
        /// Continue from a checkpoint written by a run of the same scene (DIR/checkpoint.ckpt)
        #[arg(long, value_name = "CKPT")]
        restart: Option<PathBuf>,
        /// With --restart: accept a scene whose stages differ from the checkpoint's from a stage
        /// its run had not begun on (changed, added or removed), and go on with this scene's
        #[arg(long, requires = "restart")]
        allow_changed_stages: bool,
        /// Also replace DIR/checkpoint.ckpt every K steps (besides every stage end)
        #[arg(long, value_name = "K")]
        checkpoint_every: Option<u64>,
        /// Where contact-law tables are cached (default: $CEMDEM_TABLE_DIR, else ~/.cache/cemdem/tables)
        #[arg(long, value_name = "DIR")]
        table_dir: Option<PathBuf>,
        /// Stream the run live to a Rerun viewer (spawns `rerun`; pip install rerun-sdk==0.36.3)
        #[arg(long)]
        rerun: bool,
        /// Stream to a running viewer instead: HOST:PORT (e.g. 127.0.0.1:9876) or a rerun+http:// URL
        #[arg(long, value_name = "ADDR")]
        rerun_connect: Option<String>,
        /// Write the live stream to a Rerun recording instead of a viewer
        #[arg(long, value_name = "FILE.rrd")]
        save: Option<PathBuf>,
        #[command(flatten)]
        viewer: view_cmd::ViewerArgs,
    },
    /// Replay a recorded trajectory into Rerun: a spawned viewer, a running one, or an .rrd file.
    #[command(
        after_help = "Examples:\n  cemdem view out/hydrostatic/trajectory.mcap                       # opens a viewer\n  \
cemdem view out/hydrostatic/trajectory.mcap --save hydro.rrd     # then: rerun hydro.rrd\n  \
cemdem view out/hydrostatic/trajectory.mcap --connect 127.0.0.1:9876 --color-by speed\n\n\
The viewer must be the crate's version: pip install rerun-sdk==0.36.3"
    )]
    View {
        /// Trajectory written by `cemdem run`
        trajectory: PathBuf,
        /// Write a recording (.rrd) instead of opening a viewer
        #[arg(long, value_name = "FILE.rrd")]
        save: Option<PathBuf>,
        /// Send to a running viewer: HOST:PORT or a rerun+http:// URL
        #[arg(long, value_name = "ADDR")]
        connect: Option<String>,
        /// Replay every K-th frame
        #[arg(long, default_value_t = 1, value_name = "K")]
        every: usize,
        /// No progress output
        #[arg(long)]
        quiet: bool,
        #[command(flatten)]
        viewer: view_cmd::ViewerArgs,
    },
    /// Export a recorded trajectory: one .vtu per frame plus a .pvd series (ParaView, OVITO).
    #[command(after_help = "Example:\n  cemdem export out/hydrostatic/trajectory.mcap --vtk out/hydrostatic/vtk")]
    Export {
        /// Trajectory written by `cemdem run`
        trajectory: PathBuf,
        /// Output directory: per frame frame_K.vtu (grains), contacts_K.vtu (contact and
        /// bond network), cell_K.vtu (the cell's outline); trajectory.pvd (every frame) and
        /// stage_ends.pvd (the equilibrated state ending each stage)
        #[arg(long, value_name = "OUTDIR")]
        vtk: PathBuf,
        /// Write only the frames that end a stage (the equilibrated states)
        #[arg(long)]
        stage_ends: bool,
    },
    /// List the scenes shipped in scenarios/, one line each.
    Scenarios,
    /// Run several scenes side by side and compare compaction, crushing and bond damage
    /// (the paper's Fig. 8): DIR/<scene>/ runs, DIR/compare.json, DIR/compare.png.
    #[command(
        after_help = "Example:\n  cemdem compare scenarios/crush-uncemented.toml scenarios/crush-epoxy.toml scenarios/crush-stiff-cement.toml --out out/fig8\n\n\
The crushing onset is the lowest curve pressure at which at least 1% of the original grains are crushed."
    )]
    Compare {
        /// Scene files (TOML) or shipped scene names; each run goes to DIR/<file stem>/
        #[arg(required = true, num_args = 2..)]
        scenes: Vec<String>,
        /// Output directory
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Override every scene's particle count
        #[arg(long)]
        particles: Option<usize>,
        /// Threads in all (default: every core); scenes run side by side, one per thread while
        /// there are more scenes than threads
        #[arg(long)]
        threads: Option<usize>,
        /// No progress output
        #[arg(long)]
        quiet: bool,
        /// Where contact-law tables are cached (default: $CEMDEM_TABLE_DIR, else ~/.cache/cemdem/tables)
        #[arg(long, value_name = "DIR")]
        table_dir: Option<PathBuf>,
        /// Do not run: collect the runs already in DIR/<scene>/ and redraw compare.json/.png
        #[arg(long)]
        no_run: bool,
    },
    /// Redraw a run's figures from its DIR/summary.json: DIR/porosity_vs_pressure.png, DIR/stress_strain.png for strain stages and DIR/moduli_vs_cement.png for probe stages; or a `cemdem tradeoff SCENE` study's DIR/tradeoff.md and DIR/tradeoff.png from its DIR/tradeoff.json.
    Figure {
        /// Output directory of `cemdem run` (or of `cemdem tradeoff SCENE`)
        dir: PathBuf,
    },
    /// Time the stepping on a pack: plain Hertz–Mindlin (the LIGGGHTS baseline workload), or with its contacts cemented first (--bonds).
    #[command(
        after_help = "Examples:\n  cemdem bench --pack ../shared/bench/packs/pack_50000.txt --steps 1000 --threads 2 --json\n  cemdem bench --pack ../shared/bench/packs/pack_50000.txt --steps 400 --bonds --json"
    )]
    Bench {
        /// Pack file (`# box ...` line, then `id x y z radius` rows, SI)
        #[arg(long, value_name = "FILE")]
        pack: PathBuf,
        /// Time steps of the timed loop
        #[arg(long)]
        steps: u64,
        /// Worker threads
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Print one JSON line
        #[arg(long)]
        json: bool,
        /// Cement every contact first (epoxy on 10% of the pore volume, distributed by the
        /// shipped scene's rule)
        #[arg(long)]
        bonds: bool,
        /// Fidelity of the bonds' properties: exact, table, fit or punch
        #[arg(long, default_value = "table", requires = "bonds")]
        fidelity: String,
        /// Which near-contacts the cement also bonds: none (the touching contacts only: the
        /// bench's workload) or bridged (as a scene's cement stage does by default: also the
        /// gaps a pendular bridge of the bond's volume spans, 1.46 bonds per contact on the
        /// kit's packs)
        #[arg(long, default_value = "none", requires = "bonds")]
        bond_gaps: String,
    },
    /// Draw traction profiles for a family of cement stiffnesses into a PNG.
    #[command(
        after_help = "Example:\n  cemdem contact-plot --mode normal --grain-shear-modulus 26.2GPa --grain-poisson 0.28 --grain-radius 1 \\\n      --cement-shear-modulus 2GPa --cement-poisson 0.28 --cement-radius 0.7 --contact-radius 0.105 --out fig5.png"
    )]
    ContactPlot {
        /// Deformation mode: normal, shear, torsion or bending
        #[arg(long)]
        mode: String,
        #[command(flatten)]
        contact: contact_cmd::ContactArgs,
        /// Multipliers of --cement-shear-modulus, one curve each (comma-separated)
        #[arg(long, value_delimiter = ',', default_values_t = plot::DEFAULT_FAMILY)]
        family: Vec<f64>,
        /// Output PNG file
        #[arg(long, value_name = "FILE.png")]
        out: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse(); // clap exits with code 2 on malformed command lines
    let result = match &cli.command {
        Command::Contact { mode, contact, json } => contact_cmd::run_contact(contact, mode, *json),
        Command::ContactPlot { mode, contact, family, out } => plot::run_contact_plot(contact, mode, family, out),
        Command::Table(t) => table_cmd::run(t),
        Command::Export { trajectory, vtk, stage_ends } => output::vtk::export(
            trajectory,
            vtk,
            output::vtk::ExportOptions { stage_ends_only: *stage_ends, quiet: false },
        )
        .map_err(|e| InputError(format!("{e:#}")).into())
        .map(|n| {
            eprintln!(
                "wrote {} frames ({} ending a stage: stage_ends.pvd) to {}",
                n.frames,
                n.stage_ends,
                vtk.display()
            )
        }),
        Command::Scenarios => shipped::list(),
        Command::Compare { scenes, out, particles, threads, quiet, table_dir, no_run } => {
            compare_cmd::run(compare_cmd::CompareArgs {
                scenes,
                out,
                particles: *particles,
                threads: *threads,
                quiet: *quiet,
                table_dir: table_dir.as_deref(),
                no_run: *no_run,
            })
        }
        Command::Figure { dir } if !dir.join("summary.json").exists() && dir.join("tradeoff.json").exists() => {
            tradeoff_scene::redraw(dir)
        }
        Command::Figure { dir } => plot::redraw_run_figure(dir),
        Command::Run {
            scene,
            out,
            particles,
            threads,
            seed,
            quiet,
            restart,
            allow_changed_stages,
            checkpoint_every,
            table_dir,
            rerun,
            rerun_connect,
            save,
            viewer,
        } => view_cmd::destination(*rerun, rerun_connect.as_deref(), "--rerun-connect", save.as_deref(), Some(out))
            .and_then(|dest| {
                run_cmd::run(run_cmd::RunArgs {
                    scene,
                    out,
                    particles: *particles,
                    threads: *threads,
                    seed: *seed,
                    quiet: *quiet,
                    restart: restart.as_deref(),
                    allow_changed_stages: *allow_changed_stages,
                    checkpoint_every: *checkpoint_every,
                    table_dir: table_dir.as_deref(),
                    rerun: dest,
                    viewer: viewer.options()?,
                    label: None,
                })
            }),
        Command::View { trajectory, save, connect, every, quiet, viewer } => {
            let spawn = connect.is_none() && save.is_none();
            view_cmd::destination(spawn, connect.as_deref(), "--connect", save.as_deref(), None).and_then(|dest| {
                let dest = dest.expect("view always has a destination");
                view_cmd::view(trajectory, &dest, viewer, *every, *quiet)
            })
        }
        Command::Bench { pack, steps, threads, json, bonds, fidelity, bond_gaps } => {
            bench_cmd::run(pack, *steps, *threads, *json, *bonds, fidelity, bond_gaps)
        }
        Command::Tradeoff { what, bonds, seed, resolutions, out, particles, threads, quiet } => {
            if what == "contact-laws" {
                tradeoff::run(what, *bonds, *seed, resolutions)
            } else {
                match out {
                    None => Err(InputError(format!(
                        "tradeoff {what}: a scene's tradeoff needs --out DIR (or give `contact-laws`)"
                    ))
                    .into()),
                    Some(out) => tradeoff_scene::run(tradeoff_scene::TradeoffArgs {
                        scene: what,
                        out,
                        particles: *particles,
                        threads: *threads,
                        quiet: *quiet,
                        table_dir: None,
                    }),
                }
            }
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // `{e:#}`: the context and its causes (a study's run, then what was wrong in it)
            if e.downcast_ref::<InputError>().is_some() {
                eprintln!("error: {e:#}");
                ExitCode::from(2)
            } else if e.downcast_ref::<Interrupted>().is_some() {
                eprintln!("stopped: {e:#}");
                ExitCode::from(130)
            } else {
                eprintln!("error: {e:#}");
                ExitCode::from(1)
            }
        }
    }
}

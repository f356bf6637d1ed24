//! # engine
//!
//! The cemdem time-stepper for sphere packs: a structure-of-arrays particle store with stable
//! grain ids, a periodic (deformable, orthorhombic or triclinic) cell, cell-grid + Verlet
//! neighbour lists with a skin and id-keyed pair state, contact sub-models, velocity-Verlet
//! integration, stress and state measures, and a full-tensor stress servo.
//!
//! One `step()` reads as the algorithm (see [`Simulation::step`]): half kick, drift, cell
//! deformation, neighbour check, forces, half kick. The engine knows nothing of files or
//! viewers: it reports to an [`Observer`].
//!
//! Determinism: the pair loop runs over fixed particle blocks, phase by phase, the blocks of
//! a phase in parallel with disjoint write sets ([`schedule`]); the blocks do not depend on
//! the thread count, so every particle's force is summed in one fixed order and results are
//! bit-identical for any thread count. Every other reduction is sequential.
//!
//! Scale (one rank today): every per-pair state is keyed by grain ids ([`pair_state`]) and
//! every per-particle array moves through one path ([`Particles::push`], `remove`,
//! `permute`), which is what migrating grains between MPI ranks needs; ghost copies and the
//! halo exchange are not written yet (README, "Towards MPI").

pub mod bond_constants;
pub mod bond_groups;
pub mod bond_states;
pub mod bonds;
pub mod cell;
pub mod cementation;
pub mod contact;
pub mod crushing;
pub mod huge_pages;
pub mod measures;
pub mod neighbor;
pub mod observer;
pub mod pack;
pub mod pair_loop;
pub mod pair_state;
pub mod particles;
pub mod probe;
pub mod schedule;
pub mod servo;
pub mod simulation;
pub mod stability;
pub mod walls;

pub use cell::{PeriodicCell, VelocityGradient};
pub use observer::{Observer, StageReport};
pub use pack::Pack;
pub use particles::Particles;
pub use simulation::{Simulation, StepTimers};

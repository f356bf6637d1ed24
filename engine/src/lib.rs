//! # engine
//!
//! The cemdem time-stepper for sphere packs: a structure-of-arrays particle store, a periodic
//! (deformable, orthorhombic) cell, cell-grid + Verlet neighbour lists with a skin, contact
//! sub-models, velocity-Verlet integration, stress and state measures, and a stress servo.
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
//! Scale: particles are stored as `owned` followed by (future) ghost copies; neighbour lists
//! are built over owned+ghost, and forces are gathered for owned particles only, which is what
//! a domain decomposition over MPI ranks needs.

pub mod cell;
pub mod contact;
pub mod measures;
pub mod neighbor;
pub mod observer;
pub mod pack;
pub mod pair_loop;
pub mod particles;
pub mod schedule;
pub mod servo;
pub mod simulation;
pub mod walls;

pub use cell::PeriodicCell;
pub use observer::{Observer, StageReport};
pub use pack::Pack;
pub use particles::Particles;
pub use simulation::{Simulation, StepTimers};

//! Checkpoint files: the whole state of a run, to continue it bit for bit.
//!
//! Layout (little-endian): the magic `CEMDEMCK`, the format version (u32), the payload length
//! (u64), the SHA-256 of the payload (32 bytes), then the payload — a [`Checkpoint`] in
//! MessagePack (`rmp-serde`: compact, self-describing, so tagged enums round-trip; every
//! `f64` is stored as its 8 bytes, so a restored state is the saved one to the bit). Written atomically (a temporary file in the
//! same directory, then a rename). A file that is not a checkpoint, was cut short, fails its
//! checksum or has another format version is refused with the reason, never read as garbage.

use crate::runner::{Overrides, RunState};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::Path;

pub const MAGIC: &[u8; 8] = b"CEMDEMCK";
/// Bumped whenever the meaning or layout of a stored field changes (MessagePack stores structs
/// as arrays, so a new field mid-struct shifts the rest). 2: bonds' cracked cement
/// (`Bonds::cracked`, `Cement::after_failure`), `cracked_bonds` in measures and curve points.
/// 3: bond states in columns. 4: the bond's normal force telescoped from `Bonds::formed_distance`
/// (no normal-force or distance state). 5: moduli records' theory with solved `S_n`, `S_t`.
/// 6: bond stiffness, damping, preload shear and yield-screen coefficients in columns.
/// 7: those constants with the preload and the distance at formation, and the bond states,
/// in groups of 16 bonds (`engine::bond_constants`, `engine::bond_states`).
pub const FORMAT_VERSION: u32 = 7;
const HEADER: usize = 8 + 4 + 8 + 32;

/// What a checkpoint holds.
#[derive(Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    /// the cemdem version that wrote it
    pub cemdem_version: String,
    /// the scene that made it, canonical JSON (SI values, defaults filled in)
    pub scene: String,
    /// the command-line overrides of that run
    pub overrides: Overrides,
    pub state: RunState,
}

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("cannot read checkpoint {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path} is not a cemdem checkpoint (no CEMDEMCK header)")]
    NotACheckpoint { path: String },
    #[error("checkpoint {path} has format version {found}; this cemdem ({version}) reads version {FORMAT_VERSION}")]
    Version { path: String, found: u32, version: &'static str },
    #[error("checkpoint {path} is truncated: {reason}")]
    Truncated { path: String, reason: String },
    #[error("checkpoint {path} is corrupt: {reason}")]
    Corrupt { path: String, reason: String },
}

fn digest(bytes: &[u8]) -> [u8; 32] {
    Sha256::digest(bytes).into()
}

/// Write `checkpoint` to `path` atomically.
pub fn write(path: &Path, checkpoint: &Checkpoint) -> std::io::Result<()> {
    let payload = rmp_serde::to_vec(checkpoint).map_err(std::io::Error::other)?;
    contact_laws::atomic_file::write_with(path, true, |w| {
        w.write_all(MAGIC)?;
        w.write_all(&FORMAT_VERSION.to_le_bytes())?;
        w.write_all(&(payload.len() as u64).to_le_bytes())?;
        w.write_all(&digest(&payload))?;
        w.write_all(&payload)
    })
}

/// Read and verify a checkpoint.
pub fn read(path: &Path) -> Result<Checkpoint, CheckpointError> {
    let p = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| CheckpointError::Io { path: p.clone(), source: e })?;
    decode(&bytes, &p)
}

/// Verify and decode the bytes of a checkpoint file (`name` for messages).
pub fn decode(bytes: &[u8], name: &str) -> Result<Checkpoint, CheckpointError> {
    let p = name.to_string();
    if bytes.len() < 8 || &bytes[..8] != MAGIC {
        return Err(CheckpointError::NotACheckpoint { path: p });
    }
    if bytes.len() < HEADER {
        return Err(CheckpointError::Truncated {
            path: p,
            reason: format!("{} bytes, the header alone is {HEADER}", bytes.len()),
        });
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
    if version != FORMAT_VERSION {
        return Err(CheckpointError::Version { path: p, found: version, version: env!("CARGO_PKG_VERSION") });
    }
    let len = u64::from_le_bytes(bytes[12..20].try_into().unwrap());
    let payload = &bytes[HEADER..];
    if (payload.len() as u64) < len {
        return Err(CheckpointError::Truncated {
            path: p,
            reason: format!("payload of {} bytes, the header announces {len}", payload.len()),
        });
    }
    if payload.len() as u64 > len {
        return Err(CheckpointError::Corrupt {
            path: p,
            reason: format!("{} bytes after the payload", payload.len() as u64 - len),
        });
    }
    if digest(payload) != bytes[20..52] {
        return Err(CheckpointError::Corrupt { path: p, reason: "checksum mismatch".into() });
    }
    let mut c: Checkpoint = rmp_serde::from_slice(payload)
        .map_err(|e| CheckpointError::Corrupt { path: p.clone(), reason: e.to_string() })?;
    c.state.sim.restore_derived();
    for s in &mut c.state.snapshots {
        s.sim.restore_derived();
    }
    Ok(c)
}

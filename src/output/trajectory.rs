//! Reading a recorded trajectory (`trajectory.mcap` written by `cemdem run`) back into frames,
//! for the VTK export and the Rerun replay. A file cut short (a killed run) yields its
//! complete frames and says where it stopped.

use super::frame::{BondEventMessage, BondMessage, ContactMessage, Frame, ParticleMessage, SeriesMessage};
use anyhow::Context;
use std::collections::BTreeMap;
use std::path::Path;

/// What a trajectory holds besides its frames.
#[derive(Debug, Default)]
pub struct TrajectoryInfo {
    /// end-of-stage summaries (`/stages`), in order
    pub stages: Vec<serde_json::Value>,
    /// bonds that broke (`/bond_events`), in order
    pub bond_events: Vec<BondEventMessage>,
    /// why reading stopped before the end of the file, if it did
    pub truncated: Option<String>,
    pub frames: usize,
}

/// A trajectory file, read into memory.
pub struct Trajectory {
    path: std::path::PathBuf,
    bytes: Vec<u8>,
}

/// The first 8 bytes of every MCAP file.
const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";

impl Trajectory {
    /// Read `path`; fails unless it starts like an MCAP file.
    pub fn open(path: &Path) -> anyhow::Result<Self> {
        let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
        if bytes.is_empty() {
            return Err(
                crate::InputError(format!("{}: the file is empty, not an MCAP trajectory", path.display())).into()
            );
        }
        if !bytes.starts_with(MCAP_MAGIC) {
            return Err(crate::InputError(format!(
                "{}: not an MCAP file (it does not start with the MCAP magic bytes; `cemdem run` writes DIR/trajectory.mcap)",
                path.display()
            ))
            .into());
        }
        mcap::MessageStream::new(&bytes).map_err(|e| anyhow::anyhow!("{}: not an MCAP file ({e})", path.display()))?;
        Ok(Self { path: path.to_path_buf(), bytes })
    }

    /// The metadata records (`cemdem`: version, seed; `scene`: toml). They sit before the
    /// first chunk (`cemdem run` writes them first); a cut file has no summary section, so
    /// the records are read linearly.
    pub fn metadata(&self) -> BTreeMap<String, BTreeMap<String, String>> {
        let mut out = BTreeMap::new();
        if let Ok(reader) = mcap::read::LinearReader::new(&self.bytes) {
            for record in reader {
                match record {
                    Ok(mcap::records::Record::Metadata(m)) => {
                        out.insert(m.name.clone(), m.metadata.clone());
                    }
                    Ok(mcap::records::Record::Chunk { .. }) | Err(_) => break,
                    Ok(_) => {}
                }
            }
        }
        out
    }

    /// The number of frames from the file's summary statistics; `None` for a cut file.
    pub fn frame_count(&self) -> Option<u64> {
        let summary = mcap::Summary::read(&self.bytes).ok()??;
        let channel = summary.channels.values().find(|c| c.topic == "/particles")?.id;
        summary.stats?.channel_message_counts.get(&channel).copied()
    }

    /// Decode every frame in order and hand it to `visit`; returns what else the file
    /// holds. Messages of a frame share its step; `/contacts` and `/series` follow
    /// `/particles`.
    pub fn for_each_frame(&self, visit: impl FnMut(Frame) -> anyhow::Result<()>) -> anyhow::Result<TrajectoryInfo> {
        decode_frames(&self.path, &self.bytes, visit)
    }
}

/// The longest prefix of an MCAP file whose top-level records are well formed, and why it
/// stops short (a damaged file must not make the decoder allocate what a corrupt length field
/// claims): every record's length fits in the file, and a chunk's uncompressed size is
/// plausible for its compressed records (≤ 1 GiB and ≤ 1024× their length).
fn well_formed_prefix(bytes: &[u8]) -> (usize, Option<String>) {
    let u64_at =
        |b: &[u8], i: usize| -> Option<u64> { b.get(i..i + 8).map(|s| u64::from_le_bytes(s.try_into().unwrap())) };
    let u32_at = |b: &[u8], i: usize| -> Option<u64> {
        b.get(i..i + 4).map(|s| u32::from_le_bytes(s.try_into().unwrap()) as u64)
    };
    let mut pos = MCAP_MAGIC.len();
    while pos < bytes.len() {
        if bytes[pos..].starts_with(MCAP_MAGIC) && pos + MCAP_MAGIC.len() == bytes.len() {
            return (bytes.len(), None); // the closing magic
        }
        let Some(len) = u64_at(bytes, pos + 1) else { return (pos, None) };
        let rest = (bytes.len() - pos - 9) as u64;
        if len > rest {
            return (pos, Some(format!("the record at byte {pos} claims {len} bytes, {rest} remain")));
        }
        let content = &bytes[pos + 9..pos + 9 + len as usize];
        if bytes[pos] == 0x06 {
            // Chunk: start, end (u64), uncompressed size (u64), crc (u32), compression (string), records (u64 length)
            let bad = |why: &str| (pos, Some(format!("the chunk at byte {pos} is damaged ({why})")));
            let (Some(size), Some(comp)) = (u64_at(content, 16), u32_at(content, 28)) else {
                return bad("short header");
            };
            let Some(records) = u64_at(content, 32 + comp as usize) else { return bad("short header") };
            if records > len.saturating_sub(40 + comp) {
                return bad("records longer than the chunk");
            }
            if size > (1 << 30) || size > 1024 * records + 4096 {
                return bad("implausible uncompressed size");
            }
            // the records inside: decompress and check that every length fits
            let compression = &content[32..32 + comp as usize];
            let start = 40 + comp as usize;
            let raw = &content[start..start + records as usize];
            let inner = match compression {
                b"" => raw.to_vec(),
                b"zstd" => match zstd::bulk::decompress(raw, size as usize) {
                    Ok(v) if v.len() as u64 == size => v,
                    _ => return bad("its zstd data does not decompress to its size"),
                },
                _ => return bad("unknown compression"),
            };
            let mut at = 0usize;
            while at < inner.len() {
                let Some(l) = u64_at(&inner, at + 1) else { return bad("a cut record") };
                if l > (inner.len() - at - 9) as u64 {
                    return bad("a record longer than the chunk");
                }
                at += 9 + l as usize;
            }
        }
        pos += 9 + len as usize;
    }
    (pos, None)
}

fn decode_frames(
    path: &Path,
    bytes: &[u8],
    mut visit: impl FnMut(Frame) -> anyhow::Result<()>,
) -> anyhow::Result<TrajectoryInfo> {
    let mut info = TrajectoryInfo::default();
    let (good, damage) = well_formed_prefix(bytes);
    let bytes = &bytes[..good];
    let stream =
        mcap::MessageStream::new(bytes).map_err(|e| anyhow::anyhow!("{}: not an MCAP file ({e})", path.display()))?;
    let mut current: Option<Frame> = None;
    for message in stream {
        let m = match message {
            Ok(m) => m,
            Err(e) => {
                info.truncated = Some(e.to_string());
                break;
            }
        };
        let what = || format!("{}: message on {}", path.display(), m.channel.topic);
        match m.channel.topic.as_str() {
            "/particles" => {
                let particles: ParticleMessage = serde_json::from_slice(&m.data).with_context(what)?;
                if let Some(done) = current.take() {
                    info.frames += 1;
                    visit(done)?;
                }
                current = Some(Frame { particles, ..Default::default() });
            }
            "/contacts" => {
                let contacts: ContactMessage = serde_json::from_slice(&m.data).with_context(what)?;
                if let Some(f) = current.as_mut().filter(|f| f.particles.step == contacts.step) {
                    f.contacts = contacts;
                }
            }
            "/series" => {
                let series: SeriesMessage = serde_json::from_slice(&m.data).with_context(what)?;
                if let Some(f) = current.as_mut().filter(|f| f.particles.step == series.step) {
                    f.series = Some(series);
                }
            }
            "/bonds" => {
                let bonds: BondMessage = serde_json::from_slice(&m.data).with_context(what)?;
                if let Some(f) = current.as_mut().filter(|f| f.particles.step == bonds.step) {
                    f.bonds = Some(bonds);
                }
            }
            "/bond_events" => {
                let event: BondEventMessage = serde_json::from_slice(&m.data).with_context(what)?;
                info.bond_events.push(event.with_both_failure_names());
            }
            "/stages" => {
                let report: serde_json::Value = serde_json::from_slice(&m.data).with_context(what)?;
                // the stage's last frame comes right before its report, with the same step
                if let Some(f) = current.as_mut().filter(|f| report["steps"].as_u64() == Some(f.particles.step)) {
                    f.stage_end = Some(report.clone());
                }
                info.stages.push(report);
            }
            _ => {}
        }
    }
    if let Some(done) = current.take() {
        info.frames += 1;
        visit(done)?;
    }
    if let Some(d) = damage {
        info.truncated = Some(d);
    }
    if info.frames == 0 {
        let why = info.truncated.as_deref().map(|w| format!(" ({w})")).unwrap_or_default();
        return Err(crate::InputError(format!("{}: holds no complete frame{why}", path.display())).into());
    }
    Ok(info)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::frame::{ContactMessage, Frame, ParticleMessage, SeriesMessage};
    use crate::output::mcap_sink::McapSink;

    /// A small trajectory whose first frame is a loose pack: no contacts, so its unbalanced-force
    /// ratio (and the pressure's ratio measures) are undefined (NaN).
    fn trajectory_with_undefined_scalars(dir: &Path) -> std::path::PathBuf {
        let path = dir.join("t.mcap");
        let mut sink = McapSink::create(&path, "[scene]\nname = \"t\"\n", 1).unwrap();
        for step in [99u64, 199] {
            let touching = step == 199;
            let frame = Frame {
                particles: ParticleMessage {
                    step,
                    ids: vec![1, 2],
                    positions: vec![0.0, 0.0, 0.0, if touching { 1.9e-4 } else { 5e-4 }, 0.0, 0.0],
                    velocities: vec![0.0; 6],
                    radii: vec![1e-4; 2],
                    generation: vec![0; 2],
                    parent_ids: vec![0; 2],
                    cell_lengths: [1e-3; 3],
                    ..Default::default()
                },
                contacts: ContactMessage {
                    step,
                    pairs: if touching { vec![1, 2] } else { vec![] },
                    normal_force: if touching { vec![1.0] } else { vec![] },
                    bond_state: if touching { vec![0] } else { vec![] },
                    ..Default::default()
                },
                bonds: None,
                series: Some(SeriesMessage {
                    step,
                    unbalanced_force_ratio: if touching { 0.5 } else { f64::NAN },
                    kinetic_energy: if touching { 1.0 } else { f64::INFINITY },
                    elastic_energy: if touching { 1.0 } else { f64::NEG_INFINITY },
                    ..Default::default()
                }),
                stage_end: None,
            };
            sink.write_frame(&frame);
        }
        sink.finish().unwrap();
        path
    }

    #[test]
    fn a_run_whose_first_frame_has_no_contacts_replays() {
        let dir = tempfile::tempdir().unwrap();
        let path = trajectory_with_undefined_scalars(dir.path());
        let t = Trajectory::open(&path).unwrap();
        let mut ufr = Vec::new();
        let info = t.for_each_frame(|f| {
            ufr.push(f.series.unwrap().unbalanced_force_ratio);
            Ok(())
        });
        assert_eq!(info.unwrap().frames, 2);
        assert!(ufr[0].is_nan() && ufr[1] == 0.5, "{ufr:?}");
        // and the export writes every frame and the .pvd
        let out = dir.path().join("vtk");
        assert_eq!(
            crate::output::vtk::export(
                &path,
                &out,
                crate::output::vtk::ExportOptions { quiet: true, ..Default::default() }
            )
            .unwrap()
            .frames,
            2
        );
        assert!(out.join("trajectory.pvd").is_file() && out.join("frame_00001.vtu").is_file());
    }

    /// Every scalar of every message set to null (what serde_json writes for NaN and ±∞)
    /// decodes, as NaN.
    #[test]
    fn every_scalar_may_be_undefined() {
        let series = serde_json::to_value(SeriesMessage::default()).unwrap();
        let particles =
            serde_json::to_value(ParticleMessage { positions: vec![0.0; 3], radii: vec![1.0], ..Default::default() })
                .unwrap();
        for (doc, kind) in [(series, "series"), (particles, "particles")] {
            for key in doc.as_object().unwrap().keys() {
                let mut d = doc.clone();
                let v = &mut d[key];
                if v.is_f64() {
                    *v = serde_json::Value::Null;
                } else if let Some(a) = v.as_array_mut().filter(|a| a.iter().all(|x| x.is_f64())) {
                    a.iter_mut().for_each(|x| *x = serde_json::Value::Null);
                } else {
                    continue;
                }
                let ok = match kind {
                    "series" => serde_json::from_value::<SeriesMessage>(d).map(|_| ()),
                    _ => serde_json::from_value::<ParticleMessage>(d).map(|_| ()),
                };
                ok.unwrap_or_else(|e| panic!("{kind}.{key} = null: {e}"));
            }
        }
    }

    /// Mutated trajectories (truncations, bit flips, byte runs) never panic the reader: each is
    /// read (possibly as a shorter, warned trajectory) or refused with a reason that exits 2.
    /// Cases: `CEMDEM_FUZZ_CASES` (default 1000; `CEMDEM_FUZZ_CASES=100000 cargo test --release
    /// fuzz` for the long run).
    #[test]
    fn fuzzed_trajectories_are_read_or_refused_never_panic() {
        let dir = tempfile::tempdir().unwrap();
        let original = std::fs::read(trajectory_with_undefined_scalars(dir.path())).unwrap();
        let cases: u64 = std::env::var("CEMDEM_FUZZ_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(1000);
        let mut state = 0x1234_5678_9abc_def0u64;
        let mut next = move || {
            let out = engine::crushing::splitmix64(state);
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            out
        };
        let path = dir.path().join("fuzz.mcap");
        let (mut read, mut refused) = (0u64, 0u64);
        for _ in 0..cases {
            let mut bytes = original.clone();
            match next() % 3 {
                0 => bytes.truncate((next() % bytes.len() as u64) as usize),
                1 => {
                    for _ in 0..1 + next() % 8 {
                        let i = (next() % bytes.len() as u64) as usize;
                        bytes[i] ^= 1 << (next() % 8);
                    }
                }
                _ => {
                    let i = (next() % bytes.len() as u64) as usize;
                    let n = (1 + next() % 16) as usize;
                    let b = next() as u8;
                    for x in bytes.iter_mut().skip(i).take(n) {
                        *x = b;
                    }
                }
            }
            std::fs::write(&path, &bytes).unwrap();
            let result = std::panic::catch_unwind(|| {
                Trajectory::open(&path).and_then(|t| t.for_each_frame(|_| Ok(())).map(|_| ()))
            });
            match result {
                Err(_) => panic!("the reader panicked on a mutated file"),
                Ok(Ok(())) => read += 1,
                Ok(Err(e)) => {
                    assert!(!format!("{e:#}").is_empty());
                    refused += 1;
                }
            }
        }
        assert_eq!(read + refused, cases);
    }
}

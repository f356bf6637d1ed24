//! MCAP trajectory sink: chunked, zstd-compressed, JSON messages with JSON-Schema schemas
//! (self-describing: the official `mcap` reader plus any JSON parser decodes them), and a
//! Foxglove `foxglove.SceneUpdate` channel (spheres at their true radii) so Foxglove opens it.
//!
//! Channels:
//! * `/particles` (`cemdem.ParticleFrame`): step, time, ids, positions, velocities, radii,
//!   crushed-fragment generation;
//! * `/contacts` (`cemdem.ContactNetwork`): pairs (particle ids) and normal-force magnitudes;
//! * `/series` (`cemdem.Scalars`): pressure, porosity, coordination, energies, unbalanced force;
//! * `/bonds` (`cemdem.BondNetwork`): every bond (intact and broken) with its state, contact
//!   and cement radii, gap and stiffnesses;
//! * `/bond_events` (`cemdem.BondEvent`): each bond that broke (time, step, ids, location,
//!   failure mode, stress ratio);
//! * `/stages` (`cemdem.Stage`): the end-of-stage summaries; each ends with a frame of the
//!   stage's final state, whose step is the summary's `steps` (the frame is the equilibrated
//!   pack of that stage: "the pack at 100 MPa");
//! * `/scene` (`foxglove.SceneUpdate`): spheres for Foxglove.
//!
//! Metadata records `cemdem` (version, seed) and `scene` (the scene TOML). Every frame ends
//! its chunk, so a run killed mid-way leaves a file readable up to its last complete frame.

use super::frame::Frame;
use engine::measures::StateMeasures;
use engine::observer::{Observer, StageReport};
use engine::Simulation;
use mcap::records::{MessageHeader, Metadata};
use serde_json::json;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

const PARTICLE_SCHEMA: &str = r#"{"title":"cemdem.ParticleFrame","type":"object","properties":{
"step":{"type":"integer"},"time":{"type":"number","description":"simulated time, s"},
"ids":{"type":"array","items":{"type":"integer"}},
"positions":{"type":"array","items":{"type":"number"},"description":"x0 y0 z0 x1 …, m"},
"velocities":{"type":"array","items":{"type":"number"},"description":"vx0 vy0 vz0 …, m/s"},
"angular_velocities":{"type":"array","items":{"type":"number"},"description":"wx0 wy0 wz0 …, rad/s"},
"radii":{"type":"array","items":{"type":"number"},"description":"m"},
"generation":{"type":"array","items":{"type":"integer"},"description":"crushed-fragment generation, 0 = intact"},
"parent_ids":{"type":"array","items":{"type":"integer"},"description":"id of the grain each fragment came from; 0 for grains of the initial pack"},
"cell_lo":{"type":"array","items":{"type":"number"}},"cell_lengths":{"type":"array","items":{"type":"number"}}}}"#;

const CONTACT_SCHEMA: &str = r#"{"title":"cemdem.ContactNetwork","type":"object","properties":{
"step":{"type":"integer"},"time":{"type":"number"},
"pairs":{"type":"array","items":{"type":"integer"},"description":"id_i0 id_j0 id_i1 id_j1 …"},
"normal_force":{"type":"array","items":{"type":"number"},"description":"N, per pair"},
"bond_state":{"type":"array","items":{"type":"integer"},"description":"0 contact without cement, 1 bond intact, 2 broken at centre, 3 broken at contact edge, 4 broken at cement edge"}}}"#;

const BOND_SCHEMA: &str = r#"{"title":"cemdem.BondNetwork","type":"object","properties":{
"step":{"type":"integer"},"time":{"type":"number"},
"pairs":{"type":"array","items":{"type":"integer"},"description":"grain ids, id_i0 id_j0 id_i1 id_j1 …"},
"state":{"type":"array","items":{"type":"integer"},"description":"1 intact, 2 broken at centre, 3 broken at contact edge, 4 broken at cement edge, 5 broken inside the cement, 6 broken by a crushed grain, 7 broken (whole-bond criterion)"},
"contact_radius":{"type":"array","items":{"type":"number"},"description":"direct-contact radius a when the cement set, m"},
"cement_radius":{"type":"array","items":{"type":"number"},"description":"cement radius b, m"},
"gap":{"type":"array","items":{"type":"number"},"description":"minimum half-gap h0 of separated grains, m"},
"normal_stiffness":{"type":"array","items":{"type":"number"},"description":"N/m of relative displacement (contact stiffness); 0 once broken"},
"shear_stiffness":{"type":"array","items":{"type":"number"},"description":"N/m of relative displacement"},
"twisting_stiffness":{"type":"array","items":{"type":"number"},"description":"N·m/rad of relative rotation"},
"bending_stiffness":{"type":"array","items":{"type":"number"},"description":"N·m/rad of relative rotation"}}}"#;

const BOND_EVENT_SCHEMA: &str = r#"{"title":"cemdem.BondEvent","type":"object","properties":{
"step":{"type":"integer"},"time":{"type":"number","description":"s"},
"ids":{"type":"array","items":{"type":"integer"}},
"location":{"type":"string","description":"center, contact_edge, cement_edge, interior, bond or grain_crushed"},
"failure_mode":{"type":"string","description":"tension, compression, shear, combined or grain_crushed"},
"failure":{"type":"string","description":"the same as failure_mode (the name earlier recordings used)"},
"stress_ratio":{"type":"number"}}}"#;

const SCALAR_SCHEMA: &str = r#"{"title":"cemdem.Scalars","type":"object","properties":{
"step":{"type":"integer"},"time":{"type":"number"},"pressure":{"type":"number","description":"Pa"},
"porosity":{"type":"number"},"coordination":{"type":"number"},"mechanical_coordination":{"type":"number"},
"kinetic_energy":{"type":"number","description":"J"},"elastic_energy":{"type":"number","description":"J"},
"unbalanced_force_ratio":{"type":"number"},"crushed_grains":{"type":"integer","description":"grains of the initial pack crushed so far"},"fragments":{"type":"integer","description":"fragments in the pack"},"broken_bonds":{"type":"integer"}}}"#;

const STAGE_SCHEMA: &str = r#"{"title":"cemdem.Stage","type":"object"}"#;

/// foxglove.SceneUpdate (Foxglove's well-known schema), the subset we write.
const SCENE_UPDATE_SCHEMA: &str = r#"{"title":"foxglove.SceneUpdate","type":"object","properties":{
"deletions":{"type":"array"},"entities":{"type":"array","items":{"type":"object","properties":{
"timestamp":{"type":"object"},"frame_id":{"type":"string"},"id":{"type":"string"},"lifetime":{"type":"object"},
"frame_locked":{"type":"boolean"},"metadata":{"type":"array"},"spheres":{"type":"array","items":{"type":"object","properties":{
"pose":{"type":"object"},"size":{"type":"object"},"color":{"type":"object"}}}}}}}}}"#;

pub struct McapSink {
    writer: mcap::Writer<BufWriter<File>>,
    particles: u16,
    contacts: u16,
    series: u16,
    stages: u16,
    bonds: u16,
    bond_events: u16,
    scene_update: u16,
    sequence: u32,
    error: Option<String>,
}

fn ns(t: f64) -> u64 {
    (t * 1e9).round() as u64
}

impl McapSink {
    pub fn create(path: &Path, scene_toml: &str, seed: u64) -> anyhow::Result<Self> {
        let file = BufWriter::new(File::create(path)?);
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(4 << 20))
            .profile("")
            .create(file)?;
        let none = BTreeMap::new();
        let mut ch = |name: &str, topic: &str, schema: &str| -> anyhow::Result<u16> {
            let s = writer.add_schema(name, "jsonschema", schema.as_bytes())?;
            Ok(writer.add_channel(s, topic, "json", &none)?)
        };
        let particles = ch("cemdem.ParticleFrame", "/particles", PARTICLE_SCHEMA)?;
        let contacts = ch("cemdem.ContactNetwork", "/contacts", CONTACT_SCHEMA)?;
        let series = ch("cemdem.Scalars", "/series", SCALAR_SCHEMA)?;
        let stages = ch("cemdem.Stage", "/stages", STAGE_SCHEMA)?;
        let bonds = ch("cemdem.BondNetwork", "/bonds", BOND_SCHEMA)?;
        let bond_events = ch("cemdem.BondEvent", "/bond_events", BOND_EVENT_SCHEMA)?;
        let scene_update = ch("foxglove.SceneUpdate", "/scene", SCENE_UPDATE_SCHEMA)?;
        let mut meta = BTreeMap::new();
        meta.insert("version".to_string(), env!("CARGO_PKG_VERSION").to_string());
        meta.insert("seed".to_string(), seed.to_string());
        writer.write_metadata(&Metadata { name: "cemdem".into(), metadata: meta })?;
        let mut scene = BTreeMap::new();
        scene.insert("toml".to_string(), scene_toml.to_string());
        writer.write_metadata(&Metadata { name: "scene".into(), metadata: scene })?;
        writer.flush()?;
        Ok(Self {
            writer,
            particles,
            contacts,
            series,
            stages,
            bonds,
            bond_events,
            scene_update,
            sequence: 0,
            error: None,
        })
    }

    fn write(&mut self, channel: u16, time: f64, value: &serde_json::Value) {
        self.write_serialized(channel, time, value);
    }

    fn write_bytes(&mut self, channel: u16, time: f64, bytes: &[u8]) {
        if self.error.is_some() {
            return;
        }
        self.sequence += 1;
        let header =
            MessageHeader { channel_id: channel, sequence: self.sequence, log_time: ns(time), publish_time: ns(time) };
        if let Err(e) = self.writer.write_to_known_channel(&header, bytes) {
            self.error = Some(e.to_string());
        }
    }

    /// Finish the file (summary and footer); reports the first write error, if any.
    pub fn finish(mut self) -> anyhow::Result<()> {
        if let Some(e) = self.error.take() {
            anyhow::bail!("writing the trajectory failed: {e}");
        }
        self.writer.finish()?;
        Ok(())
    }
}

impl McapSink {
    /// Write one frame: particles, contacts, scalars and the Foxglove scene; then end the
    /// chunk, so that everything up to this frame survives a kill.
    pub fn write_frame(&mut self, f: &Frame) {
        let t = f.particles.time;
        self.write_serialized(self.particles, t, &f.particles);
        self.write_serialized(self.contacts, t, &f.contacts);
        if let Some(bonds) = &f.bonds {
            self.write_serialized(self.bonds, t, bonds);
        }
        if let Some(series) = &f.series {
            self.write_serialized(self.series, t, series);
        }
        let secs = t.floor() as u64;
        let nanos = ((t - t.floor()) * 1e9).round() as u64;
        let spheres: Vec<serde_json::Value> = (0..f.len())
            .map(|i| {
                let [x, y, z] = f.position(i);
                let d = 2.0 * f.particles.radii[i];
                json!({"pose": {"position": {"x": x, "y": y, "z": z}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                       "size": {"x": d, "y": d, "z": d}, "color": {"r": 0.55, "g": 0.7, "b": 0.9, "a": 1.0}})
            })
            .collect();
        self.write(
            self.scene_update,
            t,
            &json!({"deletions": [], "entities": [{
                "timestamp": {"sec": secs, "nsec": nanos}, "frame_id": "pack", "id": "grains",
                "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": false, "metadata": [], "spheres": spheres,
                "arrows": [], "cubes": [], "cylinders": [], "lines": [], "triangles": [], "texts": [], "models": []}]}),
        );
        if self.error.is_none() {
            if let Err(e) = self.writer.flush() {
                self.error = Some(e.to_string());
            }
        }
    }

    /// Bonds that broke since the last call, one `/bond_events` message each.
    pub fn write_bond_events(&mut self, events: &[super::frame::BondEventMessage]) {
        for e in events {
            self.write_serialized(self.bond_events, e.time, e);
        }
    }

    fn write_serialized<T: serde::Serialize>(&mut self, channel: u16, time: f64, value: &T) {
        match serde_json::to_vec(value) {
            Ok(bytes) => self.write_bytes(channel, time, &bytes),
            Err(e) => self.error = Some(e.to_string()),
        }
    }
}

impl Observer for McapSink {
    fn frame(&mut self, sim: &Simulation, m: &StateMeasures) {
        self.write_frame(&Frame::capture(sim, m));
    }

    fn stage_end_frame(&mut self, sim: &Simulation, m: &StateMeasures) {
        self.write_frame(&Frame::capture(sim, m));
    }

    fn stage(&mut self, _sim: &Simulation, report: &StageReport) {
        self.write(self.stages, report.time, &serde_json::to_value(report).expect("json"));
    }
}

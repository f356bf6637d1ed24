//! What a Rerun stream shows and where it goes: parsed from the command line, and compiled
//! with or without the `viewer` feature (so the flags and their errors are the same).

use std::path::PathBuf;

/// What the grains are coloured by.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ColorBy {
    /// mean stress in the grain from its contact forces, Pa
    Pressure,
    /// |velocity|, m/s
    Speed,
    /// crushed-fragment generation (0 = intact)
    Generation,
}

impl ColorBy {
    pub fn label(self) -> &'static str {
        match self {
            ColorBy::Pressure => "grain pressure",
            ColorBy::Speed => "speed",
            ColorBy::Generation => "crush generation",
        }
    }

    /// How to read the colours (shown in the recording's `/about` page).
    pub fn legend(self) -> &'static str {
        match self {
            ColorBy::Pressure => {
                "mean stress in the grain, p = Σ F_n ℓ / 3V (viridis, 0 → 98th percentile of the frame)"
            }
            ColorBy::Speed => "speed |v| (viridis, 0 → 98th percentile of the frame)",
            ColorBy::Generation => "crushed-fragment generation: blue-grey intact, orange 1, red 2, dark red ≥ 3",
        }
    }
}

/// Where the stream goes.
#[derive(Clone, Debug, PartialEq)]
pub enum Destination {
    /// spawn a viewer (the `rerun` executable on PATH) and stream to it
    Spawn,
    /// stream to a running viewer at this gRPC URL (`rerun+http://HOST:PORT/proxy`)
    Connect(String),
    /// write an `.rrd` recording
    Save(PathBuf),
}

/// Viewer options.
#[derive(Clone, Debug)]
pub struct ViewerOptions {
    pub color_by: ColorBy,
    /// at most this many contacts per frame are drawn (the strongest)
    pub max_contacts: usize,
}

/// Expand `HOST:PORT` to the viewer's gRPC proxy URL; full `rerun+http(s)://` URLs pass.
pub fn connect_url(addr: &str) -> Result<String, String> {
    if addr.starts_with("rerun://") || addr.starts_with("rerun+http://") || addr.starts_with("rerun+https://") {
        return Ok(addr.to_string());
    }
    let bad = || format!("'{addr}': expected HOST:PORT (port 1..=65535) or a rerun+http:// URL");
    let (host, port) = addr.rsplit_once(':').ok_or_else(bad)?;
    if host.is_empty() || !port.parse::<u16>().is_ok_and(|p| p > 0) {
        return Err(bad());
    }
    Ok(format!("rerun+http://{host}:{port}/proxy"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn connect_address_expands_to_the_proxy_url() {
        assert_eq!(connect_url("127.0.0.1:9876").unwrap(), "rerun+http://127.0.0.1:9876/proxy");
        assert_eq!(connect_url("rerun+http://h:1/proxy").unwrap(), "rerun+http://h:1/proxy");
        assert!(connect_url("localhost").is_err());
        assert!(connect_url("h:99999").is_err());
        assert!(connect_url("h:0").is_err());
    }
}

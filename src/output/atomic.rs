//! The CLI's output writers: [`write_with`] is the workspace's atomic writer
//! (`contact_laws::atomic_file`: a temporary sibling renamed over the target, so a reader never
//! sees half a file and a failed write leaves no debris) with the path in every error;
//! [`write_via_path`] the same rename for writers that need a file name (plotters).

use anyhow::Context;
use std::io::Write;
use std::path::Path;

/// Write what `fill` produces to `path` atomically (`contact_laws::atomic_file`, the
/// workspace's one writer), naming the path in every error.
pub fn write_with(path: &Path, fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> anyhow::Result<()> {
    contact_laws::atomic_file::write_with(path, false, fill).with_context(|| format!("cannot write {}", path.display()))
}

/// For writers that need a file name rather than a stream (plotters' bitmap backend picks the
/// format from the extension): `draw` writes a temporary sibling of `path` with the same
/// extension, which is then renamed over `path`; on any error the temporary file is removed and
/// the error names `path`.
pub fn write_via_path(path: &Path, draw: impl FnOnce(&Path) -> anyhow::Result<()>) -> anyhow::Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_stem().and_then(|n| n.to_str()).unwrap_or("out");
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("tmp");
    let tmp = dir.join(format!(".{name}.partial.{ext}"));
    let result = draw(&tmp).and_then(|()| std::fs::rename(&tmp, path).map_err(anyhow::Error::from));
    if result.is_err() {
        std::fs::remove_file(&tmp).ok();
    }
    result.with_context(|| format!("cannot write {}", path.display()))
}

pub fn write_bytes(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    write_with(path, |w| w.write_all(bytes))
}

pub fn write_json(path: &Path, value: &serde_json::Value) -> anyhow::Result<()> {
    let bytes = serde_json::to_vec_pretty(value)?;
    write_bytes(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An output written atomically gets the permissions of a file the user creates directly.
    #[cfg(unix)]
    #[test]
    fn atomic_outputs_have_the_permissions_of_a_plain_file() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let plain = dir.path().join("plain");
        std::fs::File::create(&plain).unwrap();
        let written = dir.path().join("summary.json");
        write_bytes(&written, b"{}").unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&written), mode(&plain));
    }

    #[test]
    fn a_write_into_a_directory_fails_naming_the_path_and_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("summary.json");
        std::fs::create_dir(&target).unwrap();
        let e = write_bytes(&target, b"{}").unwrap_err().to_string();
        assert!(e.contains("summary.json"), "{e}");
        let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(left.len(), 1, "only the blocking directory stays");
        write_bytes(&dir.path().join("ok.json"), b"{}").unwrap();
        assert_eq!(std::fs::read(dir.path().join("ok.json")).unwrap(), b"{}");
    }

    #[test]
    fn a_path_writer_that_fails_leaves_nothing_and_names_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("figure.png");
        let e = write_via_path(&out, |tmp| {
            assert!(tmp.extension().unwrap() == "png" && tmp.parent() == out.parent());
            std::fs::write(tmp, b"half")?;
            anyhow::bail!("the drawing failed")
        })
        .unwrap_err();
        assert!(format!("{e:#}").contains("figure.png") && format!("{e:#}").contains("the drawing failed"));
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        write_via_path(&out, |tmp| Ok(std::fs::write(tmp, b"whole")?)).unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), b"whole");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}

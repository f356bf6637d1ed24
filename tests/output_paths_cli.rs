//! Output paths are checked before any work, alike in every command: missing parent
//! directories are made (as `run` makes its `--out`), and a path that cannot be written exits 2
//! naming it at once — `table build` used to compute the whole table first and then fail on a
//! temporary file name, `contact-plot` to exit 1 with the plotting backend's debug string.

mod common;
use common::{cemdem, tmpdir};

const CONTACT: [&str; 12] = [
    "--mode",
    "normal",
    "--grain-shear-modulus=26.2e9",
    "--grain-poisson=0.28",
    "--grain-radius=1e-4",
    "--cement-shear-modulus=2e9",
    "--cement-poisson=0.36",
    "--cement-radius=5e-5",
    "--family",
    "1",
    "--nodes",
    "40",
];
const MATERIALS: [&str; 4] =
    ["--grain-shear-modulus=26.2e9", "--grain-poisson=0.28", "--cement-shear-modulus=2e9", "--cement-poisson=0.36"];

#[test]
fn output_paths_are_made_or_refused_before_the_work() {
    let dir = tmpdir("output-paths");
    // missing parents are made
    let png = dir.join("new/sub/plot.png");
    let o = cemdem().arg("contact-plot").args(CONTACT).arg("--out").arg(&png).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(png.is_file());
    // under a regular file: exit 2 naming the path, before any work
    let file = dir.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let o = cemdem().arg("contact-plot").args(CONTACT).arg("--out").arg(file.join("plot.png")).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--out") && err.contains("a-file") && !err.contains("backend"), "{err}");
    let t0 = std::time::Instant::now();
    let o = cemdem().args(["table", "build"]).args(MATERIALS).arg("--out").arg(file.join("t.json")).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--out") && err.contains("a-file"), "{err}");
    assert!(t0.elapsed().as_secs_f64() < 2.0, "table build computed before checking its --out");
    // a directory given as the output file
    let o = cemdem().args(["table", "build"]).args(MATERIALS).arg("--out").arg(&dir).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
}

//! Every command that takes a contact geometry (`contact`, `contact-plot`, `table query`)
//! refuses a negative, NaN or out-of-range `--contact-radius`, `--gap`, `--grain-radius` or
//! `--cement-radius` with exit code 2 naming the flag (one shared validation), where
//! `table query` used to turn a negative or NaN radius into a point contact.

mod common;
use common::{cemdem, tmpdir};

const BAD: [(&str, &str); 8] = [
    ("--contact-radius", "-1e-5"),
    ("--contact-radius", "NaN"),
    ("--contact-radius", "2e-4"),
    ("--gap", "-1e-6"),
    ("--gap", "NaN"),
    ("--gap", "2e-4"),
    ("--grain-radius", "-1e-4"),
    ("--cement-radius", "inf"),
];

fn geometry(flag: &str, value: &str) -> Vec<String> {
    let mut v = vec![("--grain-radius", "1e-4"), ("--cement-radius", "5e-5")];
    v.retain(|(f, _)| *f != flag);
    let mut out: Vec<String> = v.iter().map(|(f, x)| format!("{f}={x}")).collect();
    out.push(format!("{flag}={value}"));
    out
}

fn assert_refused(o: std::process::Output, flag: &str, value: &str, command: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{command} {flag}={value}: {err}");
    assert!(err.contains(flag), "{command} {flag}={value}: {err}");
}

#[test]
fn every_geometry_flag_is_checked_alike_in_contact_plot_and_table_query() {
    let dir = tmpdir("geometry-flags");
    let moduli =
        ["--grain-shear-modulus=26.2e9", "--grain-poisson=0.28", "--cement-shear-modulus=2e9", "--cement-poisson=0.36"];
    let table = dir.join("t.json");
    let o = cemdem().args(["table", "build"]).args(moduli).arg("--out").arg(&table).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for (flag, value) in BAD {
        let g = geometry(flag, value);
        let o = cemdem().args(["contact", "--mode", "normal"]).args(moduli).args(&g).output().unwrap();
        assert_refused(o, flag, value, "contact");
        let png = dir.join("x.png");
        let o = cemdem()
            .args(["contact-plot", "--mode", "normal", "--out"])
            .arg(&png)
            .args(moduli)
            .args(&g)
            .output()
            .unwrap();
        assert_refused(o, flag, value, "contact-plot");
        assert!(!png.exists());
        let o = cemdem().args(["table", "query"]).arg(&table).args(&g).output().unwrap();
        assert_refused(o, flag, value, "table query");
    }
    // the valid geometry is answered
    let o = cemdem().args(["table", "query"]).arg(&table).args(geometry("--contact-radius", "1e-5")).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // its text has units on every number, echoes the inputs without rounding noise, and says
    // what the peak is relative to
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("R = 100 µm, b = 50 µm") && text.contains("a = 10 µm"), "{text}");
    assert!(text.contains(" N/m ") && text.contains(" N·m/rad ") && text.contains("× reference"), "{text}");
    assert!(text.contains("Reference traction") && !text.contains("00000000"), "{text}");
}

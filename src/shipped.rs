//! The scenes shipped with cemdem, embedded in the binary: `cemdem run NAME` runs one from
//! anywhere, `cemdem scenarios` lists them.

/// (file name, TOML) of every shipped scene.
pub const SCENES: [(&str, &str); 7] = [
    ("hydrostatic-uncemented.toml", include_str!("../scenarios/hydrostatic-uncemented.toml")),
    ("cement-epoxy.toml", include_str!("../scenarios/cement-epoxy.toml")),
    ("crush-uncemented.toml", include_str!("../scenarios/crush-uncemented.toml")),
    ("crush-epoxy.toml", include_str!("../scenarios/crush-epoxy.toml")),
    ("crush-stiff-cement.toml", include_str!("../scenarios/crush-stiff-cement.toml")),
    ("moduli-vs-cement.toml", include_str!("../scenarios/moduli-vs-cement.toml")),
    ("moduli-vs-pressure.toml", include_str!("../scenarios/moduli-vs-pressure.toml")),
];

/// The shipped scene called `name` (with or without `.toml`, or `scenarios/NAME.toml`).
pub fn find(name: &str) -> Option<(&'static str, &'static str)> {
    let stem = name.trim_start_matches("scenarios/").trim_end_matches(".toml");
    SCENES.iter().copied().find(|(file, _)| file.trim_end_matches(".toml") == stem)
}

/// The names of the shipped scenes.
pub fn names() -> Vec<&'static str> {
    SCENES.iter().map(|(f, _)| f.trim_end_matches(".toml")).collect()
}

/// `cemdem scenarios`: name and description of each.
pub fn list() -> anyhow::Result<()> {
    for (file, text) in SCENES {
        let scene = scenarios::Scene::from_toml(text, file)?;
        println!("{:28} {}", file.trim_end_matches(".toml"), scene.scene.description);
    }
    println!("\nRun one by name from anywhere: cemdem run NAME --out DIR (or give a scene file's path).");
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_shipped_scene_parses_and_is_found_by_name() {
        for (file, text) in super::SCENES {
            scenarios::Scene::from_toml(text, file).unwrap();
            let stem = file.trim_end_matches(".toml");
            assert!(super::find(stem).is_some() && super::find(&format!("scenarios/{file}")).is_some());
        }
    }
}

//! Scene keys against their documentation:
//! `scenarios/README.md` documents every key of the scene's tables, and the defaults it gives
//! are the parser's: a scene that sets only the required keys is parsed, and each key of its
//! canonical form must stand in the README's table, with the default written `` `key` (value) ``
//! equal to the parsed one where the README gives one (it once said `servo_gain` (200) while
//! the parser used 500).

use scenarios::scene::Scene;

mod common;

const README: &str = include_str!("../README.md");

/// A scene that sets only the required keys (and turns crushing on, whose keys are required
/// once its table is there).
fn minimal() -> String {
    format!(
        "{}[crushing]
weibull_modulus = 5.0
characteristic_strength = 2.54e9
reference_diameter = 2.5e-4
min_radius = 5e-5
[[stage]]
kind = \"compact\"
pressure = 1e6
",
        common::glass_beads("minimal", 1, 100)
    )
}

/// The README's default for `key`: the text inside the parentheses after `` `key` ``.
fn documented_default(key: &str) -> Option<&'static str> {
    let at = README.find(&format!("`{key}` ("))? + key.len() + 4;
    let end = README[at..].find(')')?;
    Some(&README[at..at + end])
}

#[test]
fn every_scene_key_is_documented_with_the_parsers_default() {
    let scene = Scene::from_toml(&minimal(), "minimal").unwrap().canonical_json();
    let mut checked = 0;
    for table in ["scene", "material", "pack", "damping", "time", "loading", "output", "crushing"] {
        let keys = scene[table].as_object().unwrap_or_else(|| panic!("no [{table}] in {scene}"));
        for (key, value) in keys {
            assert!(README.contains(&format!("`{key}`")), "scenarios/README.md does not document {table}.{key}");
            let Some(doc) = documented_default(key) else { continue };
            let parsed = match value {
                serde_json::Value::Number(n) => n.as_f64().unwrap(),
                serde_json::Value::Bool(b) => {
                    assert_eq!(doc, b.to_string(), "{table}.{key}");
                    checked += 1;
                    continue;
                }
                // a default described in words (the scene's seed, say)
                _ => continue,
            };
            let doc_value: f64 = doc.parse().unwrap_or_else(|_| panic!("{table}.{key}: default {doc:?}"));
            assert_eq!(doc_value, parsed, "{table}.{key}: README says ({doc}), the parser uses {parsed}");
            checked += 1;
        }
    }
    assert!(checked >= 15, "only {checked} defaults compared");
}

//! A case read and checked against everything that reads it: its own fields
//! ([`Scene::parse`]), the settings it starts with ([`Settings::check`], as every
//! override of them is) and its case ([`case::check_scene`]). Above scene, settings and
//! case, which do not know one another; every driver (the command line, the panel, the
//! studies, the tests of whole runs) reads a case through here.

use crate::case;
use crate::scene::{BUILTIN, Scene, SceneError, Source};
use crate::settings::Settings;
use std::path::Path;

/// The scene's settings and its case checked; the scene back if they hold.
pub fn check(scene: Scene) -> Result<Scene, SceneError> {
    Settings::of_scene(&scene)
        .check(&scene)
        .map_err(|e| scene.invalid(&e.file_field(), e.problem))?;
    case::check_scene(&scene).map_err(|problem| scene.invalid("validation", problem))?;
    Ok(scene)
}

/// A case file, read and checked.
pub fn file(path: &Path) -> Result<Scene, SceneError> {
    check(Scene::load(path)?)
}

/// TOML text, parsed and checked.
pub fn text(text: &str, source: Source) -> Result<Scene, SceneError> {
    check(Scene::parse(text, source)?)
}

/// A built-in case by name (see [`BUILTIN`]), checked.
pub fn builtin(name: &str) -> Option<Scene> {
    BUILTIN
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(n, t)| text(t, Source::Builtin(n)).expect("built-in cases are valid"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_passes_every_check() {
        for (name, _) in BUILTIN {
            assert!(builtin(name).is_some(), "{name}");
        }
    }

    #[test]
    fn the_settings_and_the_case_errors_name_their_field() {
        let dam = BUILTIN.iter().find(|(n, _)| *n == "dam_break").unwrap().1;
        let with = |from: &str, to: &str| {
            assert!(dam.contains(from), "{from}");
            let e = text(&dam.replace(from, to), Source::Builtin("test"))
                .unwrap_err()
                .to_string();
            assert!(
                Scene::parse(&dam.replace(from, to), Source::Builtin("test")).is_ok(),
                "the scene's own fields are fine"
            );
            e
        };
        // a setting's range (checked by the settings, as an override is)
        let e = with("cfl = 0.8", "cfl = 1.5");
        assert!(e.contains("`time.cfl`") && e.contains("(0, 1]"), "{e}");
        let e = with("h_factor = 1.3", "h_factor = 10.0");
        assert!(e.contains("`method.h_factor`"), "{e}");
        // a scene that does not fit its case (a dam break without walls)
        let walls = &dam[dam.find("[walls]").unwrap()..];
        let walls = &walls[..walls[1..].find("\n[").map_or(walls.len(), |k| k + 1)];
        let e = with(walls, "");
        assert!(e.contains("`validation`"), "{e}");
    }
}

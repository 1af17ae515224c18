//! The engine's layers import downward only (docs/engine.md, "Layers"): read from the
//! sources, each top-level module's `crate::` references (outside its tests) against the
//! modules it may use. A new upward import fails here with the file and the line.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// What each engine module may import (besides itself), lowest first. The modules above
/// the engine (simulation, the cases, the session, the sinks, the studies, the panel) are
/// held to the cycle check below only.
const MAY_IMPORT: &[(&str, &[&str])] = &[
    ("lanes", &[]),
    ("rng", &[]),
    ("par", &[]),
    ("space", &["lanes"]),
    ("testing", &["lanes"]),
    ("kernel", &["lanes"]),
    ("linalg", &["lanes"]),
    ("neighbours", &["lanes", "space", "par"]),
    (
        "scheme",
        &["kernel", "lanes", "linalg", "neighbours", "space", "rng"],
    ),
    (
        "physics",
        &[
            "kernel",
            "lanes",
            "linalg",
            "neighbours",
            "par",
            "scheme",
            "space",
        ],
    ),
];

/// The modules physics must not know (the rule, kept here by name).
const NOT_IN_PHYSICS: &[&str] = &["simulation", "scene", "settings", "case", "session", "gui"];

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The `crate::module` references of a source file outside comments and its test
/// module: (line number, module).
fn imports(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        if line.starts_with("#[cfg(test)]") {
            break;
        }
        let code = line.split("//").next().unwrap_or("");
        let mut rest = code;
        while let Some(at) = rest.find("crate::") {
            rest = &rest[at + "crate::".len()..];
            let name: String = rest
                .chars()
                .take_while(|c| c.is_ascii_lowercase() || *c == '_')
                .collect();
            if !name.is_empty() {
                out.push((n + 1, name));
            }
        }
    }
    out
}

#[test]
fn every_module_imports_only_the_layers_below_it() {
    // the engine's crate and the program's, whose `crate::` paths name the engine's
    // modules through its re-exports
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut all = Vec::new();
    for dir in [root.join("engine/src"), root.join("src")] {
        let mut found = Vec::new();
        files(&dir, &mut found);
        all.extend(found.into_iter().map(|p| (dir.clone(), p)));
    }
    let allowed: BTreeMap<&str, BTreeSet<&str>> = MAY_IMPORT
        .iter()
        .map(|(m, ok)| (*m, ok.iter().copied().collect()))
        .collect();
    let mut bad = Vec::new();
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (src, path) in &all {
        let rel = path.strip_prefix(src).unwrap();
        let top = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy()
            .trim_end_matches(".rs")
            .to_string();
        if top == "main" || top == "lib" || rel.file_name().is_some_and(|f| f == "tests.rs") {
            continue;
        }
        let text = std::fs::read_to_string(path).unwrap();
        for (line, m) in imports(&text) {
            if m == top {
                continue;
            }
            graph.entry(top.clone()).or_default().insert(m.clone());
            if let Some(ok) = allowed.get(top.as_str())
                && !ok.contains(m.as_str())
            {
                bad.push(format!("{}:{line}: {top} imports {m}", rel.display()));
            }
            if top == "physics" && NOT_IN_PHYSICS.contains(&m.as_str()) {
                bad.push(format!("{}:{line}: physics imports {m}", rel.display()));
            }
        }
    }
    assert!(bad.is_empty(), "upward imports:\n{}", bad.join("\n"));
    // and no cycle among all the modules (the drivers included): a module reachable
    // from one it imports
    for (m, deps) in &graph {
        let mut seen = BTreeSet::new();
        let mut stack: Vec<&String> = deps.iter().collect();
        while let Some(d) = stack.pop() {
            assert!(
                d != m,
                "a cycle through {m}: {m} imports {deps:?}, and {d} leads back"
            );
            if seen.insert(d.clone())
                && let Some(next) = graph.get(d)
            {
                stack.extend(next.iter());
            }
        }
    }
    // the reading found the imports it checks (a parser that saw none would pass)
    assert!(graph.get("physics").is_some_and(|d| d.contains("scheme")));
    assert!(
        graph
            .get("simulation")
            .is_some_and(|d| d.contains("physics"))
    );
}

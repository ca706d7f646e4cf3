//! The folders of the core follow the method, and depend on each other in
//! one direction only: maths <- take <- subject <- io, calibrate <- relax <-
//! solve <- analysis <- export (ARCHITECTURE.md). A `use` that would close
//! a cycle fails here.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Top-level module -> the top-level modules its code (not its tests or
/// comments) names with `crate::`.
fn dependencies() -> BTreeMap<String, BTreeSet<String>> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut deps: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut stack = vec![src.clone()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            let rel = path.strip_prefix(&src).unwrap().to_string_lossy().replace('\\', "/");
            if !rel.ends_with(".rs") || rel == "lib.rs" || rel.ends_with("_tests.rs") {
                continue;
            }
            let top = rel.split('/').next().unwrap().trim_end_matches(".rs").to_string();
            let text = std::fs::read_to_string(&path).unwrap();
            let code = text.split("#[cfg(test)]").next().unwrap();
            let own = deps.entry(top.clone()).or_default();
            for line in code.lines().map(str::trim).filter(|l| !l.starts_with("//")) {
                for (i, _) in line.match_indices("crate::") {
                    let name: String =
                        line[i + 7..].chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
                    if name != top && name != "error" && !name.is_empty() {
                        own.insert(name);
                    }
                }
            }
        }
    }
    deps
}

fn reaches(deps: &BTreeMap<String, BTreeSet<String>>, from: &str, to: &str) -> bool {
    let (mut seen, mut todo) = (BTreeSet::new(), vec![from.to_string()]);
    while let Some(m) = todo.pop() {
        for d in deps.get(&m).into_iter().flatten() {
            if d == to {
                return true;
            }
            if seen.insert(d.clone()) {
                todo.push(d.clone());
            }
        }
    }
    false
}

#[test]
fn the_folders_have_no_import_cycles() {
    let deps = dependencies();
    for folder in ["analysis", "calibrate", "export", "io", "live", "maths", "relax", "solve", "subject"] {
        assert!(deps.contains_key(folder), "{folder} is missing");
    }
    let mut cycles = Vec::new();
    for (a, ds) in &deps {
        for b in ds {
            if reaches(&deps, b, a) {
                cycles.push(format!("{a} -> {b}"));
            }
        }
    }
    assert!(cycles.is_empty(), "import cycles between folders: {cycles:?}\n{deps:#?}");
    // the steps: relaxation never looks at the solve or the outputs, the
    // solve never at the outputs
    for (a, b) in [("relax", "solve"), ("relax", "export"), ("solve", "export"), ("calibrate", "relax")] {
        assert!(!reaches(&deps, a, b), "{a} depends on {b}");
    }
    // the live session is a front end's: no folder of the core uses it
    for (a, _) in deps.iter().filter(|(a, _)| a.as_str() != "live") {
        assert!(!reaches(&deps, a, "live"), "{a} depends on live");
    }
}

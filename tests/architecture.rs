//! The crate table of ARCHITECTURE.md, held against the code: every workspace crate's
//! `Cargo.toml` may depend only on the workspace crates the table allows (its arrows point one
//! way, from the CLI down to `core`), and no crate's sources reach above its own folder with
//! `include_str!`/`include_bytes!`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is the failure report

use std::path::{Path, PathBuf};

/// Crate folder → the workspace crates it may depend on (ARCHITECTURE.md, "Crates").
const ALLOWED: &[(&str, &[&str])] = &[
    ("core", &[]),
    ("sim", &["core"]),
    ("policies", &["core"]),
    ("envs", &["core", "sim", "policies"]),
    ("training", &["core", "envs", "policies"]),
    ("hardware", &["core", "policies"]),
    ("report", &["core", "sim", "envs", "training"]),
    ("io", &["core", "sim", "envs", "policies", "training"]),
    (
        "bench",
        &[
            "core", "sim", "envs", "policies", "training", "report", "io",
        ],
    ),
    (
        "python",
        &["bench", "io", "envs", "policies", "sim", "training"],
    ),
];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The `microassist-*` crates named in the dependency tables of `manifest` (normal, dev and
/// build, target-specific ones included), without the prefix.
fn workspace_deps(manifest: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(manifest).unwrap();
    let doc: toml::Table = toml::from_str(&text).unwrap();
    let mut tables: Vec<&toml::Table> = Vec::new();
    for key in ["dependencies", "dev-dependencies", "build-dependencies"] {
        if let Some(t) = doc.get(key).and_then(|v| v.as_table()) {
            tables.push(t);
        }
    }
    if let Some(targets) = doc.get("target").and_then(|v| v.as_table()) {
        for t in targets.values().filter_map(|v| v.as_table()) {
            for key in ["dependencies", "dev-dependencies", "build-dependencies"] {
                if let Some(d) = t.get(key).and_then(|v| v.as_table()) {
                    tables.push(d);
                }
            }
        }
    }
    let mut deps: Vec<String> = tables
        .iter()
        .flat_map(|t| t.keys())
        .filter_map(|k| k.strip_prefix("microassist-").map(str::to_string))
        .collect();
    deps.sort();
    deps.dedup();
    deps
}

/// Folder names of the workspace crates as crate name suffixes (`microassist-py` lives in
/// `python/`).
fn folder_of(dep: &str) -> &str {
    if dep == "py" { "python" } else { dep }
}

#[test]
fn every_crate_depends_only_on_what_the_table_allows() {
    let mut checked = 0;
    for (folder, allowed) in ALLOWED {
        let deps = workspace_deps(&root().join(folder).join("Cargo.toml"));
        for d in &deps {
            assert!(
                allowed.contains(&folder_of(d)),
                "{folder}/Cargo.toml depends on microassist-{d}, which ARCHITECTURE.md's crate \
                 table does not allow ({allowed:?})"
            );
        }
        checked += 1;
    }
    // Every workspace member is in the table (a new crate must be placed in it).
    let ws: toml::Table =
        toml::from_str(&std::fs::read_to_string(root().join("Cargo.toml")).unwrap()).unwrap();
    let members = ws["workspace"]["members"].as_array().unwrap();
    for m in members {
        let m = m.as_str().unwrap();
        assert!(
            ALLOWED.iter().any(|(f, _)| *f == m),
            "workspace member {m} is not in the crate table"
        );
    }
    assert_eq!(checked, members.len());
}

#[test]
fn the_table_has_no_circle() {
    // Depth-first from every crate: reaching the start again is a circle.
    fn reaches(from: &str, target: &str, seen: &mut Vec<String>) -> bool {
        let Some((_, next)) = ALLOWED.iter().find(|(f, _)| *f == from) else {
            return false;
        };
        for n in *next {
            if *n == target {
                return true;
            }
            if !seen.iter().any(|s| s == n) {
                seen.push(n.to_string());
                if reaches(n, target, seen) {
                    return true;
                }
            }
        }
        false
    }
    for (f, _) in ALLOWED {
        assert!(!reaches(f, f, &mut Vec::new()), "{f} reaches itself");
    }
}

/// Every `include_str!`/`include_bytes!` path in `dir`'s sources, with the file it is in.
fn includes(dir: &Path, out: &mut Vec<(PathBuf, String)>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            includes(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            let text = std::fs::read_to_string(&p).unwrap();
            for marker in ["include_str!(\"", "include_bytes!(\""] {
                for (i, _) in text.match_indices(marker) {
                    let rest = &text[i + marker.len()..];
                    let end = rest.find('"').unwrap();
                    out.push((p.clone(), rest[..end].to_string()));
                }
            }
        }
    }
}

#[test]
fn no_crate_includes_a_file_above_its_folder() {
    let mut found = 0;
    for (folder, _) in ALLOWED {
        let crate_dir = root().join(folder).canonicalize().unwrap();
        let mut inc = Vec::new();
        includes(&crate_dir, &mut inc);
        for (file, rel) in inc {
            found += 1;
            let target = file.parent().unwrap().join(&rel);
            let target = target
                .canonicalize()
                .unwrap_or_else(|e| panic!("{}: {rel}: {e}", file.display()));
            assert!(
                target.starts_with(&crate_dir),
                "{} includes {rel}, outside {folder}/",
                file.display()
            );
        }
    }
    // envs embeds its operator profiles; the walk must have seen that include.
    assert!(found >= 1);
}

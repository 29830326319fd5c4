//! The design document's citations hold: wherever a file of the repository cites
//! `docs/DESIGN.md` by a section — the file name followed by `, ` (or a space, or `'s `) and the
//! heading in double quotes — `docs/DESIGN.md` has a `##` or `###` heading of exactly that text,
//! and no file cites a design document by a path that is not a file of the repository (a copy
//! beside the repository, a bare name where none lies). A heading renamed in the design, or a
//! citation that names a section the design does not have, fails here with the file and line.
//!
//! The walk reads every text file under the repository root except `target/`, `vendor/`,
//! `.git/`, `fuzz/target/`, Python environments and caches, and lock files.

// Test helpers may unwrap: a failure is the test failing.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// The design document, relative to the repository root.
const DESIGN: &str = "docs/DESIGN.md";

/// The file name every citation ends in, spelled in two pieces so that this file cites nothing.
const NAME: &str = concat!("DESIGN", ".md");

/// Directories never walked, wherever they are.
const SKIP_DIRS: [&str; 8] = [
    ".git",
    "target",
    ".venv",
    "venv",
    "node_modules",
    "__pycache__",
    ".pytest_cache",
    ".mypy_cache",
];

/// Directories never walked, relative to the repository root.
const SKIP_ROOT_DIRS: [&str; 2] = ["vendor", "fuzz/target"];

/// Files larger than this are data, not source or docs, and are not read.
const MAX_FILE_BYTES: u64 = 2 << 20;

/// Lines after the one naming the design that a citation may continue on (a wrapped comment).
const CONTINUATION_LINES: usize = 2;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The `##` and `###` headings of a markdown text.
fn headings(text: &str) -> BTreeSet<String> {
    text.lines()
        .filter_map(|l| l.strip_prefix("### ").or_else(|| l.strip_prefix("## ")))
        .map(|h| h.trim().to_owned())
        .collect()
}

/// One mention of the design document: where, by which path, and the headings it names.
#[derive(Debug, PartialEq)]
struct Mention {
    /// 1-based line of the file name.
    line: usize,
    /// The path as written, ending in the file name.
    path: String,
    /// The quoted headings after it (none for a bare mention).
    headings: Vec<String>,
    /// A quoted heading that opens but does not close within the citation's lines.
    unterminated: bool,
}

fn is_path_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | '/')
}

/// `line` without its comment marker (`//!`, `///`, `//`, `#`, `*`, `>`) and indentation, so a
/// citation wrapped onto the next comment line reads on.
fn strip_comment(line: &str) -> &str {
    let t = line.trim_start();
    let t = ["//!", "///", "//", "#", "*", ">"]
        .iter()
        .find_map(|m| t.strip_prefix(m))
        .unwrap_or(t);
    t.trim_start()
}

/// The quoted headings at the start of `tail` (the text right after the file name): `, "A"`,
/// ` "A"` or `'s "A"`, then more joined by `, ` or ` and ` / ` or `. The second value is true
/// when a quote opens and does not close.
fn quoted_headings(tail: &str) -> (Vec<String>, bool) {
    let mut rest = tail.strip_prefix("'s").unwrap_or(tail);
    rest = rest.strip_prefix(',').unwrap_or(rest);
    if !rest.starts_with(' ') {
        return (Vec::new(), false);
    }
    let mut found = Vec::new();
    loop {
        let Some(open) = rest.trim_start().strip_prefix('"') else {
            return (found, false);
        };
        let Some(close) = open.find('"') else {
            return (found, true);
        };
        found.push(open[..close].to_owned());
        rest = &open[close + 1..];
        let next = [", and ", ", or ", ", ", " and ", " or "]
            .iter()
            .find_map(|sep| rest.strip_prefix(sep).filter(|r| r.starts_with('"')));
        match next {
            Some(after) => rest = after,
            None => return (found, false),
        }
    }
}

/// Every mention of the design document's file name in `text`.
fn mentions(text: &str) -> Vec<Mention> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        for (at, _) in line.match_indices(NAME) {
            let end = at + NAME.len();
            if line[end..].starts_with(|c: char| c.is_ascii_alphanumeric() || c == '_') {
                continue; // a longer name
            }
            let start = line[..at]
                .char_indices()
                .rev()
                .take_while(|&(_, c)| is_path_char(c))
                .last()
                .map_or(at, |(k, _)| k);
            let path = &line[start..end];
            if Path::new(path).file_name().and_then(|n| n.to_str()) != Some(NAME) {
                continue; // `MYDESIGN.md` and the like
            }
            let mut tail = line[end..].to_owned();
            for next in lines.iter().skip(i + 1).take(CONTINUATION_LINES) {
                tail.push(' ');
                tail.push_str(strip_comment(next));
            }
            let (headings, unterminated) = quoted_headings(&tail);
            out.push(Mention {
                line: i + 1,
                path: path.to_owned(),
                headings,
                unterminated,
            });
        }
    }
    out
}

/// The file a mention's path names: relative to the repository root or to the citing file's
/// folder, and inside the repository; `None` when neither is such a file.
fn resolve(root: &Path, file: &Path, path: &str) -> Option<PathBuf> {
    let root = root.canonicalize().ok()?;
    let dir = file.parent().unwrap_or(&root);
    [root.join(path), dir.join(path)]
        .into_iter()
        .filter_map(|p| p.canonicalize().ok())
        .find(|p| p.is_file() && p.starts_with(&root))
}

/// What is wrong with the mentions in `text` (the contents of `file`), and how many sections it
/// cites. `cache` keeps each design document's headings.
fn check_text(
    root: &Path,
    file: &Path,
    text: &str,
    cache: &mut BTreeMap<PathBuf, BTreeSet<String>>,
) -> (usize, Vec<String>) {
    let shown = file
        .strip_prefix(root)
        .unwrap_or(file)
        .display()
        .to_string();
    let mut cited = 0;
    let mut problems = Vec::new();
    for m in mentions(text) {
        let at = format!("{shown}:{}", m.line);
        let Some(target) = resolve(root, file, &m.path) else {
            problems.push(format!(
                "{at}: cites `{}`, which is not a file of the repository (the design is {DESIGN})",
                m.path
            ));
            continue;
        };
        if m.unterminated {
            problems.push(format!(
                "{at}: a quoted heading after `{}` does not close within {} lines",
                m.path,
                CONTINUATION_LINES + 1
            ));
        }
        let known = cache.entry(target.clone()).or_insert_with(|| {
            headings(&fs::read_to_string(&target).expect("reading the design document"))
        });
        for h in &m.headings {
            cited += 1;
            if !known.contains(h) {
                problems.push(format!(
                    "{at}: cites `{}`, \"{h}\", but {} has no heading `## {h}` (or `### {h}`)",
                    m.path,
                    target.strip_prefix(root).unwrap_or(&target).display()
                ));
            }
        }
    }
    (cited, problems)
}

/// Every file the check reads, in a stable order.
fn walk(root: &Path) -> Vec<PathBuf> {
    let skip_root: Vec<PathBuf> = SKIP_ROOT_DIRS.iter().map(|d| root.join(d)).collect();
    let mut files = Vec::new();
    let mut todo = vec![root.to_path_buf()];
    while let Some(dir) = todo.pop() {
        for entry in fs::read_dir(&dir).expect("listing a folder") {
            let entry = entry.expect("reading a folder entry");
            let path = entry.path();
            let kind = entry.file_type().expect("a file type");
            let name = entry.file_name().to_string_lossy().into_owned();
            if kind.is_dir() {
                if !SKIP_DIRS.contains(&name.as_str()) && !skip_root.contains(&path) {
                    todo.push(path);
                }
            } else if kind.is_file()
                && !name.ends_with(".lock")
                && entry.metadata().is_ok_and(|m| m.len() <= MAX_FILE_BYTES)
            {
                files.push(path);
            }
        }
    }
    files.sort();
    files
}

/// Checks every text file of the tree under `root`: (sections cited, problems).
fn check_tree(root: &Path) -> (usize, Vec<String>) {
    let mut cache = BTreeMap::new();
    let mut cited = 0;
    let mut problems = Vec::new();
    for file in walk(root) {
        let Ok(text) = fs::read_to_string(&file) else {
            continue; // not UTF-8: not a source or doc file
        };
        let (n, p) = check_text(root, &file, &text, &mut cache);
        cited += n;
        problems.extend(p);
    }
    (cited, problems)
}

#[test]
fn every_citation_of_the_design_names_one_of_its_headings() {
    let root = root();
    let (cited, problems) = check_tree(&root);
    assert!(
        problems.is_empty(),
        "{} bad citation(s) of the design:\n{}",
        problems.len(),
        problems.join("\n")
    );
    // The code cites the design by section in dozens of places; finding few means the walk or
    // the parser broke, not that the citations are right.
    assert!(cited > 20, "only {cited} cited sections found");
}

#[test]
fn the_design_has_the_sections_the_repository_relies_on() {
    let text = fs::read_to_string(root().join(DESIGN)).unwrap();
    let have = headings(&text);
    for h in [
        "Frames and units",
        "Start heights",
        "The paper's model",
        "Two typos in the paper",
        "Physics",
        "Sensors, devices and operators",
        "Scripted operators",
        "Episodes, attempts, metrics",
        "Evaluation",
        "GMM",
        "Files",
        "The main job",
    ] {
        assert!(have.contains(h), "{DESIGN} has no heading \"{h}\"");
    }
}

#[test]
fn the_parser_reads_every_citation_form_and_reports_what_is_wrong() {
    let root = root();
    let file = root.join("tests").join("virtual.rs");
    let text = format!(
        "//! The frame (docs/{NAME}, \"Frames and units\"), the model (docs/{NAME}'s \"GMM\"),\n\
         //! the physics (docs/{NAME} \"Physics\") and the design itself (docs/{NAME}).\n\
         /// Wrapped: docs/{NAME},\n\
         /// \"Sensors, devices and operators\" and \"Episodes,\n\
         /// attempts, metrics\"; two in a row.\n\
         // A section that does not exist: docs/{NAME}, \"No such heading\".\n\
         # A copy beside the repository: ../elsewhere/{NAME}, \"Physics\".\n\
         A bare name where none lies: {NAME}.\n\
         Not the design: MY{NAME}, {NAME}x.\n\
         Open: docs/{NAME}, \"Physics\n"
    );
    let found = mentions(&text);
    let summary: Vec<(usize, &str, Vec<&str>)> = found
        .iter()
        .map(|m| {
            let hs = m.headings.iter().map(String::as_str).collect();
            (m.line, m.path.as_str(), hs)
        })
        .collect();
    let design = format!("docs/{NAME}");
    let outside = format!("../elsewhere/{NAME}");
    assert_eq!(
        summary,
        vec![
            (1, design.as_str(), vec!["Frames and units"]),
            (1, design.as_str(), vec!["GMM"]),
            (2, design.as_str(), vec!["Physics"]),
            (2, design.as_str(), vec![]),
            (
                3,
                design.as_str(),
                vec![
                    "Sensors, devices and operators",
                    "Episodes, attempts, metrics"
                ]
            ),
            (6, design.as_str(), vec!["No such heading"]),
            (7, outside.as_str(), vec!["Physics"]),
            (8, NAME, vec![]),
            (10, design.as_str(), vec![]),
        ]
    );
    assert!(found.last().unwrap().unterminated);

    let (cited, problems) = check_text(&root, &file, &text, &mut BTreeMap::new());
    assert_eq!(cited, 6, "{problems:#?}");
    let expect = [
        "tests/virtual.rs:6: cites `docs/",
        "\"No such heading\", but docs/",
        "tests/virtual.rs:7: cites `../elsewhere/",
        "tests/virtual.rs:8: cites `DESIGN",
        "tests/virtual.rs:10: a quoted heading",
    ];
    assert_eq!(problems.len(), 4, "{problems:#?}");
    for e in expect {
        assert!(
            problems.iter().any(|p| p.contains(e)),
            "no problem mentions {e:?}: {problems:#?}"
        );
    }
}

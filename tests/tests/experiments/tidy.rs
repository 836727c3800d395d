//! Tidy: the dependency and documentation rules of ARCHITECTURE.md
//! ("Invariants") and issue #9, checked over `cargo metadata` and the
//! sources. An invariant nothing enforces is a wish (issue #9).
//!
//! It also runs `scripts/cite-style.py --check`: thesis references in
//! comments and docs are written "§6.12" (sections) and "eq. 8.19"
//! (equations), never as a bare number that could mean either.
//!
//! The rules are data ([`RULES`]); [`violations`] is a pure function from
//! a parsed [`Metadata`] and the heads of the source files to the list of
//! broken rules. The real test runs `cargo metadata --format-version 1
//! --offline --locked --filter-platform <host>` on the workspace, reads
//! every `src/**/*.rs` of every workspace crate, and asserts that list is
//! empty, printing every violation (dependencies only on other platforms
//! are not seen); the unit tests below run the same function on synthetic
//! metadata JSON, with a forbidden dependency added, and show that each
//! kind of rule fires, so the real test can fail.
//!
//! Invariants of the check: a "dependency" is a normal or build edge of the
//! resolved graph (dev-dependencies only build tests, examples and benches,
//! and are not part of what a crate ships); `Reach::Transitive` follows
//! such edges through every package, registry crates included; crate names
//! match a pattern exactly or as a prefix followed by `-` or `_`
//! (`polars` matches `polars-core`, `zstd` matches `zstd-sys`). A source
//! file is documented when its first line that is not blank, a plain `//`
//! comment or a one-line inner attribute `#![…]` is a `//!` (or `/*!`)
//! module doc.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::path::{Path, PathBuf};
use std::process::Command;

use serde::Deserialize;

/// The crates that may use polars directly: the table crate and the
/// analysis crate (ARCHITECTURE.md).
const POLARS_ALLOWED: &[&str] = &["agv_table", "agv_calibrate"];

/// The layers polars and Rerun stay out of, even indirectly (issue #9:
/// "polars stays out of the core, the log layer, the simulator and the
/// replay driver").
const POLARS_FREE: &[&str] =
    &["agv_types", "agv_guidance", "agv_log", "agv_sim", "agv_replay", "agv_validate", "agv_tune"];

/// polars, Rerun and the workspace crates that pull them in.
const TABLES_AND_VIEWER: &[&str] = &["polars", "rerun", "agv_table", "agv_viz"];

/// The layers that do no I/O: the types, the guidance core and the
/// odometric calibration.
const IO_FREE: &[&str] = &["agv_types", "agv_guidance", "agv_tune"];

/// Crates whose job is file I/O (the atomic writer, the log, MCAP).
const IO_CRATES: &[&str] = &["agv_fs", "agv_log", "mcap", "tempfile"];

/// Heavy crates the guidance core must not reach, even indirectly.
const HEAVY: &[&str] = &["mcap", "polars", "rerun", "clap", "zstd", "arrow"];

/// The only crate that may use anyhow and clap: the binary.
const BINARY: &str = "agvtool";

/// Who a rule applies to (workspace crates only).
#[derive(Debug, Clone, Copy)]
enum Who {
    /// These crates.
    Crates(&'static [&'static str]),
    /// Every workspace crate but these.
    AllExcept(&'static [&'static str]),
}

/// What a rule forbids.
#[derive(Debug, Clone, Copy)]
enum Deps {
    /// Packages matching these names (see the module doc).
    Named(&'static [&'static str]),
    /// Any workspace crate except these (and itself).
    WorkspaceExcept(&'static [&'static str]),
}

/// Direct dependencies only, or everything reachable through them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Reach {
    Direct,
    Transitive,
}

/// One rule of the table.
#[derive(Debug, Clone, Copy)]
enum Rule {
    /// `who` must not depend on `deps` (within `reach`).
    NoDeps { who: Who, deps: Deps, reach: Reach, why: &'static str },
    /// Every `src/**/*.rs` of every workspace crate starts with a module doc.
    ModuleDocs,
}

/// The dependency rules of ARCHITECTURE.md and issue #9.
const RULES: &[Rule] = &[
    Rule::NoDeps {
        who: Who::AllExcept(&["agv_log"]),
        deps: Deps::Named(&["mcap"]),
        reach: Reach::Direct,
        why: "only agv_log knows MCAP",
    },
    Rule::NoDeps {
        who: Who::AllExcept(&["agv_viz"]),
        deps: Deps::Named(&["rerun"]),
        reach: Reach::Direct,
        why: "only agv_viz knows Rerun",
    },
    Rule::NoDeps {
        who: Who::AllExcept(&["agv_viz", BINARY]),
        deps: Deps::Named(&["rerun"]),
        reach: Reach::Transitive,
        why: "no crate pulls Rerun in but agv_viz and the binary that wires it",
    },
    Rule::NoDeps {
        who: Who::AllExcept(POLARS_ALLOWED),
        deps: Deps::Named(&["polars"]),
        reach: Reach::Direct,
        why: "polars only in the table crate and the analysis crate (POLARS_ALLOWED)",
    },
    Rule::NoDeps {
        who: Who::Crates(POLARS_FREE),
        deps: Deps::Named(TABLES_AND_VIEWER),
        reach: Reach::Transitive,
        why: "polars and Rerun (and agv_table, agv_viz, which pull them in) stay out of the \
              core, the types, the log layer, the simulator and the replay driver",
    },
    Rule::NoDeps {
        who: Who::Crates(&["agv_guidance"]),
        deps: Deps::Named(HEAVY),
        reach: Reach::Transitive,
        why: "the guidance core depends on no heavy crate",
    },
    Rule::NoDeps {
        who: Who::Crates(IO_FREE),
        deps: Deps::Named(IO_CRATES),
        reach: Reach::Transitive,
        why: "the types and the guidance core do no I/O (no agv_fs, agv_log, mcap, tempfile)",
    },
    Rule::NoDeps {
        who: Who::Crates(&["agv_guidance"]),
        deps: Deps::WorkspaceExcept(&["agv_types"]),
        reach: Reach::Transitive,
        why: "the guidance core depends on no workspace crate but agv_types",
    },
    Rule::NoDeps {
        who: Who::Crates(&["agv_types"]),
        deps: Deps::WorkspaceExcept(&[]),
        reach: Reach::Transitive,
        why: "agv_types is the bottom layer",
    },
    Rule::NoDeps {
        who: Who::Crates(&["agv_replay"]),
        deps: Deps::Named(&["agv_sim"]),
        reach: Reach::Transitive,
        why: "the replay driver does not depend on the simulator",
    },
    Rule::NoDeps {
        who: Who::Crates(&["agv_validate"]),
        deps: Deps::Named(&["agv_sim"]),
        reach: Reach::Transitive,
        why: "validation scores logs against the truth they carry, not against the simulator",
    },
    Rule::NoDeps {
        who: Who::Crates(&["agv_import"]),
        deps: Deps::Named(&["polars", "rerun", "agv_table", "agv_viz", "agv_sim", "agv_replay"]),
        reach: Reach::Transitive,
        why: "the importer stays light: no polars, no Rerun, no simulator, no replay driver",
    },
    Rule::NoDeps {
        who: Who::Crates(&["agv_import"]),
        deps: Deps::WorkspaceExcept(&["agv_types", "agv_guidance", "agv_log", "agv_fs"]),
        reach: Reach::Transitive,
        why: "the importer depends on the types, the core's prepare, the log and agv_fs only",
    },
    Rule::NoDeps {
        who: Who::Crates(&["agv_tune"]),
        deps: Deps::WorkspaceExcept(&["agv_types", "agv_guidance"]),
        reach: Reach::Transitive,
        why: "the odometric calibration is named data in, estimates out: no simulator, log, \
              table or viewer crate",
    },
    Rule::NoDeps {
        who: Who::AllExcept(&[BINARY]),
        deps: Deps::Named(&["anyhow", "clap"]),
        reach: Reach::Direct,
        why: "anyhow and clap only in the binary agvtool; libraries return typed errors",
    },
    Rule::ModuleDocs,
];

// ---- the parsed metadata (only the fields the rules read) ----

/// `cargo metadata --format-version 1`, reduced.
#[derive(Debug, Deserialize)]
struct Metadata {
    packages: Vec<Package>,
    workspace_members: Vec<String>,
    resolve: Resolve,
}

#[derive(Debug, Deserialize)]
struct Package {
    name: String,
    id: String,
    manifest_path: PathBuf,
}

#[derive(Debug, Deserialize)]
struct Resolve {
    nodes: Vec<Node>,
}

#[derive(Debug, Deserialize)]
struct Node {
    id: String,
    deps: Vec<NodeDep>,
}

#[derive(Debug, Deserialize)]
struct NodeDep {
    pkg: String,
    dep_kinds: Vec<DepKind>,
}

#[derive(Debug, Deserialize)]
struct DepKind {
    /// `null` for a normal dependency, `"build"` or `"dev"`.
    kind: Option<String>,
}

/// The head of one source file of a workspace crate: its first significant
/// line (see the module doc), or `""` if it has none.
#[derive(Debug, Clone)]
struct SourceHead {
    krate: String,
    /// Relative to the workspace root, for the message.
    path: PathBuf,
    head: String,
}

/// The graph the rules are checked on: names by id, workspace crates, and
/// normal/build edges.
struct Graph<'a> {
    name: BTreeMap<&'a str, &'a str>,
    /// Workspace crate name → package id.
    members: BTreeMap<&'a str, &'a str>,
    edges: BTreeMap<&'a str, Vec<&'a str>>,
}

impl<'a> Graph<'a> {
    fn new(meta: &'a Metadata) -> Self {
        let name = meta.packages.iter().map(|p| (p.id.as_str(), p.name.as_str())).collect();
        let members = meta
            .packages
            .iter()
            .filter(|p| meta.workspace_members.contains(&p.id))
            .map(|p| (p.name.as_str(), p.id.as_str()))
            .collect();
        let edges = meta
            .resolve
            .nodes
            .iter()
            .map(|n| {
                let deps = n
                    .deps
                    .iter()
                    .filter(|d| d.dep_kinds.iter().any(|k| k.kind.as_deref() != Some("dev")))
                    .map(|d| d.pkg.as_str())
                    .collect();
                (n.id.as_str(), deps)
            })
            .collect();
        Self { name, members, edges }
    }

    fn name_of(&self, id: &'a str) -> &'a str {
        self.name.get(id).copied().unwrap_or(id)
    }

    /// The workspace crates a rule applies to.
    fn who(&self, who: Who) -> Vec<&'a str> {
        self.members
            .keys()
            .copied()
            .filter(|m| match who {
                Who::Crates(list) => list.contains(m),
                Who::AllExcept(list) => !list.contains(m),
            })
            .collect()
    }

    /// Every package reachable from `from` within `reach`, each with the
    /// path of crate names that reaches it (for the message).
    fn reachable(&self, from: &'a str, reach: Reach) -> Vec<(&'a str, Vec<&'a str>)> {
        let mut seen = BTreeSet::from([from]);
        let mut queue = VecDeque::from([(from, vec![self.name_of(from)])]);
        let mut found = Vec::new();
        while let Some((id, path)) = queue.pop_front() {
            for &dep in self.edges.get(id).into_iter().flatten() {
                if !seen.insert(dep) {
                    continue;
                }
                let mut p = path.clone();
                p.push(self.name_of(dep));
                if reach == Reach::Transitive {
                    queue.push_back((dep, p.clone()));
                }
                found.push((dep, p));
            }
        }
        found
    }
}

/// `name` is `pattern` or `pattern-…` / `pattern_…`.
fn name_matches(name: &str, pattern: &str) -> bool {
    name.strip_prefix(pattern)
        .is_some_and(|rest| rest.is_empty() || rest.starts_with('-') || rest.starts_with('_'))
}

/// The first line of `text` that is not blank, a plain `//` comment or a
/// one-line inner attribute, trimmed (`""` if there is none).
fn first_significant_line(text: &str) -> &str {
    text.lines()
        .map(str::trim)
        .find(|l| {
            let plain_comment =
                l.starts_with("//") && !l.starts_with("///") && !l.starts_with("//!");
            let inner_attribute = l.starts_with("#![") && l.ends_with(']');
            !(l.is_empty() || plain_comment || inner_attribute)
        })
        .unwrap_or("")
}

/// A head that is a module doc.
fn is_module_doc(head: &str) -> bool {
    head.starts_with("//!") || head.starts_with("/*!")
}

/// Every broken rule, one message each.
fn violations(meta: &Metadata, sources: &[SourceHead], rules: &[Rule]) -> Vec<String> {
    let g = Graph::new(meta);
    let mut out = Vec::new();
    for rule in rules {
        match *rule {
            Rule::NoDeps { who, deps, reach, why } => {
                for krate in g.who(who) {
                    let Some(&id) = g.members.get(krate) else { continue };
                    for (dep, path) in g.reachable(id, reach) {
                        let dep_name = g.name_of(dep);
                        let forbidden = match deps {
                            Deps::Named(names) => names.iter().any(|n| name_matches(dep_name, n)),
                            Deps::WorkspaceExcept(allowed) => {
                                g.members.contains_key(dep_name) && !allowed.contains(&dep_name)
                            }
                        };
                        if forbidden {
                            out.push(format!(
                                "{krate} depends on {dep_name} ({}): {why}",
                                path.join(" → ")
                            ));
                        }
                    }
                }
            }
            Rule::ModuleDocs => {
                for s in sources.iter().filter(|s| !is_module_doc(&s.head)) {
                    out.push(format!(
                        "{}: {} does not start with a `//!` module doc (first line: {:?})",
                        s.krate,
                        s.path.display(),
                        s.head
                    ));
                }
            }
        }
    }
    out
}

/// Every `.rs` file under `dir`, recursively, sorted.
fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let entries =
        std::fs::read_dir(dir).unwrap_or_else(|e| panic!("reading {}: {e}", dir.display()));
    let mut paths: Vec<_> = entries.map(|e| e.expect("directory entry").path()).collect();
    paths.sort();
    for p in paths {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The head of every `src/**/*.rs` of every workspace crate.
fn source_heads(meta: &Metadata, root: &Path) -> Vec<SourceHead> {
    let mut heads = Vec::new();
    for p in meta.packages.iter().filter(|p| meta.workspace_members.contains(&p.id)) {
        let src = p.manifest_path.parent().expect("manifest in a directory").join("src");
        let mut files = Vec::new();
        rust_files(&src, &mut files);
        for f in files {
            let text = std::fs::read_to_string(&f)
                .unwrap_or_else(|e| panic!("reading {}: {e}", f.display()));
            heads.push(SourceHead {
                krate: p.name.clone(),
                path: f.strip_prefix(root).unwrap_or(&f).to_path_buf(),
                head: first_significant_line(&text).to_string(),
            });
        }
    }
    heads
}

/// The resolved graph of the workspace for the host platform. Filtered to
/// the host because the offline registry cache holds only the packages this
/// platform builds (an unfiltered `cargo metadata --offline` fails on a
/// Windows-only crate it cannot download). With dependencies (not
/// `--no-deps`): the transitive rules need the registry crates' edges.
fn workspace_metadata() -> Metadata {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| env!("CARGO").into());
    let version = Command::new(&cargo).arg("-vV").output().expect("running cargo -vV");
    let version = String::from_utf8_lossy(&version.stdout);
    let host = version
        .lines()
        .find_map(|l| l.strip_prefix("host: "))
        .unwrap_or_else(|| panic!("no host triple in `cargo -vV`: {version}"));
    let manifest = agv_system_tests::workspace_root().join("Cargo.toml");
    let out = Command::new(&cargo)
        .args(["metadata", "--format-version", "1", "--offline", "--locked"])
        .args(["--filter-platform", host, "--manifest-path"])
        .arg(&manifest)
        .output()
        .expect("running cargo metadata");
    assert!(
        out.status.success(),
        "cargo metadata failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("parsing cargo metadata")
}

#[test]
fn workspace_keeps_the_dependency_rules() {
    let meta = workspace_metadata();
    let root = agv_system_tests::workspace_root();
    let heads = source_heads(&meta, &root);
    // The rules are not vacuous: the crates they name are there, the graph
    // has the edges that the allowed cases need, and every crate's sources
    // were read.
    let g = Graph::new(&meta);
    for krate in POLARS_FREE.iter().chain(TABLES_AND_VIEWER).chain(IO_CRATES).chain(&[BINARY]) {
        if krate.starts_with("agv") {
            assert!(g.members.contains_key(krate), "{krate} not in the workspace");
        }
    }
    let reaches = |from: &str, reach, to: &str| {
        g.reachable(g.members[from], reach).iter().any(|(d, _)| g.name_of(d) == to)
    };
    assert!(reaches("agv_log", Reach::Direct, "mcap"));
    assert!(reaches("agv_log", Reach::Direct, "agv_fs"));
    assert!(reaches("agv_viz", Reach::Direct, "rerun"));
    assert!(reaches("agv_table", Reach::Direct, "polars"));
    assert!(reaches(BINARY, Reach::Transitive, "rerun"));
    assert!(reaches(BINARY, Reach::Direct, "anyhow"));
    assert!(reaches("agv_guidance", Reach::Direct, "agv_types"));
    for krate in g.members.keys() {
        assert!(heads.iter().any(|h| h.krate == *krate), "no sources read for {krate}");
    }
    assert!(heads.len() >= 100, "only {} source files read", heads.len());

    let found = violations(&meta, &heads, RULES);
    assert!(
        found.is_empty(),
        "{} rule(s) of ARCHITECTURE.md broken:\n  {}",
        found.len(),
        found.join("\n  ")
    );
}

// ---- the check on synthetic metadata ----

/// A literal `cargo metadata` document (trimmed, with fields the check
/// ignores left in): the replay driver depends on the simulator.
const REPLAY_ON_SIM_JSON: &str = r#"{
  "packages": [
    { "name": "agv_sim", "version": "0.1.0", "id": "path+file:///ws/crates/agv_sim#0.1.0",
      "manifest_path": "/ws/crates/agv_sim/Cargo.toml", "dependencies": [], "targets": [] },
    { "name": "agv_replay", "version": "0.1.0", "id": "path+file:///ws/crates/agv_replay#0.1.0",
      "manifest_path": "/ws/crates/agv_replay/Cargo.toml", "dependencies": [], "targets": [] }
  ],
  "workspace_members": [
    "path+file:///ws/crates/agv_sim#0.1.0",
    "path+file:///ws/crates/agv_replay#0.1.0"
  ],
  "resolve": {
    "nodes": [
      { "id": "path+file:///ws/crates/agv_sim#0.1.0", "dependencies": [], "deps": [],
        "features": [] },
      { "id": "path+file:///ws/crates/agv_replay#0.1.0",
        "dependencies": ["path+file:///ws/crates/agv_sim#0.1.0"],
        "deps": [{ "name": "agv_sim", "pkg": "path+file:///ws/crates/agv_sim#0.1.0",
                   "dep_kinds": [{ "kind": null, "target": null }] }],
        "features": [] }
    ],
    "root": null
  },
  "target_directory": "/ws/target",
  "version": 1,
  "workspace_root": "/ws"
}"#;

#[test]
fn tidy_check_reports_a_violation_in_literal_metadata_json() {
    let meta: Metadata = serde_json::from_str(REPLAY_ON_SIM_JSON).expect("synthetic JSON parses");
    assert_eq!(
        violations(&meta, &[], RULES),
        ["agv_replay depends on agv_sim (agv_replay → agv_sim): the replay driver does not \
          depend on the simulator"]
    );
}

/// The workspace crates of the synthetic graph (`agvtool` is the binary).
const SYNTHETIC_MEMBERS: &[&str] = &[
    "agv_types",
    "agv_fs",
    "agv_guidance",
    "agv_log",
    "agv_sim",
    "agv_replay",
    "agv_table",
    "agv_calibrate",
    "agv_viz",
    "agvtool",
];

/// Edges of a graph that keeps every rule (main's, reduced): `(from, to,
/// kind)` with kind `None` (normal), `"build"` or `"dev"`.
const GOOD: &[(&str, &str, Option<&str>)] = &[
    ("agv_types", "toml", None),
    ("agv_types", "proptest", Some("dev")),
    ("agv_guidance", "agv_types", None),
    ("agv_guidance", "statrs", None),
    ("agv_guidance", "proptest", Some("dev")),
    ("agv_fs", "tempfile", None),
    ("agv_log", "agv_types", None),
    ("agv_log", "agv_fs", None),
    ("agv_log", "mcap", None),
    ("mcap", "zstd", None),
    ("zstd", "zstd-sys", None),
    ("zstd-sys", "cc", Some("build")),
    ("agv_sim", "agv_guidance", None),
    ("agv_sim", "agv_log", None),
    ("agv_replay", "agv_guidance", None),
    ("agv_replay", "agv_log", None),
    ("agv_table", "agv_replay", None),
    ("agv_table", "polars", None),
    ("polars", "polars-core", None),
    ("agv_calibrate", "agv_table", None),
    ("agv_calibrate", "polars", None),
    ("agv_calibrate", "agv_sim", Some("dev")),
    ("agv_viz", "agv_replay", None),
    ("agv_viz", "rerun", None),
    ("agv_viz", "agv_sim", Some("dev")),
    ("rerun", "anyhow", None),
    ("rerun", "clap", None),
    ("agvtool", "agv_viz", None),
    ("agvtool", "agv_calibrate", None),
    ("agvtool", "agv_sim", None),
    ("agvtool", "anyhow", None),
    ("agvtool", "clap", None),
];

fn synthetic_id(name: &str) -> String {
    format!("path+file:///ws/{name}#0.1.0")
}

/// A `cargo metadata` document with the given edges, parsed as the real
/// one is.
fn synthetic(edges: &[(&str, &str, Option<&str>)]) -> Metadata {
    let mut names: BTreeSet<&str> = SYNTHETIC_MEMBERS.iter().copied().collect();
    names.extend(edges.iter().flat_map(|&(a, b, _)| [a, b]));
    let packages: Vec<_> = names
        .iter()
        .map(|&n| {
            serde_json::json!({
                "name": n,
                "id": synthetic_id(n),
                "manifest_path": format!("/ws/{n}/Cargo.toml"),
            })
        })
        .collect();
    let nodes: Vec<_> = names
        .iter()
        .map(|&n| {
            let deps: Vec<_> = edges
                .iter()
                .filter(|e| e.0 == n)
                .map(|&(_, to, kind)| {
                    serde_json::json!({
                        "name": to,
                        "pkg": synthetic_id(to),
                        "dep_kinds": [{ "kind": kind, "target": null }],
                    })
                })
                .collect();
            serde_json::json!({ "id": synthetic_id(n), "deps": deps })
        })
        .collect();
    let members: Vec<_> = SYNTHETIC_MEMBERS.iter().map(|n| synthetic_id(n)).collect();
    serde_json::from_value(serde_json::json!({
        "packages": packages,
        "workspace_members": members,
        "resolve": { "nodes": nodes, "root": null },
        "version": 1,
    }))
    .expect("synthetic metadata parses")
}

/// One documented `src/lib.rs` per synthetic crate.
fn documented() -> Vec<SourceHead> {
    SYNTHETIC_MEMBERS
        .iter()
        .map(|n| SourceHead {
            krate: n.to_string(),
            path: PathBuf::from(format!("crates/{n}/src/lib.rs")),
            head: "//! A documented crate.".to_string(),
        })
        .collect()
}

/// The violations of `GOOD` plus `extra`.
fn with(extra: &[(&'static str, &'static str, Option<&'static str>)]) -> Vec<String> {
    let edges: Vec<_> = GOOD.iter().chain(extra).copied().collect();
    violations(&synthetic(&edges), &documented(), RULES)
}

#[test]
fn tidy_check_passes_a_graph_that_keeps_the_rules() {
    assert_eq!(with(&[]), Vec::<String>::new());
}

#[test]
fn tidy_check_fails_when_a_forbidden_dependency_is_added() {
    // Each case: a forbidden edge, and a phrase its message must contain.
    let cases: &[(&str, &str, &str)] = &[
        ("agv_guidance", "mcap", "agv_guidance depends on mcap (agv_guidance → mcap)"),
        ("agv_sim", "mcap", "only agv_log knows MCAP"),
        ("agv_replay", "rerun", "only agv_viz knows Rerun"),
        ("agvtool", "rerun", "agvtool depends on rerun (agvtool → rerun): only agv_viz"),
        ("agv_log", "agv_viz", "agv_log depends on rerun (agv_log → agv_viz → rerun)"),
        ("agv_log", "agv_viz", "agv_log depends on agv_viz (agv_log → agv_viz): polars and Rerun"),
        ("agv_sim", "agv_table", "agv_sim depends on polars (agv_sim → agv_table → polars)"),
        ("agv_types", "polars", "agv_types depends on polars (agv_types → polars): polars and"),
        ("agv_replay", "polars", "polars only in the table crate and the analysis crate"),
        ("agv_replay", "agv_table", "agv_replay depends on agv_table (agv_replay → agv_table)"),
        ("agv_guidance", "agv_fs", "the types and the guidance core do no I/O"),
        ("agv_types", "tempfile", "agv_types depends on tempfile (agv_types → tempfile)"),
        ("agv_types", "mcap", "agv_types depends on mcap"),
        ("agv_guidance", "agv_log", "agv_guidance depends on agv_log"),
        ("agv_guidance", "clap", "the guidance core depends on no heavy crate"),
        ("agv_types", "agv_guidance", "agv_types is the bottom layer"),
        ("agv_replay", "agv_sim", "the replay driver does not depend on the simulator"),
        ("agv_calibrate", "anyhow", "agv_calibrate depends on anyhow (agv_calibrate → anyhow)"),
        ("agv_table", "clap", "anyhow and clap only in the binary"),
    ];
    for &(from, to, phrase) in cases {
        let found = with(&[(from, to, None)]);
        assert!(
            found.iter().any(|v| v.contains(phrase)),
            "adding {from} → {to}: expected a violation containing {phrase:?}, got {found:#?}"
        );
    }
    // A transitive rule also catches a chain through registry crates, and
    // through the workspace (the replay driver reaching the simulator).
    let found = with(&[("agv_guidance", "some_crate", None), ("some_crate", "zstd-sys", None)]);
    assert!(found.iter().any(|v| v.contains("agv_guidance → some_crate → zstd-sys")), "{found:?}");
    let found = with(&[("agv_log", "agv_sim", None)]);
    assert!(found.iter().any(|v| v.contains("agv_replay → agv_log → agv_sim")), "{found:?}");
    // Dev-dependencies are not part of what a crate ships.
    assert_eq!(with(&[("agv_guidance", "agv_log", Some("dev"))]), Vec::<String>::new());
    assert_eq!(with(&[("agv_replay", "agv_sim", Some("dev"))]), Vec::<String>::new());
}

#[test]
fn tidy_check_fails_when_a_source_file_lacks_its_module_doc() {
    let mut heads = documented();
    for (path, text) in [
        ("crates/agv_sim/src/rig.rs", "use std::fmt;\n"),
        (
            "crates/agv_sim/src/noise.rs",
            "/// An item's doc, not the module's.\npub struct Noise;\n",
        ),
        ("crates/agv_sim/src/empty.rs", "\n// only a comment\n"),
        ("crates/agv_sim/src/ok.rs", "// SPDX: MIT\n\n#![allow(dead_code)]\n//! Documented.\n"),
        ("crates/agv_sim/src/block.rs", "/*! Documented too. */\n"),
    ] {
        heads.push(SourceHead {
            krate: "agv_sim".into(),
            path: path.into(),
            head: first_significant_line(text).into(),
        });
    }
    let found = violations(&synthetic(GOOD), &heads, RULES);
    assert_eq!(
        found,
        [
            "agv_sim: crates/agv_sim/src/rig.rs does not start with a `//!` module doc (first \
             line: \"use std::fmt;\")",
            "agv_sim: crates/agv_sim/src/noise.rs does not start with a `//!` module doc (first \
             line: \"/// An item's doc, not the module's.\")",
            "agv_sim: crates/agv_sim/src/empty.rs does not start with a `//!` module doc (first \
             line: \"\")",
        ]
    );
}

#[test]
fn crate_name_patterns_match_whole_name_parts() {
    assert!(name_matches("polars", "polars") && name_matches("polars-core", "polars"));
    assert!(name_matches("zstd-sys", "zstd") && name_matches("clap_builder", "clap"));
    assert!(!name_matches("polarsx", "polars") && !name_matches("arrowhead", "arrow"));
}

// ---- one citation style for thesis references ----
//
// Issue #9 ("Readable references"): "§6.12" for sections, "eq. 8.19" for
// equations, never a bare "6.12". The rules (which numbers are the thesis'
// real sections and equations, read from the thesis text; which numbers are
// values; how lists and ranges are written) live once, in
// `scripts/cite-style.py`; these tests run its `--check` rather than keep a
// second copy of them here that could drift. Both skip, with a note, when
// python3 or the thesis text (exit status 3) is not there.

/// Runs `scripts/cite-style.py --check` (plus `extra` arguments) from the
/// workspace root; `None` when the check cannot run here.
fn cite_style_check(extra: &[&std::ffi::OsStr]) -> Option<std::process::Output> {
    let root = agv_system_tests::workspace_root();
    let out = match Command::new("python3")
        .arg(root.join("scripts").join("cite-style.py"))
        .arg("--check")
        .args(extra)
        .current_dir(&root)
        .output()
    {
        Ok(out) => out,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound && std::env::var_os("CI").is_none() => {
            eprintln!("skipped: python3 not found ({e}); under CI this fails");
            return None;
        }
        Err(e) => panic!("running scripts/cite-style.py: {e}"),
    };
    if out.status.code() == Some(3) {
        let why = String::from_utf8_lossy(&out.stderr);
        assert!(std::env::var_os("CI").is_none(), "cite-style.py cannot run under CI: {why}");
        eprintln!("skipped: {}", why.trim());
        return None;
    }
    Some(out)
}

#[test]
fn thesis_references_use_one_citation_style() {
    let Some(out) = cite_style_check(&[]) else {
        return;
    };
    assert!(
        out.status.success(),
        "bare thesis references in comments or docs (run `python3 scripts/cite-style.py` \
         to restyle them, `--dry-run` to see how):\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn citation_check_fails_on_a_bare_reference() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let src = dir.path().join("crates").join("x").join("src");
    std::fs::create_dir_all(&src).expect("creating the synthetic crate");
    std::fs::write(
        src.join("lib.rs"),
        "//! Notch detection (thesis §8.6, eq. 8.1).\n\
         /// Correction (4.3, 6.12), 0.5 m from the board.\n\
         pub const NOT_A_REFERENCE: &str = \"6.12\";\n\
         pub fn gain() -> f64 {\n    4.3 // a value, not eq. 4.3\n}\n",
    )
    .expect("writing the synthetic source");
    let root_arg = [std::ffi::OsStr::new("--root"), dir.path().as_os_str()];
    let Some(out) = cite_style_check(&root_arg) else {
        return;
    };
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    // Only the doc line with the bare pair: the styled header, the string
    // literal and the number in code are not references.
    let lines: Vec<&str> = stdout.lines().filter(|l| l.starts_with("crates/")).collect();
    assert_eq!(lines.len(), 1, "{stdout}");
    assert!(lines[0].starts_with("crates/x/src/lib.rs:2:"), "{stdout}");
}

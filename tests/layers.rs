//! The layer tower and the rooms inside it, checked on the sources (its own
//! test binary, built with and without the `torch` feature):
//! - every `crate::<module>` a file of src/ names sits below the file's own
//!   top-level module, so no layer imports one above it;
//! - inside a folder, the sibling files (and sub-folders) that name each
//!   other form no cycle: a type lives in the file that every user of it can
//!   reach without coming back;
//! - the binary's src/cli/ uses the library only.
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Top-level modules from the bottom; a module may use those of a lower rank only.
const LAYERS: &[(&str, u32)] = &[
    ("util", 0),
    ("physics", 1),
    ("robot", 2),
    ("scene", 3),
    ("render", 4),
    ("task", 4),
    ("dataset", 4),
    ("detect", 5),
    ("track", 5),
    ("localize", 6),
    ("env", 7),
    ("pipeline", 8),
    ("rl", 8),
    ("learn", 9),
    ("config", 10),
    ("app", 11),
];

fn src_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// A source without its comments and without its `#[cfg(test)]` module (the
/// tests at a file's end, whose `super::` is the file itself).
fn code_of(text: &str) -> String {
    let mut lines = Vec::new();
    let mut iter = text.lines().peekable();
    while let Some(line) = iter.next() {
        if line.trim() == "#[cfg(test)]" && iter.peek().is_some_and(|next| next.contains("mod ") && next.trim_end().ends_with('{')) {
            break;
        }
        lines.push(line.split("//").next().unwrap_or(""));
    }
    lines.join("\n")
}

fn ident(s: &str) -> String {
    s.trim_start().chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect()
}

/// Every path a source names that starts at `crate::`, `super::` or
/// `self::`, as its segments (`use a::{b, c::d}` gives `a::b` and `a::c`),
/// keeping the leading keyword.
fn named_paths(code: &str) -> Vec<Vec<String>> {
    let mut found = Vec::new();
    let bytes = code.as_bytes();
    for start in ["crate::", "super::", "self::"] {
        let mut from = 0;
        while let Some(i) = code[from..].find(start) {
            let at = from + i;
            from = at + start.len();
            // Only a path's first segment: not `foo::super::` or `xcrate::`.
            if at > 0 && (bytes[at - 1].is_ascii_alphanumeric() || bytes[at - 1] == b'_' || bytes[at - 1] == b':') {
                continue;
            }
            let mut head = vec![start.trim_end_matches("::").to_string()];
            let mut rest = &code[from..];
            loop {
                if let Some(group) = rest.strip_prefix('{') {
                    let end = group.find('}').unwrap_or(group.len());
                    for item in group[..end].split(',') {
                        let mut path = head.clone();
                        for seg in item.trim().split("::") {
                            let seg = ident(seg);
                            if seg.is_empty() || seg == "self" {
                                break;
                            }
                            path.push(seg);
                        }
                        found.push(path);
                    }
                    break;
                }
                let seg = ident(rest);
                if seg.is_empty() {
                    break;
                }
                rest = &rest[seg.len()..];
                head.push(seg);
                match rest.strip_prefix("::") {
                    Some(r) if head.len() < 8 => rest = r,
                    _ => {
                        found.push(head.clone());
                        break;
                    }
                }
            }
        }
    }
    found
}

/// A source file as the module path it defines (`env/vec_env.rs` ->
/// `["env", "vec_env"]`, `env/mod.rs` -> `["env"]`).
fn module_path(rel: &Path) -> Vec<String> {
    let mut parts: Vec<String> = rel.components().map(|c| c.as_os_str().to_string_lossy().to_string()).collect();
    let last = parts.pop().unwrap();
    if last != "mod.rs" && last != "lib.rs" && last != "main.rs" {
        parts.push(last.trim_end_matches(".rs").to_string());
    }
    parts
}

/// The absolute module path a named path points into, from the module
/// `here` (`super` climbs one, `self` stays), without the leading keyword.
fn absolute(here: &[String], path: &[String]) -> Vec<String> {
    let mut base: Vec<String> = match path[0].as_str() {
        "crate" => Vec::new(),
        _ => here.to_vec(),
    };
    let mut segs = path[1..].iter().peekable();
    if path[0] == "super" {
        base.pop();
    }
    while segs.peek().is_some_and(|s| *s == "super") {
        segs.next();
        base.pop();
    }
    base.extend(segs.filter(|s| *s != "self").cloned());
    base
}

/// The source modules of src/ (path -> code) and, for each folder, the names
/// its mod.rs re-exports or declares, mapped to the child module they come
/// from (`pub use grasp_env::{EnvError, ...}` maps `EnvError` to `grasp_env`).
struct Tree {
    code: BTreeMap<Vec<String>, String>,
    exports: BTreeMap<Vec<String>, BTreeMap<String, String>>,
}

fn tree() -> Tree {
    let src = src_dir();
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut code = BTreeMap::new();
    let mut exports: BTreeMap<Vec<String>, BTreeMap<String, String>> = BTreeMap::new();
    for file in &files {
        let rel = file.strip_prefix(&src).unwrap();
        let module = module_path(rel);
        let text = code_of(&std::fs::read_to_string(file).unwrap());
        let table = exports.entry(module.clone()).or_default();
        for stmt in text.split(';') {
            let stmt = stmt.trim();
            let body = stmt.rsplit(']').next().unwrap_or(stmt).trim();
            if let Some(m) = body.strip_prefix("mod ").or_else(|| body.strip_prefix("pub mod ")) {
                table.insert(ident(m), ident(m));
            } else if let Some(u) = body.strip_prefix("pub use ") {
                let child = ident(u);
                let rest = &u[child.len()..];
                let names: Vec<&str> = match rest.find('{') {
                    Some(i) => rest[i + 1..].trim_end_matches('}').split(',').collect(),
                    None => vec![rest.trim_start_matches("::")],
                };
                for name in names {
                    let alias = name.rsplit(" as ").next().unwrap_or(name).rsplit("::").next().unwrap_or(name);
                    let alias = ident(alias);
                    if !alias.is_empty() {
                        table.insert(alias, child.clone());
                    }
                }
            }
        }
        code.insert(module, text);
    }
    Tree { code, exports }
}

#[test]
fn no_module_imports_a_layer_above_its_own() {
    let rank: BTreeMap<&str, u32> = LAYERS.iter().copied().collect();
    let tree = tree();
    let mut violations = Vec::new();
    let mut checked = 0;
    for (module, code) in &tree.code {
        let Some(top) = module.first() else { continue };
        if top == "cli" {
            continue;
        }
        let own = *rank.get(top.as_str()).unwrap_or_else(|| panic!("src/{top} is in no layer: add it to LAYERS"));
        for path in named_paths(code) {
            let target = absolute(module, &path);
            let Some(name) = target.first() else { continue };
            if name == top {
                continue;
            }
            checked += 1;
            match rank.get(name.as_str()) {
                Some(&r) if r < own => {}
                Some(&r) => violations.push(format!("src/{} ({top}, layer {own}) uses crate::{name} (layer {r})", module.join("/"))),
                None => violations.push(format!("src/{} uses crate::{name}, which is in no layer", module.join("/"))),
            }
        }
    }
    assert!(checked > 100, "only {checked} imports found: the scan is broken");
    assert!(violations.is_empty(), "imports against the layers:\n{}", violations.join("\n"));
}

/// The edges between sibling modules: `from -> to` inside a folder, for
/// every path one module names into another of the same folder.
fn sibling_edges(tree: &Tree) -> BTreeMap<Vec<String>, BTreeSet<(String, String)>> {
    let mut edges: BTreeMap<Vec<String>, BTreeSet<(String, String)>> = BTreeMap::new();
    for (module, code) in &tree.code {
        for path in named_paths(code) {
            let target = absolute(module, &path);
            let common = module.iter().zip(&target).take_while(|(a, b)| a == b).count();
            if common >= module.len() || common >= target.len() {
                continue; // into itself or its own children, or a folder's own mod.rs
            }
            let folder = module[..common].to_vec();
            let from = module[common].clone();
            let named = &target[common];
            let Some(to) = tree.exports.get(&folder).and_then(|t| t.get(named)) else {
                continue; // defined in the folder's mod.rs (or lib.rs), or not ours
            };
            if *to != from {
                edges.entry(folder).or_default().insert((from, to.clone()));
            }
        }
    }
    edges
}

/// A cycle in a directed graph, as the nodes along it, if there is one.
fn find_cycle(edges: &BTreeSet<(String, String)>) -> Option<Vec<String>> {
    fn visit(
        node: &str,
        edges: &BTreeSet<(String, String)>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(node.to_string(), 1);
        stack.push(node.to_string());
        for (_, next) in edges.iter().filter(|(a, _)| a == node) {
            match state.get(next.as_str()) {
                Some(1) => {
                    let at = stack.iter().position(|n| n == next).unwrap();
                    let mut cycle = stack[at..].to_vec();
                    cycle.push(next.clone());
                    return Some(cycle);
                }
                Some(_) => {}
                None => {
                    if let Some(c) = visit(next, edges, state, stack) {
                        return Some(c);
                    }
                }
            }
        }
        stack.pop();
        state.insert(node.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    let nodes: BTreeSet<&String> = edges.iter().map(|(a, _)| a).collect();
    for node in nodes {
        if !state.contains_key(node.as_str()) {
            if let Some(c) = visit(node, edges, &mut state, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

#[test]
fn no_sibling_files_import_each_other_in_a_circle() {
    let tree = tree();
    let edges = sibling_edges(&tree);
    let total: usize = edges.values().map(|e| e.len()).sum();
    assert!(total > 100, "only {total} edges between sibling files found: the scan is broken");
    let cycles: Vec<String> =
        edges.iter().filter_map(|(folder, e)| find_cycle(e).map(|c| format!("src/{}/: {}", folder.join("/"), c.join(" -> ")))).collect();
    assert!(cycles.is_empty(), "sibling modules in a circle (move the shared type to a file both can reach):\n{}", cycles.join("\n"));
}

#[test]
fn the_binary_uses_the_library_only() {
    let tree = tree();
    for (module, code) in tree.code.iter().filter(|(m, _)| m.first().is_some_and(|t| t == "cli")) {
        let bad: Vec<String> =
            named_paths(code).iter().map(|p| absolute(module, p)).filter_map(|t| t.first().cloned()).filter(|n| n != "cli").collect();
        assert!(bad.is_empty(), "src/{} reaches into crate::{bad:?}; the CLI goes through beltgrasp::", module.join("/"));
    }
}

#[test]
fn the_scan_reads_plain_grouped_and_relative_paths() {
    let text = "use crate::scene::Cell;\nuse crate::{physics, robot::Panda};\n// crate::app in a comment\n\
                let x = crate::util::write_file;\nuse super::config::{self, EnvSpec};\nuse super::{a, b::C};";
    let paths: Vec<String> = named_paths(&code_of(text)).iter().map(|p| p.join("::")).collect();
    assert_eq!(
        paths,
        [
            "crate::scene::Cell",
            "crate::physics",
            "crate::robot::Panda",
            "crate::util::write_file",
            "super::config",
            "super::config::EnvSpec",
            "super::a",
            "super::b::C"
        ]
    );
    let here: Vec<String> = ["app", "bench", "learn"].map(String::from).to_vec();
    let up: Vec<String> = ["super", "super", "eval", "run"].map(String::from).to_vec();
    assert_eq!(absolute(&here, &up), ["app", "eval", "run"]);
    let edges: BTreeSet<(String, String)> =
        [("a", "b"), ("b", "c"), ("c", "a"), ("c", "d")].iter().map(|(x, y)| (x.to_string(), y.to_string())).collect();
    assert_eq!(find_cycle(&edges).unwrap(), ["a", "b", "c", "a"]);
    let acyclic: BTreeSet<(String, String)> = edges.iter().filter(|(x, _)| x != "c").cloned().collect();
    assert_eq!(find_cycle(&acyclic), None);
}

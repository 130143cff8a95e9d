//! The layer tower, checked on the sources: every `crate::<module>` a file
//! of src/ names must sit below the file's own top-level module, so there is
//! no import cycle between modules and no import from a layer to one above it.
//! The binary's src/cli/ sits above everything and uses the library only.
use std::collections::BTreeMap;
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
    ("perception", 5),
    ("env", 6),
    ("vision", 7),
    ("rl", 7),
    ("config", 8),
    ("app", 9),
];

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

/// The top-level modules a source names as `crate::x` or `crate::{x, y}`
/// (comments dropped).
fn named_modules(text: &str) -> Vec<String> {
    let code: String = text.lines().map(|l| l.split("//").next().unwrap_or("")).collect::<Vec<_>>().join("\n");
    let mut found = Vec::new();
    let mut rest = code.as_str();
    while let Some(i) = rest.find("crate::") {
        rest = &rest[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let end = group.find('}').unwrap_or(group.len());
            for item in group[..end].split(',') {
                let name: String = item.trim().chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
                found.push(name);
            }
        } else {
            found.push(rest.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect());
        }
    }
    found.retain(|n| !n.is_empty());
    found
}

#[test]
fn no_module_imports_a_layer_above_its_own() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let rank: BTreeMap<&str, u32> = LAYERS.iter().copied().collect();
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut violations = Vec::new();
    let mut checked = 0;
    for file in &files {
        let rel = file.strip_prefix(&src).unwrap();
        let top = rel.components().next().unwrap().as_os_str().to_string_lossy().trim_end_matches(".rs").to_string();
        if ["lib", "main", "cli"].contains(&top.as_str()) {
            continue;
        }
        let own = *rank.get(top.as_str()).unwrap_or_else(|| panic!("src/{} is in no layer: add it to LAYERS", rel.display()));
        for name in named_modules(&std::fs::read_to_string(file).unwrap()) {
            if name == top {
                continue;
            }
            checked += 1;
            match rank.get(name.as_str()) {
                Some(&r) if r < own => {}
                Some(&r) => violations.push(format!("src/{} ({top}, layer {own}) uses crate::{name} (layer {r})", rel.display())),
                None => violations.push(format!("src/{} uses crate::{name}, which is in no layer", rel.display())),
            }
        }
    }
    assert!(checked > 100, "only {checked} imports found: the scan is broken");
    assert!(violations.is_empty(), "imports against the layers:\n{}", violations.join("\n"));
}

#[test]
fn the_binary_uses_the_library_only() {
    let cli = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/cli");
    let mut files = Vec::new();
    rust_files(&cli, &mut files);
    for file in files {
        let text = std::fs::read_to_string(&file).unwrap();
        let bad: Vec<String> = named_modules(&text).into_iter().filter(|n| n != "cli").collect();
        assert!(bad.is_empty(), "{} reaches into crate::{bad:?}; the CLI goes through beltgrasp::", file.display());
    }
}

#[test]
fn the_scan_reads_plain_and_grouped_paths() {
    let text = "use crate::scene::Cell;\nuse crate::{physics, robot::Panda};\n// crate::app in a comment\nlet x = crate::util::write_file;";
    assert_eq!(named_modules(text), ["scene", "physics", "robot", "util"]);
}

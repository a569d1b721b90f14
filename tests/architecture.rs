//! The shape of the code, checked: no module imports one that imports it back
//! (through any chain), and no source file grows past what one reader holds.
//! A module's `pub use` of its children is how Rust shows them, not a dependency.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The longest a source file of `src/` may be, in lines.
const MAX_FILE_LINES: usize = 650;

/// Every `.rs` file under `dir`, by its module path (`store::lifecycle`).
fn modules(dir: &Path, prefix: &[String], out: &mut BTreeMap<String, String>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        if path.is_dir() {
            let mut inner = prefix.to_vec();
            inner.push(name);
            modules(&path, &inner, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let mut module = prefix.to_vec();
            if !["mod", "lib", "main"].contains(&name.as_str()) {
                module.push(name);
            }
            let text = std::fs::read_to_string(&path).unwrap();
            out.insert(module.join("::"), text);
        }
    }
}

/// The source without its test module (tests may reach anywhere).
fn without_tests(text: &str) -> &str {
    text.find("#[cfg(test)]\nmod tests").map_or(text, |at| &text[..at])
}

/// Paths named after `anchor` in `line` (`super::a::b`, `super::{a, b::c}`), as
/// segments.
fn paths_after(line: &str, anchor: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let mut rest = line;
    while let Some(at) = rest.find(anchor) {
        let before = rest[..at].chars().last();
        rest = &rest[at + anchor.len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':') {
            continue;
        }
        let word =
            |s: &str| s.chars().take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':').collect::<String>();
        if let Some(group) = rest.strip_prefix('{') {
            let inner = &group[..group.find('}').unwrap_or(group.len())];
            out.extend(inner.split(',').map(|item| word(item.trim())).filter(|w| !w.is_empty()).map(split));
        } else {
            out.push(split(word(rest)));
        }
    }
    out
}

fn split(path: String) -> Vec<String> {
    path.split("::").filter(|s| !s.is_empty()).map(str::to_string).collect()
}

/// The modules each module depends on.
fn graph(modules: &BTreeMap<String, String>) -> BTreeMap<String, BTreeSet<String>> {
    let resolve = |segments: &[String]| -> Option<String> {
        (1..=segments.len()).rev().map(|k| segments[..k].join("::")).find(|m| modules.contains_key(m))
    };
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (module, text) in modules {
        let own: Vec<String> = split(module.clone());
        let children: Vec<&str> = text
            .lines()
            .filter_map(|l| l.trim().trim_start_matches("pub ").strip_prefix("mod "))
            .filter_map(|l| l.strip_suffix(';'))
            .collect();
        let parent = &own[..own.len().saturating_sub(1)];
        let mut deps = BTreeSet::new();
        for line in without_tests(text).lines().map(str::trim) {
            if line.starts_with("pub use") || line.starts_with("//") || line.starts_with("mod ") {
                continue;
            }
            for p in paths_after(line, "crate::") {
                deps.extend(resolve(&p));
            }
            for p in paths_after(line, "super::") {
                let mut full = parent.to_vec();
                full.extend(p);
                deps.extend(resolve(&full));
            }
            for child in &children {
                if !paths_after(line, &format!("{child}::")).is_empty() || line.contains(&format!("use {child}::")) {
                    let mut full = own.clone();
                    full.push(child.to_string());
                    deps.extend(resolve(&full));
                }
            }
        }
        deps.remove(module);
        deps.remove("");
        graph.insert(module.clone(), deps);
    }
    graph
}

/// A chain of imports that comes back to where it started, if there is one.
fn circle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit<'a>(
        at: &'a str,
        graph: &'a BTreeMap<String, BTreeSet<String>>,
        path: &mut Vec<&'a str>,
        done: &mut BTreeSet<&'a str>,
    ) -> Option<Vec<String>> {
        if let Some(k) = path.iter().position(|m| *m == at) {
            let mut chain: Vec<String> = path[k..].iter().map(|m| m.to_string()).collect();
            chain.push(at.to_string());
            return Some(chain);
        }
        if !done.insert(at) {
            return None;
        }
        path.push(at);
        for next in graph.get(at).into_iter().flatten() {
            if let Some(found) = visit(next, graph, path, done) {
                return Some(found);
            }
        }
        path.pop();
        None
    }
    let mut done = BTreeSet::new();
    graph.keys().find_map(|m| visit(m, graph, &mut Vec::new(), &mut done))
}

fn sources() -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    modules(&Path::new(env!("CARGO_MANIFEST_DIR")).join("src"), &[], &mut out);
    out.remove(""); // lib.rs and main.rs sit above every module
    out
}

#[test]
fn no_module_imports_one_that_imports_it_back() {
    let graph = graph(&sources());
    assert!(graph.get("store::sqlite").is_some_and(|d| d.contains("store::lifecycle")), "the graph is read");
    if let Some(chain) = circle(&graph) {
        panic!("an import circle: {}", chain.join(" -> "));
    }
}

/// The check itself finds a circle where there is one.
#[test]
fn a_circle_is_found() {
    let mut modules = BTreeMap::new();
    modules.insert("a".to_string(), "use crate::b::thing;\n".to_string());
    modules.insert("b".to_string(), "use crate::c::{x, y};\n".to_string());
    modules.insert("c".to_string(), "fn f() { crate::a::g() }\n".to_string());
    assert_eq!(circle(&graph(&modules)), Some(vec!["a".into(), "b".into(), "c".into(), "a".into()]));
    modules.insert("c".to_string(), "pub use crate::a::g;\n".to_string());
    assert_eq!(circle(&graph(&modules)), None);
}

#[test]
fn no_source_file_is_longer_than_a_reader_holds() {
    let mut long: Vec<String> = Vec::new();
    for entry in walk(&Path::new(env!("CARGO_MANIFEST_DIR")).join("src")) {
        let lines = std::fs::read_to_string(&entry).unwrap().lines().count();
        if lines > MAX_FILE_LINES {
            long.push(format!("{} ({lines} lines)", entry.display()));
        }
    }
    assert!(long.is_empty(), "over {MAX_FILE_LINES} lines: {long:?}");
}

fn walk(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            out.extend(walk(&path));
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
    out
}

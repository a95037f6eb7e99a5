//! No import cycles between the files of a crate: if file A uses an item of
//! file B, B uses nothing of A, directly or through other files. (A cycle
//! means neither file can be read, tested or moved without the other.)
//!
//! The check reads every `.rs` file under each crate's `src/`, maps it to
//! its module path (`src/rl/ppo/mod.rs` is `rl::ppo`), and collects the paths
//! it names: `use` trees (braces expanded) and inline `crate::`, `super::`
//! and `self::` paths. A path resolves to the deepest module file it
//! reaches; naming a module's item (`super::Batch`, `crate::rl::Method`)
//! is an edge to the file that holds the module. `mod child;` declarations
//! are not edges (a parent owns its children), but a parent's `use
//! child::Item` is. Strongly connected components of more than one file
//! are the cycles.
//!
//! (Over 400 lines: a self-contained checker and the test of the checker
//! itself, which belong together.)

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The workspace's crates with a `src/` of their own (the firmware crate is
/// outside the workspace but has the same layout).
const CRATES: &[&str] = &[
    "cb-core",
    "cb-blob",
    "treasure-hunt",
    "cb-onboard",
    "cb-train",
    "firmware-sim",
    "firmware",
];

fn rs_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            rs_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// `src/a/b.rs` -> `["a", "b"]`; `src/a/mod.rs` -> `["a"]`; the crate
/// roots (`lib.rs`, `main.rs`) -> `[]`. A binary under `src/bin/NAME/` is a
/// crate of its own: its root is `["bin", NAME]`, which never resolves from
/// the library's `crate::` paths.
fn module_path(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).unwrap_or(file);
    let mut parts: Vec<String> = rel
        .iter()
        .map(|s| s.to_string_lossy().into_owned())
        .collect();
    let file_name = parts.pop().unwrap_or_default();
    let stem = file_name.trim_end_matches(".rs");
    let crate_root = match parts.as_slice() {
        [] => stem == "lib" || stem == "main",
        [bin, _] => bin == "bin" && stem == "main",
        _ => false,
    };
    if !crate_root && stem != "mod" {
        parts.push(stem.to_string());
    }
    parts
}

/// Strip comments and string literals, so that paths in docs and messages
/// do not count.
fn code_only(src: &str) -> String {
    let b = src.as_bytes();
    let mut out = String::with_capacity(src.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
            i += 2;
            while i + 1 < b.len() && !(b[i] == b'*' && b[i + 1] == b'/') {
                i += 1;
            }
            i += 2;
        } else if b[i] == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                if b[i] == b'\\' {
                    i += 1;
                }
                i += 1;
            }
            i += 1;
            out.push_str("\"\"");
        } else if b[i] == b'\'' && b.get(i + 2) == Some(&b'\'') {
            // a char literal such as 'x' (lifetimes have no closing quote)
            i += 3;
        } else if b[i] == b'\'' && b.get(i + 1) == Some(&b'\\') {
            // an escaped char literal: '\n', '\'', '\u{..}'
            i += 2;
            while i < b.len() && b[i] != b'\'' {
                i += 1;
            }
            i += 1;
        } else {
            out.push(b[i] as char);
            i += 1;
        }
    }
    out
}

/// A `use` tree without its renames (`a::B as C` -> `a::B`) or white space.
fn strip_renames(tree: &str) -> String {
    let mut out = String::new();
    let mut words = tree.split_whitespace();
    while let Some(w) = words.next() {
        if w == "as" {
            // keep what follows the new name (`,` or `}`)
            if let Some(name) = words.next() {
                out.extend(
                    name.chars()
                        .skip_while(|c| c.is_alphanumeric() || *c == '_'),
                );
            }
        } else {
            out.push_str(w);
        }
    }
    out
}

/// The code before an inline `#[cfg(test)] mod tests { .. }` (whose
/// `super::` is the file itself, and whose uses are the tests' own).
fn without_tests(code: &str) -> String {
    let mut from = 0;
    while let Some(p) = code[from..].find("#[cfg(test)]") {
        let at = from + p;
        let after = code[at + "#[cfg(test)]".len()..].trim_start();
        if after.starts_with("mod ") {
            return code[..at].to_string();
        }
        from = at + 1;
    }
    code.to_string()
}

/// Expand a `use` tree (`crate::a::{b, c::{D, E}}`) into its paths.
fn expand_use(tree: &str) -> Vec<String> {
    let tree = strip_renames(tree);
    let Some(open) = tree.find('{') else {
        return vec![tree];
    };
    let prefix = &tree[..open];
    let inner = &tree[open + 1..tree.len().saturating_sub(1)];
    let mut parts = Vec::new();
    let (mut depth, mut start) = (0, 0);
    for (i, c) in inner.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => depth -= 1,
            ',' if depth == 0 => {
                parts.push(&inner[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    parts.push(&inner[start..]);
    parts
        .into_iter()
        .filter(|p| !p.is_empty())
        .flat_map(|p| {
            if p == "self" {
                vec![prefix.trim_end_matches("::").to_string()]
            } else {
                expand_use(&format!("{prefix}{p}"))
            }
        })
        .collect()
}

/// Every path the code names in `use` trees, and inline paths that start
/// at `crate`, `super`, `self` or one of `children` (modules declared in
/// this file, which the 2018 edition lets a path name without `self::`).
fn named_paths(code: &str, children: &[String]) -> Vec<String> {
    let mut paths = Vec::new();
    // use trees
    let mut rest = code;
    while let Some(pos) = find_word(rest, "use") {
        let after = &rest[pos + 3..];
        let end = after.find(';').unwrap_or(after.len());
        paths.extend(expand_use(&after[..end]));
        rest = &after[end..];
    }
    // inline paths
    let roots: Vec<String> = ["crate", "super", "self"]
        .iter()
        .map(|r| r.to_string())
        .chain(children.iter().cloned())
        .map(|r| r + "::")
        .collect();
    for root in &roots {
        let root = root.as_str();
        let mut from = 0;
        while let Some(pos) = code[from..].find(root) {
            let at = from + pos;
            let before = code[..at].chars().last();
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':') {
                from = at + root.len();
                continue;
            }
            let tail: String = code[at..]
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':')
                .collect();
            paths.push(tail.trim_end_matches(':').to_string());
            from = at + root.len();
        }
    }
    paths
}

/// The items a file re-exports (`pub use a::B;`): name -> the path it
/// stands for, so that naming `crate::B` is an edge to the file that
/// defines `B`, not to the file that only passes it on.
fn reexports(code: &str) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    let mut rest = code;
    while let Some(pos) = find_word(rest, "use") {
        let before = rest[..pos].trim_end();
        let after = &rest[pos + 3..];
        let end = after.find(';').unwrap_or(after.len());
        if before.ends_with("pub") || before.ends_with(')') {
            for p in expand_use(&after[..end]) {
                if let Some(name) = p.rsplit("::").next().filter(|n| *n != "*") {
                    out.insert(name.to_string(), p.clone());
                }
            }
        }
        rest = &after[end..];
    }
    out
}

fn find_word(s: &str, word: &str) -> Option<usize> {
    let mut from = 0;
    while let Some(p) = s[from..].find(word) {
        let at = from + p;
        let ok_before = s[..at]
            .chars()
            .last()
            .is_none_or(|c| !(c.is_alphanumeric() || c == '_'));
        let ok_after = s[at + word.len()..]
            .chars()
            .next()
            .is_some_and(|c| c.is_whitespace());
        if ok_before && ok_after {
            return Some(at);
        }
        from = at + word.len();
    }
    None
}

/// The module file a path from module `here` lands in, if it is one of
/// `modules` other than `here`'s own.
fn resolve(
    here: &[String],
    path: &str,
    modules: &BTreeSet<Vec<String>>,
    bin_root: &[String],
    reexported: &BTreeMap<Vec<String>, BTreeMap<String, String>>,
    depth: usize,
) -> Option<Vec<String>> {
    let mut segs: Vec<&str> = path.split("::").filter(|s| !s.is_empty()).collect();
    let first = segs.first().copied()?;
    let mut child = here.to_vec();
    child.push(first.to_string());
    let mut base: Vec<String> = match first {
        "crate" => {
            segs.remove(0);
            bin_root.to_vec()
        }
        "super" | "self" => here.to_vec(),
        // a path relative to this module, through a child it declares
        _ if modules.contains(&child) => here.to_vec(),
        _ => return None,
    };
    while let Some(&s) = segs.first() {
        match s {
            "super" => {
                base.pop();
                segs.remove(0);
            }
            "self" => {
                segs.remove(0);
            }
            _ => break,
        }
    }
    // deepest module reached
    let mut target = base.clone();
    let mut item = None;
    for s in segs {
        let mut next = target.clone();
        next.push(s.to_string());
        if modules.contains(&next) {
            target = next;
        } else {
            item = Some(s);
            break;
        }
    }
    // an item the module only re-exports lives where its path leads
    if let Some(path) = item.and_then(|i| reexported.get(&target)?.get(i))
        && depth < 8
        && let Some(t) = resolve(&target, path, modules, bin_root, reexported, depth + 1)
    {
        return (t != here).then_some(t);
    }
    (modules.contains(&target) && target != here).then_some(target)
}

/// Strongly connected components (Tarjan) with more than one node.
fn cycles(edges: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>) -> Vec<Vec<Vec<String>>> {
    struct State<'a> {
        edges: &'a BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
        index: BTreeMap<&'a Vec<String>, usize>,
        low: BTreeMap<&'a Vec<String>, usize>,
        stack: Vec<&'a Vec<String>>,
        on: BTreeSet<&'a Vec<String>>,
        out: Vec<Vec<Vec<String>>>,
    }
    fn visit<'a>(s: &mut State<'a>, v: &'a Vec<String>) {
        let i = s.index.len();
        s.index.insert(v, i);
        s.low.insert(v, i);
        s.stack.push(v);
        s.on.insert(v);
        let edges = s.edges;
        for w in edges.get(v).into_iter().flatten() {
            if !s.index.contains_key(w) {
                visit(s, w);
                let lw = s.low[w];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(lw);
            } else if s.on.contains(w) {
                let iw = s.index[w];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(iw);
            }
        }
        if s.low[v] == s.index[v] {
            let mut comp = Vec::new();
            while let Some(w) = s.stack.pop() {
                s.on.remove(w);
                comp.push(w.clone());
                if w == v {
                    break;
                }
            }
            if comp.len() > 1 {
                comp.sort();
                s.out.push(comp);
            }
        }
    }
    let mut s = State {
        edges,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on: BTreeSet::new(),
        out: Vec::new(),
    };
    for v in edges.keys() {
        if !s.index.contains_key(v) {
            visit(&mut s, v);
        }
    }
    s.out
}

/// The import graph of one crate's `src/`.
fn graph(src: &Path) -> BTreeMap<Vec<String>, BTreeSet<Vec<String>>> {
    let mut files = Vec::new();
    rs_files(src, &mut files);
    let code: BTreeMap<Vec<String>, String> = files
        .iter()
        .map(|f| {
            let text = std::fs::read_to_string(f).unwrap_or_default();
            (module_path(src, f), without_tests(&code_only(&text)))
        })
        .collect();
    let modules: BTreeSet<Vec<String>> = code.keys().cloned().collect();
    let reexported: BTreeMap<Vec<String>, BTreeMap<String, String>> = code
        .iter()
        .map(|(m, c)| (m.clone(), reexports(c)))
        .collect();
    let mut edges = BTreeMap::new();
    for (m, c) in &code {
        // a binary under src/bin/NAME/ resolves `crate::` from its own root
        let bin_root: Vec<String> = if m.first().is_some_and(|p| p == "bin") {
            m.iter().take(2).cloned().collect()
        } else {
            Vec::new()
        };
        let children: Vec<String> = modules
            .iter()
            .filter(|k| k.len() == m.len() + 1 && k.starts_with(m))
            .filter_map(|k| k.last().cloned())
            .collect();
        let targets: BTreeSet<Vec<String>> = named_paths(c, &children)
            .iter()
            .filter_map(|p| resolve(m, p, &modules, &bin_root, &reexported, 0))
            .collect();
        edges.insert(m.clone(), targets);
    }
    edges
}

#[test]
fn no_crate_has_an_import_cycle_between_its_files() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut found = Vec::new();
    let mut files = 0;
    for krate in CRATES {
        let src = root.join(krate).join("src");
        assert!(src.is_dir(), "{} is missing", src.display());
        let g = graph(&src);
        files += g.len();
        for c in cycles(&g) {
            let name = |m: &Vec<String>| {
                if m.is_empty() {
                    "(crate root)".to_string()
                } else {
                    m.join("::")
                }
            };
            let names: Vec<String> = c.iter().map(name).collect();
            let inside: Vec<String> = c
                .iter()
                .flat_map(|a| {
                    g[a].iter()
                        .filter(|b| c.contains(b))
                        .map(move |b| format!("{} -> {}", name(a), name(b)))
                })
                .collect();
            found.push(format!(
                "{krate}: {} (uses: {})",
                names.join(", "),
                inside.join("; ")
            ));
        }
    }
    assert!(files > 100, "only {files} files read");
    assert!(found.is_empty(), "import cycles:\n{}", found.join("\n"));
}

#[test]
fn the_checker_sees_a_cycle_through_a_parent_module() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path();
    std::fs::create_dir_all(src.join("a")).unwrap();
    std::fs::write(src.join("lib.rs"), "pub mod a;\npub mod b;\n").unwrap();
    // a/mod.rs re-exports its child, and the child uses the parent's item
    std::fs::write(
        src.join("a/mod.rs"),
        "mod c;\npub use c::C;\npub struct P;\n",
    )
    .unwrap();
    std::fs::write(src.join("a/c.rs"), "use super::P;\npub struct C(P);\n").unwrap();
    // b and a::c use each other through a braced use tree and an inline path
    std::fs::write(src.join("b.rs"), "use crate::{a::c::C};\n").unwrap();
    let g = graph(src);
    let c = cycles(&g);
    assert_eq!(c.len(), 1, "{c:?}");
    assert_eq!(
        c[0],
        vec![vec!["a".to_string()], vec!["a".into(), "c".into()]]
    );
    // a doc comment or a string naming a path is not an edge
    std::fs::write(
        src.join("a/c.rs"),
        "//! uses super::P\npub struct C; const S: &str = \"super::P\";\n",
    )
    .unwrap();
    assert!(cycles(&graph(src)).is_empty());
}

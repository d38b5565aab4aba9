//! The core's modules form layers (ARCHITECTURE.md, "Layers of the core"): a module uses
//! only modules below it, so there is no import circle. This test reads the sources and
//! checks every `crate::<module>` path outside comments and unit tests against that order.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::Path;

/// The core's top-level modules, lowest first: each may use only those before it.
const LAYERS: &[&str] = &[
    "geometry",
    "solver",
    "shaft",
    "messages",
    "config",
    "mesh",
    "structure",
    "sample",
    "flex",
    "model",
    "faults",
    "sensors",
    "outputs",
    "analysis",
    "simulation",
    "indicators",
    "convergence",
    "recording",
    "studies",
];

/// The code of a source file without comments, string and char literals and its unit tests.
fn code(text: &str) -> String {
    let text = match text.find("#[cfg(test)]") {
        Some(i) => &text[..i],
        None => text,
    };
    let mut out = String::new();
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '/' if chars.peek() == Some(&'/') => {
                for d in chars.by_ref() {
                    if d == '\n' {
                        out.push('\n');
                        break;
                    }
                }
            }
            '"' => {
                let mut escaped = false;
                for d in chars.by_ref() {
                    if d == '"' && !escaped {
                        break;
                    }
                    escaped = d == '\\' && !escaped;
                }
            }
            // a char literal ('"', '\\'), not a lifetime ('a)
            '\'' => {
                let mut ahead = chars.clone();
                match (ahead.next(), ahead.next()) {
                    (Some('\\'), _) => {
                        chars.next();
                        chars.next();
                        for d in chars.by_ref() {
                            if d == '\'' {
                                break;
                            }
                        }
                    }
                    (Some(_), Some('\'')) => {
                        chars.next();
                        chars.next();
                    }
                    _ => out.push(c),
                }
            }
            _ => out.push(c),
        }
    }
    out
}

/// The top-level modules a piece of code names as `crate::m` or inside `crate::{m, …}`.
fn used_modules(code: &str) -> BTreeSet<String> {
    let mut used = BTreeSet::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        rest = &rest[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let end = group.find('}').unwrap_or(group.len());
            for item in group[..end].split(',') {
                let name: String = item
                    .trim()
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if !name.is_empty() {
                    used.insert(name);
                }
            }
        } else {
            let name: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            used.insert(name);
        }
    }
    used
}

/// Every `.rs` file of a module (a file, or a directory without its `tests.rs` files).
fn module_files(path: &Path, out: &mut Vec<std::path::PathBuf>) {
    if path.is_dir() {
        for e in fs::read_dir(path).unwrap() {
            module_files(&e.unwrap().path(), out);
        }
    } else if path.is_file()
        && path.extension().is_some_and(|e| e == "rs")
        && path.file_name().is_some_and(|n| n != "tests.rs")
    {
        out.push(path.to_path_buf());
    }
}

fn dependencies() -> BTreeMap<String, BTreeSet<String>> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut deps = BTreeMap::new();
    for m in LAYERS {
        let mut files = Vec::new();
        module_files(&src.join(format!("{m}.rs")), &mut files);
        module_files(&src.join(m), &mut files);
        assert!(!files.is_empty(), "module {m} has no source");
        let mut used = BTreeSet::new();
        for f in files {
            used.extend(used_modules(&code(&fs::read_to_string(f).unwrap())));
        }
        used.remove(*m);
        // items re-exported at the crate root (`crate::GearboxConfig`) name no module
        used.retain(|u| u.chars().next().is_some_and(|c| c.is_lowercase()));
        deps.insert(m.to_string(), used);
    }
    deps
}

#[test]
fn every_module_of_the_crate_is_in_a_layer() {
    let lib = fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("src/lib.rs")).unwrap();
    let declared: BTreeSet<&str> = lib
        .lines()
        .filter_map(|l| l.strip_prefix("pub mod "))
        .map(|l| l.trim_end_matches(';'))
        .collect();
    let layered: BTreeSet<&str> = LAYERS.iter().copied().collect();
    assert_eq!(declared, layered);
}

#[test]
fn modules_use_only_the_layers_below_them() {
    let deps = dependencies();
    let rank = |m: &str| LAYERS.iter().position(|l| *l == m);
    let mut wrong = Vec::new();
    for (m, used) in &deps {
        for u in used {
            match rank(u) {
                Some(r) if r < rank(m).unwrap() => {}
                _ => wrong.push(format!("{m} -> {u}")),
            }
        }
    }
    assert!(wrong.is_empty(), "uses against the layers: {wrong:?}");
}

/// The checker itself: it sees plain paths and groups, and not comments, strings or tests.
#[test]
fn the_checker_finds_paths_and_groups_but_not_comments_strings_or_tests() {
    let text = "use crate::model::Model;\nuse crate::{sample::SampleView, mesh};\n\
                // crate::simulation in a comment\nlet s = \"crate::flex\";\n\
                let q = '\"'; let r = '\\\\'; fn f<'a>(x: &'a str) {}\n\
                use crate::outputs;\n#[cfg(test)]\nmod tests { use crate::studies; }\n";
    let used = used_modules(&code(text));
    let expect: BTreeSet<String> = ["model", "sample", "mesh", "outputs"]
        .map(String::from)
        .into();
    assert_eq!(used, expect);
}

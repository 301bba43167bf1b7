//! What a crate's modules name of each other, read from the parsed sources: every `use`
//! tree in all its forms (nested groups, `self`, renames, globs, `pub use`) and every path
//! in the code that starts at `crate`, `super` or `self`, resolved against the module it
//! is written in (inline modules included). Test code (`#[cfg(test)]` items and
//! `*_tests.rs` files) is left out: tests may reach anything.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use syn::visit::Visit;

/// A module path from the crate root, e.g. `["calib", "params"]`.
pub(super) type ModPath = Vec<String>;

/// For each module of the crate under `src`, the absolute paths its code names.
pub(super) fn uses_of_crate(src: &Path) -> BTreeMap<ModPath, BTreeSet<ModPath>> {
    let mut files = Vec::new();
    super::sources(src, &mut files);
    let mut out: BTreeMap<ModPath, BTreeSet<ModPath>> = BTreeMap::new();
    for file in files.iter().filter(|f| !is_test_file(f)) {
        let text = std::fs::read_to_string(file).unwrap();
        let parsed = syn::parse_file(&text)
            .unwrap_or_else(|e| panic!("{}: does not parse: {e}", file.display()));
        let module = module_of(src, file);
        out.entry(module.clone()).or_default();
        let mut collector = Collector {
            module,
            found: Vec::new(),
        };
        collector.visit_file(&parsed);
        for (module, path) in collector.found {
            out.entry(module).or_default().insert(path);
        }
    }
    out
}

fn is_test_file(f: &Path) -> bool {
    let name = f.file_stem().unwrap_or_default().to_string_lossy();
    name.ends_with("_tests") || name == "tests"
}

/// The module a file holds: `lib.rs` the root, `a/mod.rs` and `a.rs` the module `a`,
/// `a/b.rs` the module `a::b`.
fn module_of(src: &Path, file: &Path) -> ModPath {
    let rel: PathBuf = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: ModPath = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if matches!(
        parts.last().map(String::as_str),
        Some("mod" | "lib" | "main")
    ) {
        parts.pop();
    }
    parts
}

struct Collector {
    /// The module the visitor is in (the file's, plus any inline modules around it).
    module: ModPath,
    /// (module, absolute path named there).
    found: Vec<(ModPath, ModPath)>,
}

impl Collector {
    /// `segments` as an absolute path, if it starts at `crate`, `super` or `self`.
    fn resolve(&self, segments: &[String]) -> Option<ModPath> {
        let (first, rest) = segments.split_first()?;
        match first.as_str() {
            "crate" => Some(rest.to_vec()),
            "self" => Some([self.module.clone(), rest.to_vec()].concat()),
            "super" => {
                let mut base = self.module.clone();
                base.pop()?;
                let mut rest = rest;
                while rest.first().map(String::as_str) == Some("super") {
                    base.pop()?;
                    rest = &rest[1..];
                }
                Some([base, rest.to_vec()].concat())
            }
            _ => None,
        }
    }

    fn record(&mut self, segments: &[String]) {
        if let Some(path) = self.resolve(segments) {
            self.found.push((self.module.clone(), path));
        }
    }
}

/// Whether `attrs` hold `#[cfg(test)]` (or a `cfg` naming `test` at all).
fn is_test(attrs: &[syn::Attribute]) -> bool {
    attrs.iter().any(|a| {
        a.path().is_ident("cfg")
            && a.meta.require_list().is_ok_and(|l| {
                l.tokens
                    .to_string()
                    .split(|c: char| !c.is_alphanumeric())
                    .any(|w| w == "test")
            })
    })
}

/// Every path of a `use` tree, with `prefix` before it; `a::{self, b}` gives `a` and `a::b`.
fn flatten(tree: &syn::UseTree, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match tree {
        syn::UseTree::Path(p) => {
            prefix.push(p.ident.to_string());
            flatten(&p.tree, prefix, out);
            prefix.pop();
        }
        syn::UseTree::Name(n) if n.ident == "self" => out.push(prefix.clone()),
        syn::UseTree::Name(n) => out.push([prefix.clone(), vec![n.ident.to_string()]].concat()),
        syn::UseTree::Rename(r) => {
            out.push([prefix.clone(), vec![r.ident.to_string()]].concat());
        }
        syn::UseTree::Glob(_) => out.push(prefix.clone()),
        syn::UseTree::Group(g) => g.items.iter().for_each(|t| flatten(t, prefix, out)),
    }
}

impl<'ast> Visit<'ast> for Collector {
    fn visit_item(&mut self, item: &'ast syn::Item) {
        let attrs = match item {
            syn::Item::Fn(i) => &i.attrs,
            syn::Item::Impl(i) => &i.attrs,
            syn::Item::Mod(i) => &i.attrs,
            syn::Item::Use(i) => &i.attrs,
            syn::Item::Const(i) => &i.attrs,
            syn::Item::Static(i) => &i.attrs,
            syn::Item::Struct(i) => &i.attrs,
            syn::Item::Enum(i) => &i.attrs,
            syn::Item::Trait(i) => &i.attrs,
            syn::Item::Type(i) => &i.attrs,
            syn::Item::Macro(i) => &i.attrs,
            _ => return syn::visit::visit_item(self, item),
        };
        if !is_test(attrs) {
            syn::visit::visit_item(self, item);
        }
    }

    fn visit_item_mod(&mut self, m: &'ast syn::ItemMod) {
        if m.content.is_some() {
            self.module.push(m.ident.to_string());
            syn::visit::visit_item_mod(self, m);
            self.module.pop();
        }
    }

    fn visit_item_use(&mut self, u: &'ast syn::ItemUse) {
        let mut paths = Vec::new();
        flatten(&u.tree, &mut Vec::new(), &mut paths);
        for p in paths {
            self.record(&p);
        }
    }

    fn visit_path(&mut self, p: &'ast syn::Path) {
        if p.leading_colon.is_none() {
            let segments: Vec<String> = p.segments.iter().map(|s| s.ident.to_string()).collect();
            self.record(&segments);
        }
        syn::visit::visit_path(self, p);
    }
}

/// The graph of `units` (module paths: each module belongs to the longest unit that is a
/// prefix of it): for each unit, the other units its modules name.
pub(super) fn unit_graph(
    uses: &BTreeMap<ModPath, BTreeSet<ModPath>>,
    units: &BTreeSet<ModPath>,
) -> BTreeMap<String, BTreeSet<String>> {
    let unit_of = |m: &ModPath| -> Option<&ModPath> {
        units
            .iter()
            .filter(|u| m.starts_with(u))
            .max_by_key(|u| u.len())
    };
    let mut graph: BTreeMap<String, BTreeSet<String>> = units
        .iter()
        .map(|u| (u.join("::"), BTreeSet::new()))
        .collect();
    for (module, paths) in uses {
        let Some(from) = unit_of(module) else {
            continue;
        };
        for to in paths.iter().filter_map(&unit_of).filter(|u| *u != from) {
            graph
                .entry(from.join("::"))
                .or_default()
                .insert(to.join("::"));
        }
    }
    graph
}

/// The units of a crate: its top-level modules, with each module named in `split`
/// replaced by itself and its children (`calib` and `calib::params`, ...).
pub(super) fn units(
    uses: &BTreeMap<ModPath, BTreeSet<ModPath>>,
    split: &[&str],
) -> BTreeSet<ModPath> {
    let mut out = BTreeSet::new();
    for module in uses.keys().filter(|m| !m.is_empty()) {
        out.insert(vec![module[0].clone()]);
        if split.contains(&module[0].as_str()) && module.len() > 1 {
            out.insert(module[..2].to_vec());
        }
    }
    out
}

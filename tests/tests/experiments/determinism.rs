//! A simulator run is a pure function of (scenario, seed) (DESIGN.md):
//! every shipped scenario, run twice, gives identical step outputs and
//! ground truth; another seed gives another run.

use crate::support::{prepare_file, prepare_text, run_prepared, scenario_path};

fn shipped() -> Vec<String> {
    let root = scenario_path("");
    let mut names = Vec::new();
    for dir in [root.clone(), root.join("characterisation")] {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                names.push(path.strip_prefix(&root).unwrap().display().to_string());
            }
        }
    }
    names.sort();
    names
}

#[test]
fn every_shipped_scenario_prepares() {
    let names = shipped();
    assert!(names.len() >= 14, "{names:?}");
    for name in &names {
        prepare_file(name).unwrap_or_else(|e| panic!("{e}"));
    }
}

#[test]
fn the_same_scenario_and_seed_give_identical_outputs() {
    for name in ["section-8.10.1-corrected.toml", "section-8.10.3-complex.toml"] {
        let prepared = prepare_file(name).unwrap();
        let (a, b) = (run_prepared(&prepared), run_prepared(&prepared));
        let outputs =
            |r: &crate::support::Run| r.frames.iter().map(|f| f.output.clone()).collect::<Vec<_>>();
        let truths = |r: &crate::support::Run| r.frames.iter().map(|f| f.truth).collect::<Vec<_>>();
        assert!(!a.frames.is_empty());
        assert_eq!(outputs(&a), outputs(&b), "{name}: step outputs differ");
        assert_eq!(truths(&a), truths(&b), "{name}: truth differs");
    }
}

#[test]
fn another_seed_gives_another_run() {
    let name = "section-8.10.1-corrected.toml";
    let path = scenario_path(name);
    let text = std::fs::read_to_string(&path).unwrap();
    let other = text.replacen("seed = 8103", "seed = 8104", 1);
    assert_ne!(text, other);
    let a = run_prepared(&prepare_file(name).unwrap());
    let b = run_prepared(&prepare_text(&other, name, path.parent().unwrap()).unwrap());
    let outputs =
        |r: &crate::support::Run| r.frames.iter().map(|f| f.output.clone()).collect::<Vec<_>>();
    assert_ne!(outputs(&a), outputs(&b));
}

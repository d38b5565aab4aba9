//! The paper-reproduction scenarios of Zhang, Zhao, Zhai & Han (2025), Section 4-5, as
//! override files of the embedded default (`config/paper/*.yaml`, compiled in so that tests,
//! the CLI and the report use the very same text).
//!
//! | scenario | paper | load | unbalance (Table 5) | varied |
//! | --- | --- | --- | --- | --- |
//! | `unbalance_case1`, `unbalance_case2` | Figs. 5, 6 | 1 % | case 1 / 2 | — |
//! | `load_1pct`, `load_10pct`, `load_200pct` | Figs. 6, 7 | 1/10/200 % | case 2 | load |
//! | `backlash_200um` … `backlash_40um` | Fig. 8 | 1 % | case 1 | backlash 200/49/46/40 µm |
//! | `te_2um`, `te_20um`, `te_50um` | Fig. 9 | 10 % | case 2 | TE amplitude 2/20/50 µm |
//!
//! Case 1: 750 g·mm on each of the five planets and 5011 g·mm on the ring (10 × G6.3
//! permissible); case 2: planet 1 only. The sun carries no unbalance in either case.

use serde::Deserialize;

use super::{RunSettings, StudyError, load_config_text};
use crate::ValidConfig;

/// The scenario files: (file name, text).
pub const FILES: &[(&str, &str)] = &[
    (
        "unbalance_case1.yaml",
        include_str!("../../../../config/paper/unbalance_case1.yaml"),
    ),
    (
        "unbalance_case2.yaml",
        include_str!("../../../../config/paper/unbalance_case2.yaml"),
    ),
    (
        "load_1pct.yaml",
        include_str!("../../../../config/paper/load_1pct.yaml"),
    ),
    (
        "load_10pct.yaml",
        include_str!("../../../../config/paper/load_10pct.yaml"),
    ),
    (
        "load_200pct.yaml",
        include_str!("../../../../config/paper/load_200pct.yaml"),
    ),
    (
        "backlash_200um.yaml",
        include_str!("../../../../config/paper/backlash_200um.yaml"),
    ),
    (
        "backlash_49um.yaml",
        include_str!("../../../../config/paper/backlash_49um.yaml"),
    ),
    (
        "backlash_46um.yaml",
        include_str!("../../../../config/paper/backlash_46um.yaml"),
    ),
    (
        "backlash_40um.yaml",
        include_str!("../../../../config/paper/backlash_40um.yaml"),
    ),
    (
        "te_2um.yaml",
        include_str!("../../../../config/paper/te_2um.yaml"),
    ),
    (
        "te_20um.yaml",
        include_str!("../../../../config/paper/te_20um.yaml"),
    ),
    (
        "te_50um.yaml",
        include_str!("../../../../config/paper/te_50um.yaml"),
    ),
];

/// A scenario's metadata (the `scenario:` block of its file).
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioInfo {
    /// Name (= file stem).
    pub name: String,
    /// `unbalance`, `load`, `backlash` or `transmission_error`.
    pub group: String,
    /// Figure(s) of the paper.
    pub paper: String,
    /// The paper's claim, in our words.
    pub claim: String,
    /// Table 5 unbalance case (1 or 2).
    pub unbalance_case: u32,
    /// Suggested statistics duration [s].
    pub duration_s: f64,
    /// Suggested settle time [s].
    pub settle_s: f64,
}

#[derive(Deserialize)]
struct FileHead {
    scenario: ScenarioInfo,
}

/// A loaded scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Metadata.
    pub info: ScenarioInfo,
    /// File name under `config/paper/`.
    pub file: &'static str,
    /// File text.
    pub text: &'static str,
}

impl Scenario {
    /// The effective config (embedded default + overrides).
    pub fn config(&self) -> Result<ValidConfig, StudyError> {
        load_config_text(self.text)
    }

    /// The run settings the scenario suggests (energy stride 3).
    pub fn settings(&self) -> RunSettings {
        RunSettings {
            duration_s: self.info.duration_s,
            settle_s: self.info.settle_s,
            energy_stride: 3,
        }
    }
}

/// Metadata of a scenario file's text (the `scenario:` block), if it has one.
pub fn scenario_info(text: &str) -> Option<ScenarioInfo> {
    #[derive(Deserialize)]
    struct Loose {
        scenario: Option<serde_json::Value>,
    }
    let l: Loose = serde_saphyr::from_str(text).ok()?;
    l.scenario?;
    serde_saphyr::from_str::<FileHead>(text)
        .ok()
        .map(|h| h.scenario)
}

/// All scenarios in [`FILES`] order. Panics only if a compiled-in file lacks its metadata
/// (a unit test guards that).
pub fn scenarios() -> Vec<Scenario> {
    FILES
        .iter()
        .map(|(file, text)| Scenario {
            info: scenario_info(text).unwrap_or_else(|| panic!("{file}: scenario block")),
            file,
            text,
        })
        .collect()
}

/// The scenario named `name`.
pub fn scenario(name: &str) -> Option<Scenario> {
    scenarios().into_iter().find(|s| s.info.name == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_scenario_loads_and_states_what_it_reproduces() {
        let all = scenarios();
        assert_eq!(all.len(), 12);
        for s in &all {
            assert_eq!(format!("{}.yaml", s.info.name), s.file);
            let c = s.config().unwrap_or_else(|e| panic!("{}: {e}", s.file));
            let case = s.info.unbalance_case;
            let me: Vec<f64> = c
                .unbalance
                .planets
                .iter()
                .map(|p| p.mass_eccentricity_kg_m.unwrap())
                .collect();
            assert_eq!(me[0], 7.5e-4);
            assert!(
                me[1..]
                    .iter()
                    .all(|&x| x == if case == 1 { 7.5e-4 } else { 0.0 })
            );
            assert_eq!(c.unbalance.sun.multiple_of_permissible, 0.0);
            assert!(!s.info.claim.is_empty() && s.info.paper.starts_with("Fig"));
            assert!(s.info.duration_s > 0.0);
        }
        let b = scenario("backlash_46um").unwrap().config().unwrap();
        assert_eq!(b.meshes.ring_planet.backlash_m, 46e-6);
        assert_eq!(b.operating.load_torque_n_m, 98.4);
        let t = scenario("te_50um").unwrap().config().unwrap();
        assert_eq!(t.meshes.sun_planet.transmission_error[0].amplitude, 50e-6);
        assert_eq!(t.operating.load_torque_n_m, 984.0);
        assert_eq!(
            scenario("load_200pct")
                .unwrap()
                .config()
                .unwrap()
                .operating
                .load_torque_n_m,
            19680.0
        );
    }
}

//! The problem file as written (TOML, serde), before validation. Every value keeps its
//! byte span so that validation errors can name the line and column.

use serde::Deserialize;
use std::collections::BTreeMap;
use toml::Spanned;

pub type SpannedMatrix = Spanned<Vec<Spanned<Vec<Spanned<f64>>>>>;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawProblem {
    pub problem: Spanned<RawMeta>,
    pub states: Spanned<Vec<Spanned<RawSignal>>>,
    pub inputs: Spanned<Vec<Spanned<RawSignal>>>,
    pub outputs: Spanned<Vec<Spanned<RawSignal>>>,
    pub plant: Spanned<RawPlant>,
    #[serde(default)]
    pub parameters: Vec<Spanned<RawParameter>>,
    #[serde(default)]
    pub definitions: BTreeMap<Spanned<String>, Spanned<String>>,
    #[serde(default)]
    pub dependence: Vec<Spanned<RawRule>>,
    pub rigid: Option<Spanned<RawRigid>>,
    pub analysis: Option<Spanned<RawAnalysis>>,
    pub controller: Option<Spanned<RawController>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMeta {
    pub name: Spanned<String>,
    #[serde(default)]
    pub description: String,
    pub seed: Option<Spanned<i64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSignal {
    pub name: Spanned<String>,
    #[serde(default)]
    pub unit: String,
    pub scale: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
pub struct RawPlant {
    pub A: SpannedMatrix,
    pub B: SpannedMatrix,
    pub C: SpannedMatrix,
    pub D: SpannedMatrix,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawParameter {
    pub name: Spanned<String>,
    #[serde(default)]
    pub description: String,
    pub multiplier: Spanned<String>,
    pub range: Spanned<f64>,
    pub group: Option<Spanned<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRule {
    pub matrix: Spanned<String>,
    pub rows: Spanned<Vec<Spanned<String>>>,
    pub cols: Spanned<Vec<Spanned<String>>>,
    pub expr: Spanned<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRigid {
    pub residualize: Spanned<Vec<Spanned<String>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawAnalysis {
    pub omega_min_rad_s: Option<Spanned<f64>>,
    pub omega_max_rad_s: Option<Spanned<f64>>,
    pub omega_points: Option<Spanned<i64>>,
    pub mu_points: Option<Spanned<i64>>,
    pub samples: Option<Spanned<i64>>,
    pub control_power_uncertainty: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
pub struct RawController {
    pub K1: Option<SpannedMatrix>,
    pub K2: Option<SpannedMatrix>,
    pub description: Spanned<String>,
}

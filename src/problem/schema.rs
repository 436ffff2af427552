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
    pub design: Option<RawDesign>,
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
    pub description: Option<Spanned<String>>,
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
    pub lft: Option<Spanned<String>>,
    pub certify: Option<Spanned<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
pub struct RawController {
    pub K1: Option<SpannedMatrix>,
    pub K2: Option<SpannedMatrix>,
    pub description: Spanned<String>,
}

// ---------------------------------------------------------------------------------------
// The `[design]` section (validated into `design::DesignSpec` by `validate_design`).
//
// Every field is optional at this level so that validation, not serde, says what is
// missing, at the element or structure it is missing from. `[design]` itself and the
// `performance` table are not `Spanned`: a table the file only creates implicitly (by
// writing `[[design.structures]]` without a `[design]` header) carries no span.

/// A matrix of 0/1 entries (a sparsity pattern).
pub type SpannedPattern = Spanned<Vec<Spanned<Vec<Spanned<i64>>>>>;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawDesign {
    pub default_structure: Option<Spanned<String>>,
    pub stabilization_margin_rad_s: Option<Spanned<f64>>,
    pub random_starts: Option<Spanned<i64>>,
    pub tune_to_requirements: Option<Spanned<bool>>,
    pub measured: Option<Spanned<Vec<Spanned<String>>>>,
    pub structures: Option<Spanned<Vec<Spanned<RawStructure>>>>,
    pub performance: Option<RawPerformance>,
    pub requirements: Option<Spanned<Vec<Spanned<RawRequirement>>>>,
}

/// One `[[design.requirements]]` table as written: the union of every kind's fields;
/// validation (`validate_requirements`) rejects the fields that do not belong to its `kind`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRequirement {
    pub name: Option<Spanned<String>>,
    pub kind: Option<Spanned<String>>,
    pub over: Option<Spanned<String>>,
    pub hard: Option<Spanned<bool>>,
    pub output: Option<Spanned<String>>,
    pub reference: Option<Spanned<String>>,
    pub rise_time_s: Option<Spanned<f64>>,
    pub settling_time_s: Option<Spanned<f64>>,
    pub overshoot_percent: Option<Spanned<f64>>,
    pub undershoot_percent: Option<Spanned<f64>>,
    pub peak: Option<Spanned<f64>>,
    pub back_within: Option<Spanned<Vec<Spanned<f64>>>>,
    pub at: Option<Spanned<String>>,
    pub loops: Option<Spanned<String>>,
    pub gain_margin_db: Option<Spanned<f64>>,
    pub band_rad_s: Option<Spanned<Vec<Spanned<f64>>>>,
    pub min_damping: Option<Spanned<f64>>,
    pub min_decay_rad_s: Option<Spanned<f64>>,
    pub margin: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawStructure {
    pub name: Option<Spanned<String>>,
    pub description: Option<Spanned<String>>,
    pub start_damping_rad_s: Option<Spanned<Vec<Spanned<f64>>>>,
    pub elements: Option<Spanned<Vec<Spanned<RawElement>>>>,
}

/// One element as written: the union of every kind's fields; validation rejects the
/// fields that do not belong to the element's `kind`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
pub struct RawElement {
    pub name: Option<Spanned<String>>,
    #[serde(rename = "loop")]
    pub loop_kind: Option<Spanned<String>>,
    pub inputs: Option<Spanned<Vec<Spanned<String>>>>,
    pub output: Option<Spanned<String>>,
    pub outputs: Option<Spanned<Vec<Spanned<String>>>>,
    pub kind: Option<Spanned<String>>,
    pub gain: Option<Spanned<RawVectorParam>>,
    pub kp: Option<Spanned<RawVectorParam>>,
    pub ki: Option<Spanned<RawVectorParam>>,
    pub zero_rad_s: Option<Spanned<RawScalarParam>>,
    pub pole_rad_s: Option<Spanned<RawScalarParam>>,
    pub omega_n_rad_s: Option<Spanned<RawScalarParam>>,
    pub zeta_zero: Option<Spanned<RawScalarParam>>,
    pub zeta_pole: Option<Spanned<RawScalarParam>>,
    pub order: Option<Spanned<i64>>,
    pub A: Option<Spanned<RawMatrixParam>>,
    pub B: Option<Spanned<RawMatrixParam>>,
    pub C: Option<Spanned<RawMatrixParam>>,
    pub D: Option<Spanned<RawMatrixParam>>,
}

/// A vector parameter (one entry per input signal): a bare array of initial values, or a
/// table `{ initial = [..], lower = x | [..], upper = x | [..], fixed = b | [..] }`.
#[derive(Debug)]
pub enum RawVectorParam {
    Bare(Vec<Spanned<f64>>),
    Table(RawVectorTable),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawVectorTable {
    pub initial: Option<Spanned<Vec<Spanned<f64>>>>,
    pub lower: Option<Spanned<RawBound>>,
    pub upper: Option<Spanned<RawBound>>,
    pub fixed: Option<Spanned<RawFixed>>,
}

/// A bound of a vector parameter: one number for every entry, or one per entry.
#[derive(Debug)]
pub enum RawBound {
    Scalar(f64),
    Array(Vec<Spanned<f64>>),
}

/// `fixed` of a vector parameter: one flag for every entry, or one per entry.
#[derive(Debug)]
pub enum RawFixed {
    Scalar(bool),
    Array(Vec<Spanned<bool>>),
}

/// A scalar parameter: a bare number (its initial value) or a table
/// `{ initial = x, lower = x, upper = x, fixed = b }`.
#[derive(Debug)]
pub enum RawScalarParam {
    Bare(f64),
    Table(RawScalarTable),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawScalarTable {
    pub initial: Option<Spanned<f64>>,
    pub lower: Option<Spanned<f64>>,
    pub upper: Option<Spanned<f64>>,
    pub fixed: Option<Spanned<bool>>,
}

/// A matrix of a state-space element.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMatrixParam {
    pub initial: Option<SpannedMatrix>,
    pub pattern: Option<SpannedPattern>,
    pub fixed: Option<Spanned<bool>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPerformance {
    pub tracking_error: Option<Vec<Spanned<RawWeight>>>,
    pub control: Option<Vec<Spanned<RawWeight>>>,
}

/// A performance weight; `output` for a tracking-error weight, `input` for a control one.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawWeight {
    pub output: Option<Spanned<String>>,
    pub input: Option<Spanned<String>>,
    pub m: Option<Spanned<f64>>,
    pub a: Option<Spanned<f64>>,
    pub omega_b_rad_s: Option<Spanned<f64>>,
}

/// The hand-written `Deserialize` impls of the either-or values above. They ask the TOML
/// deserializer for "any" value and accept the shapes listed in `expecting`; the table
/// forms go through the derived (deny_unknown_fields) structs, so an unknown key inside
/// `{ .. }` is reported at that key.
mod either {
    use super::*;
    use serde::de::value::MapAccessDeserializer;
    use serde::de::{Deserializer, Error, MapAccess, SeqAccess, Visitor};
    use std::fmt;

    impl<'de> Deserialize<'de> for RawVectorParam {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            struct V;
            impl<'de> Visitor<'de> for V {
                type Value = RawVectorParam;
                fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                    f.write_str(
                        "an array of numbers (the initial values, one per input) or a table \
                         { initial = [..], lower = .., upper = .., fixed = .. }",
                    )
                }
                fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
                    let mut v = Vec::new();
                    while let Some(x) = seq.next_element::<Spanned<f64>>()? {
                        v.push(x);
                    }
                    Ok(RawVectorParam::Bare(v))
                }
                fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Self::Value, A::Error> {
                    RawVectorTable::deserialize(MapAccessDeserializer::new(map))
                        .map(RawVectorParam::Table)
                }
            }
            d.deserialize_any(V)
        }
    }

    impl<'de> Deserialize<'de> for RawScalarParam {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            struct V;
            impl<'de> Visitor<'de> for V {
                type Value = RawScalarParam;
                fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                    f.write_str(
                        "a number (the initial value) or a table \
                         { initial = x, lower = x, upper = x, fixed = true|false }",
                    )
                }
                fn visit_f64<E: Error>(self, v: f64) -> Result<Self::Value, E> {
                    Ok(RawScalarParam::Bare(v))
                }
                fn visit_i64<E: Error>(self, v: i64) -> Result<Self::Value, E> {
                    Ok(RawScalarParam::Bare(v as f64))
                }
                fn visit_u64<E: Error>(self, v: u64) -> Result<Self::Value, E> {
                    Ok(RawScalarParam::Bare(v as f64))
                }
                fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Self::Value, A::Error> {
                    RawScalarTable::deserialize(MapAccessDeserializer::new(map))
                        .map(RawScalarParam::Table)
                }
            }
            d.deserialize_any(V)
        }
    }

    impl<'de> Deserialize<'de> for RawBound {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            struct V;
            impl<'de> Visitor<'de> for V {
                type Value = RawBound;
                fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                    f.write_str("a number (for every entry) or an array of numbers (one per input)")
                }
                fn visit_f64<E: Error>(self, v: f64) -> Result<Self::Value, E> {
                    Ok(RawBound::Scalar(v))
                }
                fn visit_i64<E: Error>(self, v: i64) -> Result<Self::Value, E> {
                    Ok(RawBound::Scalar(v as f64))
                }
                fn visit_u64<E: Error>(self, v: u64) -> Result<Self::Value, E> {
                    Ok(RawBound::Scalar(v as f64))
                }
                fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
                    let mut v = Vec::new();
                    while let Some(x) = seq.next_element::<Spanned<f64>>()? {
                        v.push(x);
                    }
                    Ok(RawBound::Array(v))
                }
            }
            d.deserialize_any(V)
        }
    }

    impl<'de> Deserialize<'de> for RawFixed {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            struct V;
            impl<'de> Visitor<'de> for V {
                type Value = RawFixed;
                fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                    f.write_str(
                        "true or false (for every entry) or an array of them (one per input)",
                    )
                }
                fn visit_bool<E: Error>(self, v: bool) -> Result<Self::Value, E> {
                    Ok(RawFixed::Scalar(v))
                }
                fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
                    let mut v = Vec::new();
                    while let Some(x) = seq.next_element::<Spanned<bool>>()? {
                        v.push(x);
                    }
                    Ok(RawFixed::Array(v))
                }
            }
            d.deserialize_any(V)
        }
    }
}

//! The additive.csv table of the output contract (architecture.md): one row per grid
//! frequency, columns omega_rad_s, sigma_G_db, total_db, <parameter>_db…, rigid_db,
//! param_plus_rigid_db, control_power_db, all σ̄ in dB of the signals the bounds were
//! computed in. Per-group columns (<group>_db) follow the per-parameter ones when present.

use super::{db, AdditiveBounds, RigidBounds, UncertaintyError};
use std::fmt::Write as _;

#[derive(Debug, Clone)]
pub struct AdditiveTable {
    pub header: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl AdditiveTable {
    /// CSV text with a header line; values with 6 significant digits.
    pub fn to_csv(&self) -> String {
        let mut out = self.header.join(",");
        out.push('\n');
        for r in &self.rows {
            let line: Vec<String> = r.iter().map(|v| format!("{v:.6e}")).collect();
            let _ = writeln!(out, "{}", line.join(","));
        }
        out
    }
}

/// Builds the table from bounds computed on the same grid and scaling.
pub fn additive_table(
    additive: &AdditiveBounds,
    rigid: &RigidBounds,
) -> Result<AdditiveTable, UncertaintyError> {
    let n = additive.omega_rad_s.len();
    if rigid.omega_rad_s.len() != n {
        return Err(UncertaintyError::GridMismatch {
            given: rigid.omega_rad_s.len(),
            expected: n,
        });
    }
    let mut header = vec![
        "omega_rad_s".to_string(),
        "sigma_G_db".into(),
        "total_db".into(),
    ];
    header.extend(
        additive
            .per_parameter
            .iter()
            .map(|s| format!("{}_db", s.name)),
    );
    header.extend(additive.per_group.iter().map(|s| format!("{}_db", s.name)));
    header.extend([
        "rigid_db".into(),
        "param_plus_rigid_db".into(),
        "control_power_db".into(),
    ]);
    let rows = (0..n)
        .map(|k| {
            let mut r = vec![
                additive.omega_rad_s[k],
                db(additive.sigma_nominal[k]),
                db(additive.total.sigma[k]),
            ];
            r.extend(additive.per_parameter.iter().map(|s| db(s.sigma[k])));
            r.extend(additive.per_group.iter().map(|s| db(s.sigma[k])));
            r.extend([
                db(rigid.sigma_rigid_error[k]),
                db(rigid.sigma_param_plus_rigid[k]),
                db(rigid.sigma_control_power[k]),
            ]);
            r
        })
        .collect();
    Ok(AdditiveTable { header, rows })
}

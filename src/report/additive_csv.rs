//! The additive.csv table of the output contract (architecture.md): one row per grid
//! frequency, columns `omega_rad_s, sigma_G_db, total_db, <parameter>_db…, rigid_db,
//! param_plus_rigid_db, control_power_db`, then one `<group>_db` per parameter group
//! (after the contract's columns, so positional readers keep working), all σ̄ in dB of
//! the signals the bounds were computed in.

use super::{to_db, CsvTable, ReportError};
use crate::uncertainty::{AdditiveBounds, RigidBounds};

/// additive.csv from bounds computed on the same grid and scaling.
pub fn additive_table(
    additive: &AdditiveBounds,
    rigid: &RigidBounds,
) -> Result<CsvTable, ReportError> {
    let db = |v: &[f64]| v.iter().map(|&x| to_db(x)).collect::<Vec<f64>>();
    let mut columns: Vec<(String, Vec<f64>)> = vec![
        ("omega_rad_s".into(), additive.omega_rad_s.clone()),
        ("sigma_G_db".into(), db(&additive.sigma_nominal)),
        ("total_db".into(), db(&additive.total.sigma)),
    ];
    columns.extend(
        additive
            .per_parameter
            .iter()
            .map(|s| (format!("{}_db", s.name), db(&s.sigma))),
    );
    columns.extend([
        ("rigid_db".to_string(), db(&rigid.sigma_rigid_error)),
        (
            "param_plus_rigid_db".into(),
            db(&rigid.sigma_param_plus_rigid),
        ),
        ("control_power_db".into(), db(&rigid.sigma_control_power)),
    ]);
    columns.extend(
        additive
            .per_group
            .iter()
            .map(|s| (format!("{}_db", s.name), db(&s.sigma))),
    );
    CsvTable::from_columns(columns)
}

//! Every settings struct of the design pipeline rejects a value outside its range with
//! an error that names the field, and exits 2 (bad input) rather than 1.

use hsv_synth::synthesis::pipeline::DesignSettings;
use hsv_synth::synthesis::SynthesisError;

fn rejected(s: &DesignSettings, field: &str) {
    match s.validate() {
        Err(e @ SynthesisError::BadSetting { setting, .. }) => {
            assert_eq!(setting, field);
            assert_eq!(e.exit_code(), 2);
            assert!(e.to_string().contains(field), "{e}");
        }
        other => panic!("{field}: expected BadSetting, got {other:?}"),
    }
}

#[test]
fn defaults_are_valid() {
    DesignSettings::default().validate().unwrap();
}

#[test]
fn each_stage_names_its_bad_field() {
    let mut s = DesignSettings::default();
    s.dk.grid_points = 0;
    rejected(&s, "dk.grid_points");

    let mut s = DesignSettings::default();
    s.stabilize.margin_rad_s = f64::NAN;
    rejected(&s, "stabilize.margin_rad_s");

    let mut s = DesignSettings::default();
    s.certify.omega_min_rad_s = -1.0;
    rejected(&s, "certify.omega_min_rad_s");

    let mut s = DesignSettings::default();
    s.certify.points = 0;
    rejected(&s, "certify.points");

    let mut s = DesignSettings::default();
    s.dk.minimax.c1 = 1.5;
    rejected(&s, "minimax.c1");
}

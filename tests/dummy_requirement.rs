//! Trial of the requirement list: a requirement added as one file and one line.
use hsv_synth::problem::Problem;
use hsv_synth::synthesis::certify::CertifySettings;
use hsv_synth::synthesis::pipeline::{design, evaluate_on_flexible, DesignSettings};
use hsv_synth::synthesis::plant::design_model::ModelKind;
use hsv_synth::synthesis::TunableStructure;
use std::path::Path;

const SCALAR: &str = r#"
[problem]
name = "scalar"
[[states]]
name = "x"
[[inputs]]
name = "u"
[[outputs]]
name = "y"
[plant]
A = [[1.0]]
B = [[1.0]]
C = [[1.0]]
D = [[0.0]]
[[parameters]]
name = "pole"
multiplier = "f"
range = 0.2
[[parameters]]
name = "power"
multiplier = "c"
range = 0.2
[[dependence]]
matrix = "A"
rows = ["x"]
cols = ["x"]
expr = "X0*f"
[[dependence]]
matrix = "B"
rows = ["x"]
cols = ["u"]
expr = "X0*c"
[rigid]
residualize = []
[design]
[[design.structures]]
name = "k"
[[design.structures.elements]]
name = "k"
loop = "K1"
inputs = ["y"]
output = "u"
kind = "gain"
gain = { initial = [2.0], lower = 0.5, upper = 3.0 }
"#;

fn settings() -> CertifySettings {
    CertifySettings {
        points: 100,
        omega_min_rad_s: 1e-3,
        omega_max_rad_s: 100.0,
        ..CertifySettings::default()
    }
}

#[test]
fn the_trial_requirement_is_certified_and_judged() {
    let p = Problem::parse(Path::new("scalar.toml"), SCALAR).unwrap();
    let spec = p.design.as_ref().unwrap().structure("k").unwrap();
    let s = TunableStructure::from_spec(spec, &p.inputs, &p.outputs).unwrap();
    // nominal pole 1 − k: k = 1.02 decays at 0.02 rad/s, too slow; k = 3 at 2 rad/s
    for (k, met) in [(1.02, false), (3.0, true)] {
        let x = vec![s.coordinates()[0].map.from_physical(k)];
        let (nominal, cert) = evaluate_on_flexible(&p, &s, &x, &settings()).unwrap();
        assert!(nominal.stable);
        let cert = cert.unwrap();
        let names: Vec<&str> = cert.requirements.iter().map(|r| r.name).collect();
        assert_eq!(names, ["robust_stability", "nominal_decay"]);
        assert_eq!(cert.requirements[1].met(), met, "k = {k}");
        let verdict: Vec<String> = cert.verdict().iter().map(|f| f.sentence()).collect();
        println!("k = {k}: {verdict:?}");
        assert_eq!(
            verdict.iter().any(|v| v.contains("spectral abscissa")),
            !met
        );
    }
    // and through a whole design
    let ds = DesignSettings {
        certify: settings(),
        ..DesignSettings::default()
    };
    let d = design(&p, spec, ModelKind::Flexible, &ds, &|_| {}).unwrap();
    let c = d.certificate.unwrap();
    println!(
        "design: k = {:?}, checks {:?}",
        d.parameters, c.requirements
    );
    assert!(c.requirements.iter().all(|r| r.met()));
}

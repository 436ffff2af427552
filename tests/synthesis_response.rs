//! Step responses against closed forms: ẋ = −x + u, y = x with u = k e (a K2 gain),
//! e = r − y, has y(t) = k/(1 + k) (1 − e^{−(1+k)t}); with a PI u = ki/s e added, the
//! tracking error goes to zero.

use hsv_synth::problem::Problem;
use hsv_synth::synthesis::plant::step::step_responses;
use hsv_synth::synthesis::TunableStructure;
use std::path::Path;

fn problem(element: &str) -> Problem {
    let text = format!(
        r#"
[problem]
name = "first_order"
[[states]]
name = "x"
[[inputs]]
name = "u"
[[outputs]]
name = "y"
[plant]
A = [[-1.0]]
B = [[1.0]]
C = [[1.0]]
D = [[0.0]]
[rigid]
residualize = []
[design]
[[design.structures]]
name = "s"
[[design.structures.elements]]
name = "e"
loop = "K2"
inputs = ["y"]
output = "u"
{element}
"#
    );
    Problem::parse(Path::new("first_order.toml"), &text).unwrap()
}

fn structure(p: &Problem) -> TunableStructure {
    TunableStructure::from_spec(
        p.design.as_ref().unwrap().structure("s").unwrap(),
        &p.inputs,
        &p.outputs,
    )
    .unwrap()
}

#[test]
fn static_tracking_gain_matches_the_first_order_closed_form() {
    let k = 3.0;
    let p = problem(&format!("kind = \"gain\"\ngain = [{k}]"));
    let s = structure(&p);
    let r = step_responses(&p.nominal_scaled().unwrap(), &s, &s.initial(), 5.0, 101)
        .unwrap()
        .unwrap();
    let (name, y) = &r.outputs[0];
    assert_eq!(name, "y");
    for (t, v) in r.t_s.iter().zip(y) {
        let exact = k / (1.0 + k) * (1.0 - (-(1.0 + k) * t).exp());
        assert!((v - exact).abs() < 1e-10, "t = {t}: {v} vs {exact}");
    }
}

#[test]
fn integral_action_removes_the_steady_state_error() {
    let p = problem("kind = \"pi\"\nkp = [1.0]\nki = [2.0]");
    let s = structure(&p);
    let r = step_responses(&p.nominal_scaled().unwrap(), &s, &s.initial(), 20.0, 201)
        .unwrap()
        .unwrap();
    // closed loop s² + 2s + 2: poles −1 ± j, y → 1
    let y = &r.outputs[0].1;
    assert!(
        (y.last().unwrap() - 1.0).abs() < 1e-7,
        "{}",
        y.last().unwrap()
    );
    // y(s)/r(s) = (s + 2)/(s² + 2s + 2): y(t) = 1 − e^{−t} cos t
    for (t, v) in r.t_s.iter().zip(y) {
        let exact = 1.0 - (-t).exp() * t.cos();
        assert!((v - exact).abs() < 1e-10, "t = {t}: {v} vs {exact}");
    }
}

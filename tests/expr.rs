//! Tests of `model::expr`: grammar, errors with their columns, name resolution, and exact
//! derivatives checked against central differences and hand derivations.

use hsv_synth::model::expr::{
    format_literal, CompiledExpr, EvalError, Expr, ExprError, Found, Location, SymbolTable,
};
use num_dual::{Dual64, DualDVec64, DualNum};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn s(v: &[&str]) -> Vec<String> {
    v.iter().map(|x| x.to_string()).collect()
}

fn defs(v: &[(&str, &str)]) -> Vec<(String, String)> {
    v.iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect()
}

fn empty() -> SymbolTable {
    SymbolTable::new(&[], &[]).unwrap()
}

fn value(text: &str) -> f64 {
    empty().compile(text).unwrap().eval_checked(&[]).unwrap()
}

/// The Mach 8 multipliers (design note "How the matrices depend on them").
fn mach8() -> SymbolTable {
    SymbolTable::new(
        &s(&["f", "w", "z", "t1", "t2", "c1", "c2", "c3"]),
        &defs(&[("tm", "(t1+t2)/2"), ("tq", "(t1^2+t2^2)/2")]),
    )
    .unwrap()
}

fn col(e: &ExprError) -> usize {
    e.location().expect("located error").column
}

// ---------------------------------------------------------------------------------------
// Grammar
// ---------------------------------------------------------------------------------------

#[test]
fn precedence_and_associativity() {
    let cases = [
        ("2^3^2", 512.0),
        ("(2^3)^2", 64.0),
        ("-2^2", -4.0),
        ("(-2)^2", 4.0),
        ("2^-2", 0.25),
        ("2^-1^2", 0.5), // 2^(-(1^2))
        ("2*3+4", 10.0),
        ("2+3*4", 14.0),
        ("(1+2)*3", 9.0),
        ("8/4/2", 1.0),
        ("8-4-2", 2.0),
        ("2*3^2", 18.0),
        ("-3*-2", 6.0),
        ("--2", 2.0),
        ("+-+2", -2.0),
        ("1-+2", -1.0),
        ("-2^2*3", -12.0),
        ("2^2^0", 2.0),
        ("  1 +\t2\n*3 ", 7.0),
        ("((((3))))", 3.0),
        ("18^2", 324.0),
    ];
    for (text, want) in cases {
        assert_eq!(value(text), want, "{text}");
    }
}

#[test]
fn number_literals() {
    let cases = [
        ("1.5e-3", 1.5e-3),
        ("2E+4", 2e4),
        ("2e4", 2e4),
        ("3E-0", 3.0),
        (".5", 0.5),
        ("1.", 1.0),
        ("007", 7.0),
        ("0.02", 0.02),
        ("1e-400", 0.0),
        ("13.14", 13.14),
    ];
    for (text, want) in cases {
        assert_eq!(value(text), want, "{text}");
    }
}

#[test]
fn format_literal_round_trips() {
    for x in [
        13.14,
        -0.22975,
        1e-7,
        -3.5e12,
        0.0,
        -0.0,
        1.0 / 3.0,
        8.4e4,
        f64::MIN_POSITIVE,
    ] {
        let text = format_literal(x).unwrap();
        let back = value(&text);
        assert_eq!(back.to_bits(), x.to_bits(), "{x} -> {text}");
    }
    // Negative literals are parenthesized so a following '^' applies to all of them.
    let t = format!("{}^2", format_literal(-3.0).unwrap());
    assert_eq!(value(&t), 9.0);
    assert_eq!(format_literal(f64::NAN), None);
    assert_eq!(format_literal(f64::INFINITY), None);
}

// ---------------------------------------------------------------------------------------
// Syntax errors, with columns
// ---------------------------------------------------------------------------------------

fn parse_err(text: &str) -> ExprError {
    match Expr::parse(text) {
        Ok(e) => panic!("{text:?} parsed as {e:?}"),
        Err(e) => e,
    }
}

#[test]
fn error_empty() {
    for text in ["", "   ", "\t\n"] {
        let e = parse_err(text);
        assert_eq!(e, ExprError::Empty);
        assert_eq!(e.to_string(), "empty expression");
    }
}

#[test]
fn error_expected_operand() {
    let e = parse_err("1 + 2*)");
    assert!(matches!(
        &e,
        ExprError::Expected {
            found: Found::Symbol(')'),
            at: Location {
                offset: 6,
                column: 7
            },
            ..
        }
    ));
    assert_eq!(
        e.to_string(),
        "expected a number, a name or '(' at column 7, found ')'"
    );

    let e = parse_err("1+");
    assert!(matches!(
        &e,
        ExprError::Expected {
            found: Found::End,
            ..
        }
    ));
    assert_eq!(col(&e), 3);
    assert!(e.to_string().contains("found the end of the expression"));

    let e = parse_err("^2");
    assert_eq!(col(&e), 1);
    assert!(e.to_string().contains("found '^'"), "{e}");

    let e = parse_err("2*/3");
    assert_eq!(col(&e), 3);

    let e = parse_err("()");
    assert_eq!(col(&e), 2);

    // Inside parentheses, a second operand without operator.
    let e = parse_err("(1 2)");
    assert!(matches!(
        &e,
        ExprError::Expected {
            expected: "an operator or ')'",
            ..
        }
    ));
    assert_eq!(col(&e), 4);
    assert!(e.to_string().contains("found number '2'"), "{e}");
}

#[test]
fn error_unbalanced_parentheses() {
    let e = parse_err("1*(2+3");
    assert_eq!(
        e,
        ExprError::UnclosedParen {
            opened: Location {
                offset: 2,
                column: 3
            }
        }
    );
    assert!(
        e.to_string()
            .starts_with("unbalanced parenthesis opened at column 3"),
        "{e}"
    );

    // The innermost unclosed one is reported.
    let e = parse_err("((1+2)*(3");
    assert_eq!(col(&e), 8);

    let e = parse_err("1+2)");
    assert_eq!(
        e,
        ExprError::UnmatchedParen {
            at: Location {
                offset: 3,
                column: 4
            }
        }
    );
    assert!(e.to_string().contains("no matching '('"));
}

#[test]
fn error_trailing_input() {
    let e = parse_err("a b");
    assert_eq!(
        e,
        ExprError::TrailingInput {
            at: Location {
                offset: 2,
                column: 3
            },
            found: Found::Name("b".into())
        }
    );
    assert!(
        e.to_string()
            .starts_with("unexpected trailing input name 'b' at column 3"),
        "{e}"
    );

    let e = parse_err("(1)(2)");
    assert!(matches!(e, ExprError::TrailingInput { .. }));
    assert_eq!(col(&e), 4);
}

#[test]
fn error_malformed_numbers() {
    let cases = [
        ("1e", 1, "1e"),
        ("2*1e+", 3, "1e+"),
        ("..", 1, ".."),
        (".", 1, "."),
        ("1.2.3", 1, "1.2.3"),
        ("x + 2x", 5, "2x"),
        ("1e999", 1, "1e999"),
        ("3E-", 1, "3E-"),
    ];
    for (text, column, bad) in cases {
        let e = parse_err(text);
        match &e {
            ExprError::MalformedNumber { at, text: t, .. } => {
                assert_eq!(at.column, column, "{text}");
                assert_eq!(t, bad, "{text}");
            }
            other => panic!("{text}: {other:?}"),
        }
        assert!(
            e.to_string()
                .starts_with(&format!("number '{bad}' at column {column} is malformed")),
            "{e}"
        );
    }
}

#[test]
fn error_invalid_characters_report_byte_offset_and_column() {
    let e = parse_err("δ+1");
    assert_eq!(
        e,
        ExprError::InvalidCharacter {
            at: Location {
                offset: 0,
                column: 1
            },
            ch: 'δ'
        }
    );
    assert!(e.to_string().contains("ASCII"), "{e}");

    // 'δ' is two bytes: the offset (for file positions) and the column (for people) differ.
    let e = parse_err("δ_P");
    assert_eq!(col(&e), 1);
    let e = parse_err("1+x#δ");
    assert_eq!(
        e.location(),
        Some(Location {
            offset: 3,
            column: 4
        })
    );
    let e = parse_err("ω*2 # comment");
    assert_eq!(col(&e), 1);
    let e = parse_err("x*2 + ω");
    assert_eq!(
        e.location(),
        Some(Location {
            offset: 6,
            column: 7
        })
    );
    let e = parse_err("δ1 + δ2");
    assert_eq!(
        e.location(),
        Some(Location {
            offset: 0,
            column: 1
        })
    );
    let e = parse_err("x\u{a0}+1");
    assert!(e.to_string().contains("whitespace"), "{e}");
}

#[test]
fn error_function_call() {
    let e = parse_err("sqrt(2)");
    assert!(matches!(e, ExprError::FunctionCall { .. }));
    assert!(e.to_string().contains("not supported"));
}

#[test]
fn deep_nesting_is_an_error_not_a_stack_overflow() {
    let n = 100_000;
    for text in [
        format!("{}1{}", "(".repeat(n), ")".repeat(n)),
        format!("{}1", "-".repeat(n)),
        format!("{}2", "2^".repeat(n)),
        format!("{}2", "2^-".repeat(n)),
        "(".repeat(n),
    ] {
        let e = parse_err(&text);
        assert!(matches!(e, ExprError::TooDeep { max: 100, .. }), "{e:?}");
    }
    // Nesting within the limit is fine.
    assert_eq!(
        value(&format!("{}1{}", "(".repeat(90), ")".repeat(90))),
        1.0
    );
}

#[test]
fn long_flat_sums_and_products_do_not_recurse() {
    let n = 100_000;
    assert_eq!(value(&format!("{}1", "1+".repeat(n))), (n + 1) as f64);
    assert_eq!(value(&format!("{}1", "1*".repeat(n))), 1.0);
}

#[test]
fn garbage_never_panics() {
    let garbage = [
        "",
        "(((",
        ")))",
        "1++",
        "^2",
        "a b",
        "1e",
        "..",
        "δ+1",
        "+",
        "-",
        "*",
        "()",
        ")(",
        "1^",
        "1^^2",
        "e",
        "E5",
        "_",
        "__x__",
        "1.e",
        "1e1.5",
        "\0",
        "\u{feff}1",
        "x/",
        "((x)",
        "x))",
        "1 2 3",
        "🙂",
        "1/0",
        "0/0",
        "0^-1",
        "x^y^",
        "--",
        "2**3",
    ];
    let t = SymbolTable::new(&s(&["x", "y", "e", "_", "__x__"]), &[]).unwrap();
    for g in garbage {
        if let Ok(c) = t.compile(g) {
            let _ = c.eval_checked(&[0.5, 0.0, 1.0, 2.0, 3.0]);
            let _ = c.gradient(&[0.5, 0.0, 1.0, 2.0, 3.0]);
        }
    }
    // Random strings over the expression alphabet plus some bytes that do not belong.
    let alphabet: Vec<char> = "0123456789.eE+-*/^() xyδ_é\t".chars().collect();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..20_000 {
        let len = rng.gen_range(0..16);
        let text: String = (0..len)
            .map(|_| alphabet[rng.gen_range(0..alphabet.len())])
            .collect();
        match t.compile(&text) {
            Ok(c) => {
                let v = [
                    rng.gen_range(-2.0..2.0),
                    rng.gen_range(-2.0..2.0),
                    1.0,
                    1.0,
                    1.0,
                ];
                let _ = c.eval_checked(&v);
                let _ = c.gradient_checked(&v);
            }
            Err(e) => {
                // Every message renders, and every location points inside the text.
                let _ = e.to_string();
                if let Some(at) = e.location() {
                    assert!(
                        at.offset <= text.len() && text.is_char_boundary(at.offset),
                        "{text:?} {e:?}"
                    );
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// Names and definitions
// ---------------------------------------------------------------------------------------

#[test]
fn undefined_name_with_suggestion() {
    let t = SymbolTable::new(&s(&["f", "w", "t1", "t2"]), &defs(&[("tm", "(t1+t2)/2")])).unwrap();
    let e = t.compile("X0*f*tq").unwrap_err();
    // X0 comes first.
    assert!(matches!(&e, ExprError::UndefinedName { name, .. } if name == "X0"));
    let e = t.compile("2*f*tq").unwrap_err();
    match &e {
        ExprError::UndefinedName {
            at,
            name,
            suggestions,
            valid,
        } => {
            assert_eq!(name, "tq");
            assert_eq!(
                *at,
                Location {
                    offset: 4,
                    column: 5
                }
            );
            // All three are one edit away: all are offered.
            assert_eq!(suggestions, &s(&["t1", "t2", "tm"]));
            assert_eq!(valid, &s(&["f", "w", "t1", "t2", "tm"]));
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(
        e.to_string(),
        "undefined name 'tq' at column 5; did you mean 't1', 't2' or 'tm'? \
         (valid names are: f, w, t1, t2, tm)"
    );
    let e = t.compile("2*tmm").unwrap_err();
    assert_eq!(
        e.to_string(),
        "undefined name 'tmm' at column 3; did you mean 'tm'? (valid names are: f, w, t1, t2, tm)"
    );
    // Case-only differences are suggested; far-off names are not.
    let e = t.compile("F").unwrap_err();
    assert!(
        matches!(&e, ExprError::UndefinedName { suggestions, .. } if suggestions == &s(&["f"]))
    );
    let e = t.compile("altitude").unwrap_err();
    assert!(matches!(&e, ExprError::UndefinedName { suggestions, .. } if suggestions.is_empty()));
    assert!(
        e.to_string().ends_with("valid names are: f, w, t1, t2, tm"),
        "{e}"
    );
    // With an empty table.
    let e = empty().compile("x").unwrap_err();
    assert!(e.to_string().contains("no variables or definitions"), "{e}");
}

#[test]
fn undefined_name_in_a_definition_names_the_definition() {
    let e = SymbolTable::new(
        &s(&["t1", "t2"]),
        &defs(&[("tm", "(t1+t2)/2"), ("tq", "(t1^2+t3^2)/2")]),
    )
    .unwrap_err();
    assert_eq!(e.definition(), Some("tq"));
    assert_eq!(
        e.location(),
        Some(Location {
            offset: 6,
            column: 7
        })
    );
    assert!(
        matches!(e.innermost(), ExprError::UndefinedName { name, suggestions, .. }
        if name == "t3" && suggestions == &s(&["t1", "t2", "tm", "tq"]))
    );
    assert!(
        e.to_string()
            .starts_with("in definition 'tq': undefined name 't3' at column 7"),
        "{e}"
    );
}

#[test]
fn syntax_error_in_a_definition_names_the_definition() {
    let e = SymbolTable::new(&s(&["t1", "t2"]), &defs(&[("tm", "(t1+t2/2")])).unwrap_err();
    assert_eq!(e.definition(), Some("tm"));
    assert!(matches!(e.innermost(), ExprError::UnclosedParen { .. }));
    assert_eq!(col(&e), 1);
    assert_eq!(
        e.to_string(),
        "in definition 'tm': unbalanced parenthesis opened at column 1: expected ')' before the end of the expression"
    );
}

#[test]
fn cycles_are_detected_and_named() {
    let e = SymbolTable::new(
        &s(&["x"]),
        &defs(&[("a", "b + 1"), ("b", "2*c"), ("c", "x*a")]),
    )
    .unwrap_err();
    match e.innermost() {
        ExprError::Cycle { cycle, at } => {
            assert_eq!(cycle, &s(&["a", "b", "c", "a"]));
            // Where a's text refers to b.
            assert_eq!(at.column, 1);
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(e.definition(), Some("a"));
    assert!(e.to_string().contains("a -> b -> c -> a"), "{e}");

    let e = SymbolTable::new(&s(&["x"]), &defs(&[("a", "x + 2*a")])).unwrap_err();
    assert!(
        matches!(e.innermost(), ExprError::Cycle { cycle, at } if cycle == &s(&["a", "a"]) && at.column == 7)
    );

    // A cycle reached from an acyclic definition names only the cycle.
    let e = SymbolTable::new(&[], &defs(&[("top", "p"), ("p", "q"), ("q", "p")])).unwrap_err();
    assert!(
        matches!(e.innermost(), ExprError::Cycle { cycle, .. } if cycle == &s(&["p", "q", "p"]))
    );
}

#[test]
fn duplicate_and_invalid_names() {
    let e = SymbolTable::new(&s(&["x"]), &defs(&[("a", "1"), ("a", "2")])).unwrap_err();
    assert_eq!(e, ExprError::DuplicateDefinition { name: "a".into() });
    let e = SymbolTable::new(&s(&["x"]), &defs(&[("x", "1")])).unwrap_err();
    assert_eq!(e, ExprError::DefinitionShadowsVariable { name: "x".into() });
    let e = SymbolTable::new(&s(&["x", "x"]), &[]).unwrap_err();
    assert_eq!(e, ExprError::DuplicateVariable { name: "x".into() });
    for bad in ["", "1x", "δ", "a-b", "a b"] {
        let e = SymbolTable::new(&s(&[bad]), &[]).unwrap_err();
        assert!(
            matches!(
                e,
                ExprError::InvalidName {
                    what: "variable",
                    ..
                }
            ),
            "{bad}"
        );
        let e = SymbolTable::new(&[], &defs(&[(bad, "1")])).unwrap_err();
        assert!(
            matches!(
                e,
                ExprError::InvalidName {
                    what: "definition",
                    ..
                }
            ),
            "{bad}"
        );
    }
}

#[test]
fn definitions_refer_to_definitions_in_any_order() {
    let t = SymbolTable::new(
        &s(&["x", "y"]),
        &defs(&[
            ("d", "c*2"),
            ("c", "a + b"),
            ("a", "x^2"),
            ("b", "a*y"),
            ("k", "3"),
        ]),
    )
    .unwrap();
    let c = t.compile("d - a + k").unwrap();
    let (x, y) = (1.5, -0.5);
    let want = (x * x + x * x * y) * 2.0 - x * x + 3.0;
    assert!((c.eval_f64(&[x, y]) - want).abs() < 1e-14);
    assert_eq!(c.depends_on(), vec![0, 1]);
    // A definition on its own is an expression.
    assert_eq!(t.compile("k").unwrap().constant_value(), Some(3.0));
    assert_eq!(t.compile("a").unwrap().depends_on(), vec![0]);
    assert_eq!(
        t.definitions().collect::<Vec<_>>(),
        vec!["d", "c", "a", "b", "k"]
    );
}

#[test]
fn fibonacci_definitions_stay_small() {
    // d_k = d_{k-1} + d_{k-2}: inlining would be exponential; the shared tape is linear.
    let n = 200;
    let mut d = defs(&[("d0", "x"), ("d1", "x")]);
    for k in 2..n {
        d.push((format!("d{k}"), format!("d{} + d{}", k - 1, k - 2)));
    }
    d.reverse();
    let t = SymbolTable::new(&s(&["x"]), &d).unwrap();
    let c = t.compile("d30").unwrap();
    // F(31) = 1346269 (d0 = d1 = x).
    assert_eq!(c.eval_f64(&[1.0]), 1_346_269.0);
    assert_eq!(c.gradient(&[2.0]).1, vec![1_346_269.0]);
}

#[test]
fn depends_on_expands_definitions() {
    let t = mach8();
    let c = t.compile("13.14*f*tm").unwrap();
    assert_eq!(c.depends_on(), vec![0, 3, 4]);
    let c = t.compile("-2*0.02*18*z*w").unwrap();
    assert_eq!(c.depends_on(), vec![1, 2]);
    let c = t.compile("-32.17").unwrap();
    assert!(c.depends_on().is_empty());
    assert_eq!(c.constant_value(), Some(-32.17));
    // Structural: a zero coefficient still counts.
    assert_eq!(t.compile("0*c2").unwrap().depends_on(), vec![6]);
    assert_eq!(t.compile("c3").unwrap().depends_on(), vec![7]);
}

// ---------------------------------------------------------------------------------------
// Checked evaluation
// ---------------------------------------------------------------------------------------

#[test]
fn constant_division_by_zero_and_overflow_fail_at_compile_time() {
    let t = SymbolTable::new(&s(&["x"]), &[]).unwrap();
    let e = t.compile("x/(2-2)").unwrap_err();
    assert_eq!(
        e,
        ExprError::DivisionByZero {
            at: Location {
                offset: 1,
                column: 2
            }
        }
    );
    let e = t.compile("1/0").unwrap_err();
    assert!(matches!(e, ExprError::DivisionByZero { .. }));
    let e = t.compile("x + 10^400").unwrap_err();
    assert!(matches!(e, ExprError::NonFiniteConstant { at, .. } if at.column == 7));
    let e = t.compile("x + 0^-1").unwrap_err();
    assert!(matches!(e, ExprError::NonFiniteConstant { .. }));
    let e = t.compile("(-8)^(1/3)").unwrap_err();
    assert!(matches!(e, ExprError::NonFiniteConstant { .. }), "{e:?}");
    let e = SymbolTable::new(&[], &defs(&[("big", "1e300*1e300")])).unwrap_err();
    assert_eq!(e.definition(), Some("big"));
}

#[test]
fn checked_evaluation_reports_the_operation() {
    let t = SymbolTable::new(&s(&["f", "w"]), &defs(&[("g", "1/(f-1)")])).unwrap();
    let c = t.compile("w + 2/(f-1)").unwrap();
    let e = c.eval_checked(&[1.0, 1.0]).unwrap_err();
    assert_eq!(
        e,
        EvalError::DivisionByZero {
            definition: None,
            at: Location {
                offset: 5,
                column: 6
            }
        }
    );
    assert!(c.eval_f64(&[1.0, 1.0]).is_infinite());
    assert!(c.eval_checked(&[2.0, 1.0]).is_ok());

    let c = t.compile("3*g").unwrap();
    let e = c.eval_checked(&[1.0, 5.0]).unwrap_err();
    assert_eq!(
        e,
        EvalError::DivisionByZero {
            definition: Some("g".into()),
            at: Location {
                offset: 1,
                column: 2
            }
        }
    );
    assert_eq!(
        e.to_string(),
        "division by zero at column 2 in definition 'g'"
    );
    assert!(matches!(
        c.gradient_checked(&[1.0, 5.0]),
        Err(EvalError::DivisionByZero { .. })
    ));

    let c = t.compile("(f-2)^0.5").unwrap();
    let e = c.eval_checked(&[1.0, 0.0]).unwrap_err();
    assert!(
        matches!(e, EvalError::NonFinite { op: '^', at, .. } if at.column == 6),
        "{e:?}"
    );
    let c = t.compile("f^400*w^400").unwrap();
    assert!(matches!(
        c.eval_checked(&[10.0, 10.0]),
        Err(EvalError::NonFinite { op: '^', .. })
    ));
    assert!(matches!(
        c.eval_checked(&[5.0, 5.0]),
        Err(EvalError::NonFinite { op: '*', .. })
    ));

    // Variables: count and finiteness (only of variables used).
    let c = t.compile("2*f").unwrap();
    assert_eq!(
        c.eval_checked(&[1.0]),
        Err(EvalError::WrongVariableCount {
            expected: 2,
            got: 1
        })
    );
    assert!(matches!(
        c.eval_checked(&[f64::NAN, 0.0]),
        Err(EvalError::NonFiniteVariable { index: 0, .. })
    ));
    assert_eq!(c.eval_checked(&[1.0, f64::NAN]), Ok(2.0));
}

#[test]
fn non_finite_derivative_is_reported() {
    let t = SymbolTable::new(&s(&["x"]), &[]).unwrap();
    // The value is finite at x = 0 but the derivative of x^0.5 is not.
    let c = t.compile("x^0.5").unwrap();
    assert_eq!(c.eval_checked(&[0.0]), Ok(0.0));
    assert!(c.gradient_checked(&[0.0]).is_err());
    assert_eq!(c.gradient_checked(&[4.0]).unwrap(), (2.0, vec![0.25]));
}

#[test]
#[should_panic(expected = "wrong number of variable values")]
fn unchecked_eval_panics_on_wrong_count() {
    let t = SymbolTable::new(&s(&["x"]), &[]).unwrap();
    t.compile("x").unwrap().eval_f64(&[]);
}

// ---------------------------------------------------------------------------------------
// Exact derivatives
// ---------------------------------------------------------------------------------------

#[test]
fn integer_powers_are_exact_at_non_positive_bases() {
    let t = SymbolTable::new(&s(&["x"]), &[]).unwrap();
    let c = t.compile("x^3").unwrap();
    assert_eq!(c.gradient(&[-2.0]), (-8.0, vec![12.0]));
    assert_eq!(c.gradient(&[0.0]), (0.0, vec![0.0]));
    let c = t.compile("x^-2").unwrap();
    assert_eq!(c.gradient_checked(&[-2.0]).unwrap(), (0.25, vec![0.25]));
    let c = t.compile("x^(4/2)").unwrap(); // constant exponents are folded, then integral
    assert_eq!(c.gradient(&[-3.0]), (9.0, vec![-6.0]));
    let c = t.compile("x^0").unwrap();
    assert_eq!(c.gradient(&[0.0]), (1.0, vec![0.0]));
}

#[test]
fn variable_exponent() {
    let t = SymbolTable::new(&s(&["x", "y"]), &[]).unwrap();
    let c = t.compile("x^y").unwrap();
    let (x, y) = (1.7_f64, 2.3_f64);
    let (v, g) = c.gradient(&[x, y]);
    assert!((v - x.powf(y)).abs() < 1e-14 * v);
    assert!((g[0] - y * x.powf(y - 1.0)).abs() < 1e-13 * g[0]);
    assert!((g[1] - x.powf(y) * x.ln()).abs() < 1e-13 * g[1]);
}

/// The hand derivations from the Mach 8 surrogate (design note, row 7 of A).
#[test]
fn mach8_hand_derived_derivatives_at_nominal() {
    let t = mach8();
    let nominal = [1.0; 8];
    let a76 = t.compile("13.14*f*tq - 18^2*w^2").unwrap();
    let (v, g) = a76.gradient(&nominal);
    assert!((v - (13.14 - 324.0)).abs() < 1e-12);
    assert!(
        (g[1] - (-2.0 * 18.0 * 18.0)).abs() < 1e-12,
        "dA76/dw = {}",
        g[1]
    );
    assert!((g[0] - 13.14).abs() < 1e-12); // ∂/∂f = a76·tq = a76
    assert!((g[3] - 13.14).abs() < 1e-12); // ∂tq/∂t1 = t1 = 1
    assert!((g[4] - 13.14).abs() < 1e-12);
    assert_eq!(g[2], 0.0);

    let a77 = t.compile("-0.22975*f*tq - 2*0.02*18*z*w").unwrap();
    let (v, g) = a77.gradient(&nominal);
    assert!((v - (-0.22975 - 0.72)).abs() < 1e-12);
    assert!(
        (g[2] - (-2.0 * 0.02 * 18.0)).abs() < 1e-14,
        "dA77/dz = {}",
        g[2]
    );
    assert!((g[1] - (-2.0 * 0.02 * 18.0)).abs() < 1e-14);
    assert!((g[0] - (-0.22975)).abs() < 1e-14);

    // X0·f·tm: ∂/∂t1 = ∂/∂t2 = X0/2; the X0 literal spliced by the caller.
    let x0 = -0.003125;
    let e = t
        .compile(&format!("{}*f*tm", format_literal(x0).unwrap()))
        .unwrap();
    let (v, g) = e.gradient(&nominal);
    assert_eq!(v, x0);
    assert_eq!((g[0], g[3], g[4]), (x0, x0 / 2.0, x0 / 2.0));
}

fn central_difference(c: &CompiledExpr, x: &[f64], i: usize) -> f64 {
    let h = 1e-5 * (1.0 + x[i].abs());
    let mut p = x.to_vec();
    let mut m = x.to_vec();
    p[i] += h;
    m[i] -= h;
    (c.eval_f64(&p) - c.eval_f64(&m)) / (2.0 * h)
}

fn check_gradient_against_fd(c: &CompiledExpr, x: &[f64], what: &str) {
    let (v, g) = c
        .gradient_checked(x)
        .unwrap_or_else(|e| panic!("{what}: {e}"));
    assert!(
        (v - c.eval_f64(x)).abs() <= 1e-14 * (1.0 + v.abs()),
        "{what}"
    );
    let scale = 1.0 + v.abs() + g.iter().map(|d| d.abs()).fold(0.0, f64::max);
    assert_eq!(g.len(), x.len());
    for (i, &gi) in g.iter().enumerate() {
        let fd = central_difference(c, x, i);
        assert!(
            (gi - fd).abs() <= 1e-6 * scale,
            "{what}: d/dx{i} = {gi} but central difference gives {fd} at {x:?}"
        );
        if !c.depends_on().contains(&i) {
            assert_eq!(gi, 0.0);
        }
    }
}

#[test]
fn gradients_match_central_differences_for_mach8_forms() {
    let t = mach8();
    let forms = [
        "13.14*f*tq - 18^2*w^2",
        "-0.22975*f*tq - 2*0.02*18*z*w",
        "1.2e-3*f*tm",
        "-84.5*f*c1",
        "-84.5*f*c2*tm",
        "0.0147*t1",
        "-0.0147*t2",
        "7.6e4*f*t1",
        "(13.14 - 0.5*w)^2/(f*tq) + z^-1",
        "f^1.5*tm^0.5 - t1^3*t2/(1+w^2)",
        "2^f",
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    for form in forms {
        let c = t.compile(form).unwrap();
        for _ in 0..50 {
            // Multipliers 1+δ with |δ| < 0.5.
            let x: Vec<f64> = (0..8).map(|_| 1.0 + rng.gen_range(-0.5..0.5)).collect();
            check_gradient_against_fd(&c, &x, form);
        }
    }
}

/// A random smooth expression in x0..x{n-1}: denominators and bases of
/// fractional powers are kept away from zero.
fn random_expr(rng: &mut ChaCha8Rng, n: usize, depth: u32) -> String {
    if depth == 0 || rng.gen_bool(0.2) {
        return if rng.gen_bool(0.6) {
            format!("x{}", rng.gen_range(0..n))
        } else {
            format!("{:.3}", rng.gen_range(-3.0..3.0))
        };
    }
    let mut sub = || random_expr(rng, n, depth - 1);
    let (a, b) = (sub(), sub());
    match rng.gen_range(0..8) {
        0 => format!("{a} + {b}"),
        1 => format!("({a}) - ({b})"),
        2 => format!("({a})*({b})"),
        3 => format!("({a})/(1.5 + ({b})^2)"),
        4 => format!("({a})^{}", rng.gen_range(2..4)),
        5 => format!("(0.5 + ({a})^2)^0.5"),
        6 => format!("-({a})*{b}"),
        _ => format!("(1 + ({a})^2)^-1"),
    }
}

#[test]
fn gradients_match_central_differences_for_random_expressions() {
    let n = 4;
    let names: Vec<String> = (0..n).map(|i| format!("x{i}")).collect();
    let t = SymbolTable::new(&names, &defs(&[("x3sq", "x3^2")])).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..300 {
        let text = random_expr(&mut rng, n, 4);
        let c = t.compile(&text).unwrap_or_else(|e| panic!("{text}: {e}"));
        let x: Vec<f64> = (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect();
        check_gradient_against_fd(&c, &x, &text);
    }
}

#[test]
fn eval_is_generic_over_dual_numbers() {
    let t = mach8();
    let c = t.compile("13.14*f*tq - 18^2*w^2").unwrap();
    let x = [1.1, 0.9, 1.0, 1.2, 0.8, 1.0, 1.0, 1.0];
    let (v, g) = c.gradient(&x);
    // One direction at a time with Dual64 …
    let mut d: Vec<Dual64> = x.iter().map(|&v| Dual64::from_re(v)).collect();
    d[1] = d[1].derivative();
    let r = c.eval(&d);
    assert_eq!((r.re, r.eps), (v, g[1]));
    // … or all at once with a (non-Copy) vector dual.
    let dv: Vec<DualDVec64> = (0..8)
        .map(|i| {
            let mut e = nalgebra::DVector::zeros(8);
            e[i] = 1.0;
            DualDVec64::new(x[i], num_dual::Derivative::some(e))
        })
        .collect();
    let r = c.try_eval(&dv).unwrap();
    assert!((r.re() - v).abs() < 1e-12);
    let eps = r.eps.unwrap_generic(nalgebra::Dyn(8), nalgebra::U1);
    for (e, gi) in eps.iter().zip(&g) {
        assert!((e - gi).abs() < 1e-12);
    }
}

#[test]
fn compiled_expressions_are_send_and_sync() {
    fn check<T: Send + Sync>() {}
    check::<SymbolTable>();
    check::<CompiledExpr>();
    check::<ExprError>();
    check::<EvalError>();
}

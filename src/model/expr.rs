//! Arithmetic expressions for parameter-dependent matrix entries, with exact derivatives.
//!
//! A problem file writes each uncertain matrix entry as text in the parameters'
//! normalized multipliers, e.g. `"a76*f*tq - 18^2*w^2"` (design note `mach8-model.md`,
//! "How the matrices depend on them"), with named sub-expressions such as
//! `tq = "(t1^2+t2^2)/2"`. This module parses such text, resolves the names against a
//! [`SymbolTable`] of variables and definitions, and compiles it to a flat tape
//! ([`CompiledExpr`]) that evaluates at any point, in `f64` or in any
//! [`num_dual::DualNum`] type.
//!
//! # Grammar
//!
//! ```text
//! expr     = term { ("+" | "-") term }
//! term     = unary { ("*" | "/") unary }
//! unary    = ("+" | "-") unary | power
//! power    = primary [ "^" exponent ]
//! exponent = ("+" | "-") exponent | power
//! primary  = number | name | "(" expr ")"
//! number   = digits [ "." [digits] ] [exponent-part] | "." digits [exponent-part]
//! exponent-part = ("e" | "E") [ "+" | "-" ] digits
//! name     = (ASCII letter | "_") { ASCII letter | digit | "_" }
//! ```
//!
//! Whitespace (ASCII) between tokens is ignored. So `^` binds tighter than a sign and is
//! right-associative, as in mathematics: `-2^2 = -4`, `2^3^2 = 2^9 = 512`, `2^-2 = 0.25`.
//! (MATLAB agrees on `-2^2` but evaluates `2^3^2` left to right, as 64.) `8/4/2 = 1`.
//! There are no functions; `x^0.5` is a square root. Non-ASCII names (`δ`) are rejected
//! with a message saying so.
//!
//! # Derivatives are exact
//!
//! [`CompiledExpr::gradient`] uses forward-mode automatic differentiation
//! (`num_dual::Dual64`, one pass per variable the expression depends on), not finite
//! differences: the derivatives are those of the expression, exact up to rounding.
//! `x^n` with a constant integer exponent `n` (|n| ≤ 1024) uses `powi`, so it is exact
//! for `x <= 0`;
//! other constant exponents use `powf` and need `x > 0`; an exponent that depends on
//! variables uses `x^y = exp(y ln x)` and needs `x > 0`.
//!
//! # Variables: multipliers, not δ
//!
//! The table takes whatever variable names the caller gives. The Mach 8 plant passes the
//! normalized multipliers (`f = 1+δp1`, `w = 1+δp2`, `z`, `t1`, `t2`, `c_j`) with values
//! `1 + δ`; because `∂/∂δ = ∂/∂(1+δ)`, the gradient with respect to a multiplier *is*
//! the gradient with respect to its δ, and the nominal point is all variables = 1.
//!
//! # Locations in errors
//!
//! Every located error carries a [`Location`]: the byte `offset` into the string it
//! occurred in and the 1-based `column` (in characters) for messages. Errors inside a
//! definition are wrapped in [`ExprError::InDefinition`] naming the definition, so the
//! location is relative to that definition's text. A caller holding the TOML span of a
//! basic (`"..."`) or literal (`'...'`) string without escape sequences finds the file
//! byte as `span.start + 1 + offset` (the `1` skips the opening quote).

use std::collections::HashMap;
use std::fmt;
use std::sync::Arc;

use num_dual::{Dual64, DualNum};
use thiserror::Error;

/// Nesting depth (parentheses, signs, `^`) beyond which parsing stops with an error
/// instead of risking the stack; real matrix entries nest a few levels.
pub const MAX_NESTING: usize = 100;

/// Largest |n| for which `x^n` uses `powi`; beyond it `powf`, which also handles integral
/// exponents of negative bases, avoids integer overflow inside higher-order dual numbers.
const MAX_POWI: i32 = 1024;

// ---------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------

/// Where in an expression string something is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Location {
    /// Byte offset into the expression string (for mapping to a file position).
    pub offset: usize,
    /// 1-based column in characters (for messages).
    pub column: usize,
}

impl Location {
    fn in_text(text: &str, offset: usize) -> Self {
        let column = text.get(..offset).map_or(offset, |s| s.chars().count()) + 1;
        Location { offset, column }
    }
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "column {}", self.column)
    }
}

/// What the parser found where it expected something else.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Found {
    Number(String),
    Name(String),
    Symbol(char),
    End,
}

impl fmt::Display for Found {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Found::Number(s) => write!(f, "number '{s}'"),
            Found::Name(s) => write!(f, "name '{s}'"),
            Found::Symbol(c) => write!(f, "'{c}'"),
            Found::End => write!(f, "the end of the expression"),
        }
    }
}

/// Error from parsing an expression or building/compiling against a [`SymbolTable`].
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ExprError {
    #[error("empty expression")]
    Empty,
    #[error("expected {expected} at {at}, found {found}")]
    Expected {
        at: Location,
        expected: &'static str,
        found: Found,
    },
    #[error(
        "unbalanced parenthesis opened at {opened}: expected ')' before the end of the expression"
    )]
    UnclosedParen { opened: Location },
    #[error("unexpected ')' at {at} with no matching '('")]
    UnmatchedParen { at: Location },
    #[error(
        "unexpected trailing input {found} at {at}: expected an operator (+ - * / ^) or the end of the expression"
    )]
    TrailingInput { at: Location, found: Found },
    #[error("number '{text}' at {at} is malformed: {reason}")]
    MalformedNumber {
        at: Location,
        text: String,
        reason: &'static str,
    },
    #[error("character {ch:?} at {at} is not allowed: {}", char_hint(*.ch))]
    InvalidCharacter { at: Location, ch: char },
    #[error("'{name}(' at {at}: function calls are not supported (write a square root as x^0.5)")]
    FunctionCall { at: Location, name: String },
    #[error("expression nested more than {max} levels deep at {at}")]
    TooDeep { at: Location, max: usize },
    #[error("undefined name '{name}' at {at}; {}", name_help(.suggestions, .valid))]
    UndefinedName {
        at: Location,
        name: String,
        /// The valid names closest to `name` (all those at the smallest edit distance,
        /// ignoring case), if any is close; empty otherwise.
        suggestions: Vec<String>,
        /// All names that may be used here: variables, then definitions.
        valid: Vec<String>,
    },
    #[error("division by zero at {at} (the divisor is a constant zero)")]
    DivisionByZero { at: Location },
    #[error("constant sub-expression at {at} evaluates to {value}, not a finite number")]
    NonFiniteConstant { at: Location, value: f64 },
    /// `at` is where `cycle[0]`'s text refers to `cycle[1]`.
    #[error("definitions form a cycle: {} (reference at {at})", .cycle.join(" -> "))]
    Cycle { cycle: Vec<String>, at: Location },
    #[error("definition '{name}' is given more than once")]
    DuplicateDefinition { name: String },
    #[error("definition '{name}' has the same name as a variable")]
    DefinitionShadowsVariable { name: String },
    #[error("variable '{name}' is listed more than once")]
    DuplicateVariable { name: String },
    #[error("{what} name '{name}' is not a valid name: use ASCII letters, digits and '_', not starting with a digit")]
    InvalidName { what: &'static str, name: String },
    #[error("in definition '{name}': {source}")]
    InDefinition {
        name: String,
        source: Box<ExprError>,
    },
}

impl ExprError {
    /// The error itself, with any [`ExprError::InDefinition`] wrapper removed.
    pub fn innermost(&self) -> &ExprError {
        match self {
            ExprError::InDefinition { source, .. } => source.innermost(),
            e => e,
        }
    }

    /// The definition whose text holds the error, if it is not in the compiled text itself.
    pub fn definition(&self) -> Option<&str> {
        match self {
            ExprError::InDefinition { name, .. } => Some(name),
            _ => None,
        }
    }

    /// Location of the error within its string (see [`ExprError::definition`]).
    pub fn location(&self) -> Option<Location> {
        match self.innermost() {
            ExprError::Expected { at, .. }
            | ExprError::UnmatchedParen { at }
            | ExprError::TrailingInput { at, .. }
            | ExprError::MalformedNumber { at, .. }
            | ExprError::InvalidCharacter { at, .. }
            | ExprError::FunctionCall { at, .. }
            | ExprError::TooDeep { at, .. }
            | ExprError::UndefinedName { at, .. }
            | ExprError::DivisionByZero { at }
            | ExprError::NonFiniteConstant { at, .. }
            | ExprError::Cycle { at, .. } => Some(*at),
            ExprError::UnclosedParen { opened } => Some(*opened),
            _ => None,
        }
    }

    fn in_definition(self, name: &str) -> Self {
        ExprError::InDefinition {
            name: name.to_string(),
            source: Box::new(self),
        }
    }
}

fn char_hint(ch: char) -> &'static str {
    if ch.is_alphabetic() {
        "names may only use ASCII letters, digits and '_'"
    } else if ch.is_whitespace() {
        "only ASCII whitespace is allowed between tokens"
    } else {
        "expressions use numbers, names, + - * / ^ and parentheses"
    }
}

fn name_help(suggestions: &[String], valid: &[String]) -> String {
    let list = if valid.is_empty() {
        "there are no variables or definitions".to_string()
    } else {
        format!("valid names are: {}", valid.join(", "))
    };
    let quoted: Vec<String> = suggestions.iter().map(|s| format!("'{s}'")).collect();
    match quoted.as_slice() {
        [] => list,
        [one] => format!("did you mean {one}? ({list})"),
        [init @ .., last] => format!("did you mean {} or {last}? ({list})", init.join(", ")),
    }
}

/// Error from evaluating a [`CompiledExpr`] with checks.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum EvalError {
    #[error("expected {expected} variable values, got {got}")]
    WrongVariableCount { expected: usize, got: usize },
    #[error("variable '{name}' has the non-finite value {value}")]
    NonFiniteVariable {
        index: usize,
        name: String,
        value: f64,
    },
    #[error("division by zero at {at}{}", in_def(.definition))]
    DivisionByZero {
        definition: Option<String>,
        at: Location,
    },
    #[error("'{op}' at {at}{} gives the non-finite value {value}", in_def(.definition))]
    NonFinite {
        op: char,
        definition: Option<String>,
        at: Location,
        value: f64,
    },
    #[error("the derivative with respect to '{name}' is not finite ({value})")]
    NonFiniteDerivative {
        index: usize,
        name: String,
        value: f64,
    },
}

fn in_def(definition: &Option<String>) -> String {
    match definition {
        Some(d) => format!(" in definition '{d}'"),
        None => String::new(),
    }
}

// ---------------------------------------------------------------------------------------
// Lexer
// ---------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq)]
enum Tok {
    Num(f64),
    Name,
    Plus,
    Minus,
    Star,
    Slash,
    Caret,
    LParen,
    RParen,
    End,
}

#[derive(Debug, Clone, Copy)]
struct Token<'a> {
    tok: Tok,
    text: &'a str,
    at: Location,
}

impl Token<'_> {
    fn found(&self) -> Found {
        match self.tok {
            Tok::Num(_) => Found::Number(self.text.to_string()),
            Tok::Name => Found::Name(self.text.to_string()),
            Tok::End => Found::End,
            _ => Found::Symbol(self.text.chars().next().unwrap_or('?')),
        }
    }
}

fn lex(text: &str) -> Result<Vec<Token<'_>>, ExprError> {
    let b = text.as_bytes();
    let mut toks = Vec::new();
    let mut i = 0;
    // Only ASCII bytes are ever skipped, so `i` stays on a char boundary.
    while i < b.len() {
        let c = b[i];
        let start = i;
        let tok = match c {
            _ if c.is_ascii_whitespace() => {
                i += 1;
                continue;
            }
            b'+' => Tok::Plus,
            b'-' => Tok::Minus,
            b'*' => Tok::Star,
            b'/' => Tok::Slash,
            b'^' => Tok::Caret,
            b'(' => Tok::LParen,
            b')' => Tok::RParen,
            b'0'..=b'9' | b'.' => {
                let (value, end) = lex_number(text, start)?;
                i = end;
                toks.push(Token {
                    tok: Tok::Num(value),
                    text: &text[start..end],
                    at: Location::in_text(text, start),
                });
                continue;
            }
            _ if c.is_ascii_alphabetic() || c == b'_' => {
                while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                    i += 1;
                }
                toks.push(Token {
                    tok: Tok::Name,
                    text: &text[start..i],
                    at: Location::in_text(text, start),
                });
                continue;
            }
            _ => {
                let ch = text[start..].chars().next().unwrap_or('\u{FFFD}');
                return Err(ExprError::InvalidCharacter {
                    at: Location::in_text(text, start),
                    ch,
                });
            }
        };
        i += 1;
        toks.push(Token {
            tok,
            text: &text[start..i],
            at: Location::in_text(text, start),
        });
    }
    toks.push(Token {
        tok: Tok::End,
        text: "",
        at: Location::in_text(text, text.len()),
    });
    Ok(toks)
}

/// Scans a number starting at `start`; returns its value and the end offset.
fn lex_number(text: &str, start: usize) -> Result<(f64, usize), ExprError> {
    let b = text.as_bytes();
    let digits = |mut i: usize| {
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
        }
        i
    };
    let mut i = digits(start);
    let mut mantissa_digits = i - start;
    let mut reason: Option<&'static str> = None;
    if i < b.len() && b[i] == b'.' {
        let s = i + 1;
        i = digits(s);
        mantissa_digits += i - s;
    }
    if mantissa_digits == 0 {
        reason = Some("a number needs at least one digit");
    }
    if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
        i += 1;
        if i < b.len() && (b[i] == b'+' || b[i] == b'-') {
            i += 1;
        }
        let s = i;
        i = digits(s);
        if i == s {
            reason = reason.or(Some("the exponent after 'e' has no digits"));
        }
    }
    // Anything glued on (`1.2.3`, `2x`) belongs to the bad token, not to the next one.
    let glued = i;
    while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_' || b[i] == b'.') {
        i += 1;
    }
    if i > glued {
        reason = reason.or(Some(if b[glued] == b'.' {
            "it has more than one decimal point"
        } else {
            "a number cannot be followed directly by a name (write '*' for a product)"
        }));
    }
    let src = &text[start..i];
    let malformed = |reason| ExprError::MalformedNumber {
        at: Location::in_text(text, start),
        text: src.to_string(),
        reason,
    };
    if let Some(r) = reason {
        return Err(malformed(r));
    }
    match src.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok((v, i)),
        Ok(_) => Err(malformed("it is too large for a 64-bit float")),
        Err(_) => Err(malformed("it is not a valid number")),
    }
}

// ---------------------------------------------------------------------------------------
// Parser → AST
// ---------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq)]
enum AddOp {
    Add,
    Sub,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum MulOp {
    Mul,
    Div,
}

#[derive(Debug, Clone, PartialEq)]
enum Node {
    Num(f64),
    Name {
        name: String,
        at: Location,
    },
    Neg {
        arg: Box<Node>,
        at: Location,
    },
    /// n-ary so that long sums do not make the tree (and recursion over it) deep.
    Sum {
        first: Box<Node>,
        rest: Vec<(AddOp, Node, Location)>,
    },
    Product {
        first: Box<Node>,
        rest: Vec<(MulOp, Node, Location)>,
    },
    Pow {
        base: Box<Node>,
        exp: Box<Node>,
        at: Location,
    },
}

/// A parsed expression whose names are not yet resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct Expr {
    root: Node,
}

impl Expr {
    /// Parses `text` (see the module docs for the grammar). Never panics.
    pub fn parse(text: &str) -> Result<Expr, ExprError> {
        let toks = lex(text)?;
        if toks.len() == 1 {
            return Err(ExprError::Empty);
        }
        let mut p = Parser {
            toks,
            pos: 0,
            depth: 0,
        };
        let root = p.sum()?;
        let t = p.peek();
        match t.tok {
            Tok::End => Ok(Expr { root }),
            Tok::RParen => Err(ExprError::UnmatchedParen { at: t.at }),
            _ => Err(ExprError::TrailingInput {
                at: t.at,
                found: t.found(),
            }),
        }
    }

    /// Names used in the expression with their locations, in order of appearance.
    pub fn names(&self) -> Vec<(&str, Location)> {
        fn walk<'a>(n: &'a Node, out: &mut Vec<(&'a str, Location)>) {
            match n {
                Node::Num(_) => {}
                Node::Name { name, at } => out.push((name, *at)),
                Node::Neg { arg, .. } => walk(arg, out),
                Node::Sum { first, rest } => {
                    walk(first, out);
                    rest.iter().for_each(|(_, t, _)| walk(t, out));
                }
                Node::Product { first, rest } => {
                    walk(first, out);
                    rest.iter().for_each(|(_, t, _)| walk(t, out));
                }
                Node::Pow { base, exp, .. } => {
                    walk(base, out);
                    walk(exp, out);
                }
            }
        }
        let mut out = Vec::new();
        walk(&self.root, &mut out);
        out
    }
}

const OPERAND: &str = "a number, a name or '('";

struct Parser<'a> {
    toks: Vec<Token<'a>>,
    pos: usize,
    depth: usize,
}

impl<'a> Parser<'a> {
    fn peek(&self) -> Token<'a> {
        // The token list always ends with `End`, and `pos` never moves past it.
        self.toks[self.pos.min(self.toks.len() - 1)]
    }

    fn bump(&mut self) -> Token<'a> {
        let t = self.peek();
        if t.tok != Tok::End {
            self.pos += 1;
        }
        t
    }

    fn enter(&mut self, at: Location) -> Result<(), ExprError> {
        self.depth += 1;
        if self.depth > MAX_NESTING {
            return Err(ExprError::TooDeep {
                at,
                max: MAX_NESTING,
            });
        }
        Ok(())
    }

    fn sum(&mut self) -> Result<Node, ExprError> {
        let first = self.product()?;
        let mut rest = Vec::new();
        loop {
            let t = self.peek();
            let op = match t.tok {
                Tok::Plus => AddOp::Add,
                Tok::Minus => AddOp::Sub,
                _ => break,
            };
            self.bump();
            rest.push((op, self.product()?, t.at));
        }
        Ok(if rest.is_empty() {
            first
        } else {
            Node::Sum {
                first: Box::new(first),
                rest,
            }
        })
    }

    fn product(&mut self) -> Result<Node, ExprError> {
        let first = self.unary()?;
        let mut rest = Vec::new();
        loop {
            let t = self.peek();
            let op = match t.tok {
                Tok::Star => MulOp::Mul,
                Tok::Slash => MulOp::Div,
                _ => break,
            };
            self.bump();
            rest.push((op, self.unary()?, t.at));
        }
        Ok(if rest.is_empty() {
            first
        } else {
            Node::Product {
                first: Box::new(first),
                rest,
            }
        })
    }

    /// Leading signs; `then` parses what follows the signs.
    fn signed(
        &mut self,
        then: fn(&mut Self) -> Result<Node, ExprError>,
    ) -> Result<Node, ExprError> {
        let t = self.peek();
        match t.tok {
            Tok::Plus | Tok::Minus => {
                self.bump();
                self.enter(t.at)?;
                let arg = self.signed(then)?;
                self.depth -= 1;
                Ok(if t.tok == Tok::Minus {
                    Node::Neg {
                        arg: Box::new(arg),
                        at: t.at,
                    }
                } else {
                    arg
                })
            }
            _ => then(self),
        }
    }

    fn unary(&mut self) -> Result<Node, ExprError> {
        self.signed(Self::power)
    }

    fn power(&mut self) -> Result<Node, ExprError> {
        let base = self.primary()?;
        let t = self.peek();
        if t.tok != Tok::Caret {
            return Ok(base);
        }
        self.bump();
        self.enter(t.at)?;
        // Signs are allowed in an exponent (`2^-2`); `^` recurses there: right-associative.
        let exp = self.signed(Self::power)?;
        self.depth -= 1;
        Ok(Node::Pow {
            base: Box::new(base),
            exp: Box::new(exp),
            at: t.at,
        })
    }

    fn primary(&mut self) -> Result<Node, ExprError> {
        let t = self.bump();
        match t.tok {
            Tok::Num(v) => Ok(Node::Num(v)),
            Tok::Name => {
                if self.peek().tok == Tok::LParen {
                    return Err(ExprError::FunctionCall {
                        at: t.at,
                        name: t.text.to_string(),
                    });
                }
                Ok(Node::Name {
                    name: t.text.to_string(),
                    at: t.at,
                })
            }
            Tok::LParen => {
                self.enter(t.at)?;
                let inner = self.sum()?;
                self.depth -= 1;
                let close = self.peek();
                match close.tok {
                    Tok::RParen => {
                        self.bump();
                        Ok(inner)
                    }
                    Tok::End => Err(ExprError::UnclosedParen { opened: t.at }),
                    _ => Err(ExprError::Expected {
                        at: close.at,
                        expected: "an operator or ')'",
                        found: close.found(),
                    }),
                }
            }
            _ => Err(ExprError::Expected {
                at: t.at,
                expected: OPERAND,
                found: t.found(),
            }),
        }
    }
}

fn is_name(s: &str) -> bool {
    let mut c = s.bytes();
    matches!(c.next(), Some(b) if b.is_ascii_alphabetic() || b == b'_')
        && c.all(|b| b.is_ascii_alphanumeric() || b == b'_')
}

// ---------------------------------------------------------------------------------------
// Tape
// ---------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq)]
enum Operand {
    Const(f64),
    Var(usize),
    /// Result of tape instruction `i`.
    Slot(usize),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Op {
    Add(Operand, Operand),
    Sub(Operand, Operand),
    Mul(Operand, Operand),
    Div(Operand, Operand),
    Neg(Operand),
    Powi(Operand, i32),
    Powf(Operand, f64),
    Pow(Operand, Operand),
}

impl Op {
    fn symbol(&self) -> char {
        match self {
            Op::Add(..) => '+',
            Op::Sub(..) | Op::Neg(..) => '-',
            Op::Mul(..) => '*',
            Op::Div(..) => '/',
            Op::Powi(..) | Op::Powf(..) | Op::Pow(..) => '^',
        }
    }

    fn operands(&self) -> [Option<Operand>; 2] {
        match *self {
            Op::Add(a, b) | Op::Sub(a, b) | Op::Mul(a, b) | Op::Div(a, b) | Op::Pow(a, b) => {
                [Some(a), Some(b)]
            }
            Op::Neg(a) | Op::Powi(a, _) | Op::Powf(a, _) => [Some(a), None],
        }
    }

    fn map(self, f: impl Fn(Operand) -> Operand) -> Op {
        match self {
            Op::Add(a, b) => Op::Add(f(a), f(b)),
            Op::Sub(a, b) => Op::Sub(f(a), f(b)),
            Op::Mul(a, b) => Op::Mul(f(a), f(b)),
            Op::Div(a, b) => Op::Div(f(a), f(b)),
            Op::Pow(a, b) => Op::Pow(f(a), f(b)),
            Op::Neg(a) => Op::Neg(f(a)),
            Op::Powi(a, n) => Op::Powi(f(a), n),
            Op::Powf(a, p) => Op::Powf(f(a), p),
        }
    }

    /// The same arithmetic as [`CompiledExpr`] evaluation, so folding changes nothing.
    fn apply<T: DualNum<f64>>(&self, get: impl Fn(Operand) -> T) -> T {
        match *self {
            Op::Add(a, b) => get(a) + get(b),
            Op::Sub(a, b) => get(a) - get(b),
            Op::Mul(a, b) => get(a) * get(b),
            Op::Div(a, b) => get(a) / get(b),
            Op::Neg(a) => -get(a),
            Op::Powi(a, n) => get(a).powi(n),
            Op::Powf(a, p) => get(a).powf(p),
            Op::Pow(a, b) => get(a).powd(get(b)),
        }
    }
}

/// Where an instruction came from, for evaluation errors.
#[derive(Debug, Clone, PartialEq)]
struct Site {
    definition: Option<Arc<str>>,
    at: Location,
}

#[derive(Debug, Clone, PartialEq)]
struct Instr {
    op: Op,
    site: Site,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Symbol {
    Variable(usize),
    Definition(usize),
}

struct Emitter<'a> {
    table: &'a SymbolTable,
    tape: &'a mut Vec<Instr>,
    definition: Option<Arc<str>>,
}

impl Emitter<'_> {
    /// Appends `op` to the tape, or folds it when all operands are constants.
    fn push(&mut self, op: Op, at: Location) -> Result<Operand, ExprError> {
        if op
            .operands()
            .iter()
            .flatten()
            .all(|o| matches!(o, Operand::Const(_)))
        {
            let value: f64 = op.apply(|o| match o {
                Operand::Const(c) => c,
                _ => f64::NAN,
            });
            if !value.is_finite() {
                return Err(ExprError::NonFiniteConstant { at, value });
            }
            return Ok(Operand::Const(value));
        }
        self.tape.push(Instr {
            op,
            site: Site {
                definition: self.definition.clone(),
                at,
            },
        });
        Ok(Operand::Slot(self.tape.len() - 1))
    }

    fn emit(&mut self, node: &Node) -> Result<Operand, ExprError> {
        match node {
            Node::Num(v) => Ok(Operand::Const(*v)),
            Node::Name { name, at } => {
                match self.table.symbols.get(name.as_str()) {
                    Some(Symbol::Variable(i)) => Ok(Operand::Var(*i)),
                    Some(Symbol::Definition(j)) => Ok(self.table.def_values[*j]
                        .expect("definitions are emitted in dependency order")),
                    None => Err(self.table.undefined(name, *at)),
                }
            }
            Node::Neg { arg, at } => {
                let a = self.emit(arg)?;
                self.push(Op::Neg(a), *at)
            }
            Node::Sum { first, rest } => {
                let mut acc = self.emit(first)?;
                for (op, term, at) in rest {
                    let t = self.emit(term)?;
                    let op = match op {
                        AddOp::Add => Op::Add(acc, t),
                        AddOp::Sub => Op::Sub(acc, t),
                    };
                    acc = self.push(op, *at)?;
                }
                Ok(acc)
            }
            Node::Product { first, rest } => {
                let mut acc = self.emit(first)?;
                for (op, factor, at) in rest {
                    let f = self.emit(factor)?;
                    let op = match op {
                        MulOp::Mul => Op::Mul(acc, f),
                        MulOp::Div => {
                            if f == Operand::Const(0.0) {
                                return Err(ExprError::DivisionByZero { at: *at });
                            }
                            Op::Div(acc, f)
                        }
                    };
                    acc = self.push(op, *at)?;
                }
                Ok(acc)
            }
            Node::Pow { base, exp, at } => {
                let b = self.emit(base)?;
                let e = self.emit(exp)?;
                let op = match e {
                    Operand::Const(c) if c.fract() == 0.0 && c.abs() <= MAX_POWI as f64 => {
                        Op::Powi(b, c as i32)
                    }
                    Operand::Const(c) => Op::Powf(b, c),
                    _ => Op::Pow(b, e),
                };
                self.push(op, *at)
            }
        }
    }
}

/// Keeps only the instructions `result` needs, renumbered, preserving order.
fn prune(tape: Vec<Instr>, result: Operand) -> (Vec<Instr>, Operand) {
    let mut live = vec![false; tape.len()];
    if let Operand::Slot(i) = result {
        live[i] = true;
    }
    for i in (0..tape.len()).rev() {
        if live[i] {
            for o in tape[i].op.operands().into_iter().flatten() {
                if let Operand::Slot(j) = o {
                    live[j] = true;
                }
            }
        }
    }
    let mut remap = vec![0; tape.len()];
    let mut out = Vec::new();
    for (i, instr) in tape.into_iter().enumerate() {
        if live[i] {
            remap[i] = out.len();
            let op = instr.op.map(|o| match o {
                Operand::Slot(j) => Operand::Slot(remap[j]),
                o => o,
            });
            out.push(Instr { op, ..instr });
        }
    }
    let result = match result {
        Operand::Slot(i) => Operand::Slot(remap[i]),
        o => o,
    };
    (out, result)
}

fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diag = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let next = (diag + usize::from(ca != *cb))
                .min(row[j] + 1)
                .min(row[j + 1] + 1);
            diag = row[j + 1];
            row[j + 1] = next;
        }
    }
    row[b.len()]
}

// ---------------------------------------------------------------------------------------
// Symbol table
// ---------------------------------------------------------------------------------------

/// Variables and named definitions that expressions may refer to.
///
/// Definitions may refer to variables and to other definitions, in any order; they are
/// all parsed and checked when the table is built (syntax, undefined names, cycles), and
/// compiled once into a shared tape from which each [`CompiledExpr`] takes what it uses.
#[derive(Debug, Clone)]
pub struct SymbolTable {
    variables: Arc<[String]>,
    definition_names: Vec<Arc<str>>,
    symbols: HashMap<String, Symbol>,
    tape: Vec<Instr>,
    def_values: Vec<Option<Operand>>,
}

impl SymbolTable {
    /// Builds the table. `variables[i]` is the value slot `i` of every evaluation;
    /// `definitions` are `(name, text)` pairs, in any order.
    pub fn new(variables: &[String], definitions: &[(String, String)]) -> Result<Self, ExprError> {
        let mut symbols = HashMap::new();
        for (i, v) in variables.iter().enumerate() {
            if !is_name(v) {
                return Err(ExprError::InvalidName {
                    what: "variable",
                    name: v.clone(),
                });
            }
            if symbols.insert(v.clone(), Symbol::Variable(i)).is_some() {
                return Err(ExprError::DuplicateVariable { name: v.clone() });
            }
        }
        for (j, (name, _)) in definitions.iter().enumerate() {
            if !is_name(name) {
                return Err(ExprError::InvalidName {
                    what: "definition",
                    name: name.clone(),
                });
            }
            match symbols.insert(name.clone(), Symbol::Definition(j)) {
                Some(Symbol::Variable(_)) => {
                    return Err(ExprError::DefinitionShadowsVariable { name: name.clone() })
                }
                Some(Symbol::Definition(_)) => {
                    return Err(ExprError::DuplicateDefinition { name: name.clone() })
                }
                None => {}
            }
        }
        let mut table = SymbolTable {
            variables: variables.into(),
            definition_names: definitions.iter().map(|(n, _)| n.as_str().into()).collect(),
            symbols,
            tape: Vec::new(),
            def_values: vec![None; definitions.len()],
        };

        let mut parsed = Vec::with_capacity(definitions.len());
        for (name, text) in definitions {
            parsed.push(Expr::parse(text).map_err(|e| e.in_definition(name))?);
        }
        // References between definitions, checking every name before looking for cycles.
        let mut edges: Vec<Vec<(usize, Location)>> = vec![Vec::new(); definitions.len()];
        for (j, expr) in parsed.iter().enumerate() {
            for (name, at) in expr.names() {
                match table.symbols.get(name) {
                    Some(Symbol::Definition(k)) => edges[j].push((*k, at)),
                    Some(Symbol::Variable(_)) => {}
                    None => return Err(table.undefined(name, at).in_definition(&definitions[j].0)),
                }
            }
        }
        let order = table.dependency_order(&edges)?;
        let mut tape = Vec::new();
        for j in order {
            let name = table.definition_names[j].clone();
            let mut em = Emitter {
                table: &table,
                tape: &mut tape,
                definition: Some(name.clone()),
            };
            let value = em
                .emit(&parsed[j].root)
                .map_err(|e| e.in_definition(&name))?;
            table.def_values[j] = Some(value);
        }
        table.tape = tape;
        Ok(table)
    }

    /// Definitions in an order where each comes after those it uses (iterative DFS,
    /// so a long chain of definitions cannot overflow the stack).
    fn dependency_order(&self, edges: &[Vec<(usize, Location)>]) -> Result<Vec<usize>, ExprError> {
        #[derive(Clone, Copy, PartialEq)]
        enum State {
            New,
            Open,
            Done,
        }
        let mut state = vec![State::New; edges.len()];
        let mut order = Vec::with_capacity(edges.len());
        for root in 0..edges.len() {
            if state[root] != State::New {
                continue;
            }
            state[root] = State::Open;
            let mut stack: Vec<(usize, usize)> = vec![(root, 0)];
            while let Some(top) = stack.last_mut() {
                let (v, k) = *top;
                if k == edges[v].len() {
                    state[v] = State::Done;
                    order.push(v);
                    stack.pop();
                    continue;
                }
                top.1 += 1;
                let (w, _) = edges[v][k];
                match state[w] {
                    State::New => {
                        state[w] = State::Open;
                        stack.push((w, 0));
                    }
                    State::Open => {
                        let pos = stack.iter().position(|&(u, _)| u == w).unwrap_or(0);
                        let mut cycle: Vec<String> = stack[pos..]
                            .iter()
                            .map(|&(u, _)| self.definition_names[u].to_string())
                            .collect();
                        cycle.push(self.definition_names[w].to_string());
                        // The edge being followed out of `w` (already advanced past it).
                        let (_, at) = edges[w][stack[pos].1 - 1];
                        let name = self.definition_names[w].clone();
                        return Err(ExprError::Cycle { cycle, at }.in_definition(&name));
                    }
                    State::Done => {}
                }
            }
        }
        Ok(order)
    }

    fn undefined(&self, name: &str, at: Location) -> ExprError {
        let valid: Vec<String> = self
            .variables
            .iter()
            .cloned()
            .chain(self.definition_names.iter().map(|d| d.to_string()))
            .collect();
        let lower = name.to_ascii_lowercase();
        let limit = (name.len() / 3).max(1);
        let distance: Vec<usize> = valid
            .iter()
            .map(|v| levenshtein(&lower, &v.to_ascii_lowercase()))
            .collect();
        // Ties are all offered: which of `t1`, `t2`, `tm` a mistyped `tq` meant is a guess.
        let best = distance.iter().copied().min().filter(|&d| d <= limit);
        let suggestions = valid
            .iter()
            .zip(&distance)
            .filter(|&(_, &d)| Some(d) == best)
            .map(|(v, _)| v.clone())
            .collect();
        ExprError::UndefinedName {
            at,
            name: name.to_string(),
            suggestions,
            valid,
        }
    }

    /// Parses `text` and compiles it against this table. Locations in errors are
    /// relative to `text`, except inside [`ExprError::InDefinition`].
    pub fn compile(&self, text: &str) -> Result<CompiledExpr, ExprError> {
        let expr = Expr::parse(text)?;
        self.compile_expr(&expr)
    }

    /// Compiles an already parsed expression.
    pub fn compile_expr(&self, expr: &Expr) -> Result<CompiledExpr, ExprError> {
        let mut tape = self.tape.clone();
        let mut em = Emitter {
            table: self,
            tape: &mut tape,
            definition: None,
        };
        let result = em.emit(&expr.root)?;
        let (tape, result) = prune(tape, result);
        let mut depends_on: Vec<usize> = tape
            .iter()
            .flat_map(|i| i.op.operands())
            .chain([Some(result)])
            .flatten()
            .filter_map(|o| match o {
                Operand::Var(i) => Some(i),
                _ => None,
            })
            .collect();
        depends_on.sort_unstable();
        depends_on.dedup();
        Ok(CompiledExpr {
            tape,
            result,
            variables: self.variables.clone(),
            depends_on,
        })
    }

    /// The variable names, in slot order.
    pub fn variables(&self) -> &[String] {
        &self.variables
    }

    /// The definition names, in the order given.
    pub fn definitions(&self) -> impl Iterator<Item = &str> {
        self.definition_names.iter().map(|d| &**d)
    }
}

// ---------------------------------------------------------------------------------------
// Compiled expressions
// ---------------------------------------------------------------------------------------

/// An expression with names resolved to variable slots, ready to evaluate.
///
/// Definitions it uses are evaluated once per evaluation, however often they appear.
#[derive(Debug, Clone, PartialEq)]
pub struct CompiledExpr {
    tape: Vec<Instr>,
    result: Operand,
    variables: Arc<[String]>,
    depends_on: Vec<usize>,
}

impl CompiledExpr {
    /// Value at `vars` (one value per variable of the table, in its order), in any
    /// dual-number type or `f64`; no checks for division by zero or overflow.
    ///
    /// # Panics
    /// If `vars.len()` differs from the number of variables.
    pub fn eval<T: DualNum<f64>>(&self, vars: &[T]) -> T {
        assert_eq!(
            vars.len(),
            self.variables.len(),
            "CompiledExpr::eval: wrong number of variable values"
        );
        match self.run::<T, false>(vars, &mut Vec::new()) {
            Ok(v) => v,
            Err(e) => unreachable!("unchecked evaluation cannot fail: {e}"),
        }
    }

    /// [`CompiledExpr::eval`] with checks: wrong number of values, a non-finite value
    /// of a variable used, division by zero, or any non-finite intermediate value (the
    /// error names the first operation that produced it).
    pub fn try_eval<T: DualNum<f64>>(&self, vars: &[T]) -> Result<T, EvalError> {
        self.check_vars(vars)?;
        self.run::<T, true>(vars, &mut Vec::new())
    }

    /// `f64` value, unchecked (may be inf or NaN). Panics like [`CompiledExpr::eval`].
    pub fn eval_f64(&self, vars: &[f64]) -> f64 {
        self.eval(vars)
    }

    /// `f64` value, or an error instead of inf/NaN.
    pub fn eval_checked(&self, vars: &[f64]) -> Result<f64, EvalError> {
        self.try_eval(vars)
    }

    /// Value and exact gradient (∂/∂ of every variable, zero for those not used).
    /// Panics like [`CompiledExpr::eval`]; no finiteness checks.
    pub fn gradient(&self, vars: &[f64]) -> (f64, Vec<f64>) {
        assert_eq!(
            vars.len(),
            self.variables.len(),
            "CompiledExpr::gradient: wrong number of variable values"
        );
        match self.gradient_impl::<false>(vars) {
            Ok(g) => g,
            Err(e) => unreachable!("unchecked evaluation cannot fail: {e}"),
        }
    }

    /// [`CompiledExpr::gradient`] with the checks of [`CompiledExpr::try_eval`], and a
    /// check that every derivative is finite.
    pub fn gradient_checked(&self, vars: &[f64]) -> Result<(f64, Vec<f64>), EvalError> {
        self.check_vars(vars)?;
        let (value, grad) = self.gradient_impl::<true>(vars)?;
        if let Some((index, &value)) = grad.iter().enumerate().find(|(_, g)| !g.is_finite()) {
            return Err(EvalError::NonFiniteDerivative {
                index,
                name: self.variables[index].clone(),
                value,
            });
        }
        Ok((value, grad))
    }

    fn gradient_impl<const CHECK: bool>(&self, vars: &[f64]) -> Result<(f64, Vec<f64>), EvalError> {
        let mut grad = vec![0.0; vars.len()];
        if self.depends_on.is_empty() {
            let value = self.run::<f64, CHECK>(vars, &mut Vec::new())?;
            return Ok((value, grad));
        }
        let mut duals: Vec<Dual64> = vars.iter().map(|&v| Dual64::from_re(v)).collect();
        let mut scratch = Vec::with_capacity(self.tape.len());
        let mut value = 0.0;
        for &k in &self.depends_on {
            duals[k].eps = 1.0;
            let r = self.run::<Dual64, CHECK>(&duals, &mut scratch)?;
            duals[k].eps = 0.0;
            value = r.re;
            grad[k] = r.eps;
        }
        Ok((value, grad))
    }

    fn check_vars<T: DualNum<f64>>(&self, vars: &[T]) -> Result<(), EvalError> {
        if vars.len() != self.variables.len() {
            return Err(EvalError::WrongVariableCount {
                expected: self.variables.len(),
                got: vars.len(),
            });
        }
        for &i in &self.depends_on {
            let value = vars[i].re();
            if !value.is_finite() {
                return Err(EvalError::NonFiniteVariable {
                    index: i,
                    name: self.variables[i].clone(),
                    value,
                });
            }
        }
        Ok(())
    }

    fn run<T: DualNum<f64>, const CHECK: bool>(
        &self,
        vars: &[T],
        slots: &mut Vec<T>,
    ) -> Result<T, EvalError> {
        slots.clear();
        for instr in &self.tape {
            let get = |o: Operand| match o {
                Operand::Const(c) => T::from(c),
                Operand::Var(i) => vars[i].clone(),
                Operand::Slot(i) => slots[i].clone(),
            };
            if CHECK {
                if let Op::Div(_, d) = instr.op {
                    if get(d).re() == 0.0 {
                        return Err(EvalError::DivisionByZero {
                            definition: instr.site.definition.as_deref().map(str::to_string),
                            at: instr.site.at,
                        });
                    }
                }
            }
            let v = instr.op.apply(get);
            if CHECK && !v.re().is_finite() {
                return Err(EvalError::NonFinite {
                    op: instr.op.symbol(),
                    definition: instr.site.definition.as_deref().map(str::to_string),
                    at: instr.site.at,
                    value: v.re(),
                });
            }
            slots.push(v);
        }
        Ok(match self.result {
            Operand::Const(c) => T::from(c),
            Operand::Var(i) => vars[i].clone(),
            Operand::Slot(i) => slots[i].clone(),
        })
    }

    /// Indices of the variables the expression uses, after expanding definitions,
    /// sorted. Structural: `0*w` still depends on `w`.
    pub fn depends_on(&self) -> Vec<usize> {
        self.depends_on.clone()
    }

    /// The value, if the expression uses no variables.
    pub fn constant_value(&self) -> Option<f64> {
        match self.result {
            Operand::Const(c) => Some(c),
            _ => None,
        }
    }

    /// Number of variable values an evaluation takes.
    pub fn n_variables(&self) -> usize {
        self.variables.len()
    }

    /// The variable names, in slot order.
    pub fn variables(&self) -> &[String] {
        &self.variables
    }
}

/// An operand of a [`TapeStep`]: a constant, variable slot `i`, or the result of step `i`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TapeOperand {
    Const(f64),
    Var(usize),
    Step(usize),
}

/// The operation of a [`TapeStep`], in the order the compiled tape evaluates it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TapeOp {
    Add(TapeOperand, TapeOperand),
    Sub(TapeOperand, TapeOperand),
    Mul(TapeOperand, TapeOperand),
    Div(TapeOperand, TapeOperand),
    Neg(TapeOperand),
    /// `x^n`, constant integer exponent
    Powi(TapeOperand, i32),
    /// `x^p`, constant non-integer exponent
    Powf(TapeOperand, f64),
    /// `x^y`, exponent that depends on variables
    Pow(TapeOperand, TapeOperand),
}

/// One instruction of a compiled expression, with where it was written: `definition` is
/// the definition whose text holds it (None: the compiled text itself), `at` the
/// location within that text. Constant sub-expressions are already folded.
#[derive(Debug, Clone, PartialEq)]
pub struct TapeStep {
    pub op: TapeOp,
    pub definition: Option<String>,
    pub at: Location,
}

fn public_operand(o: Operand) -> TapeOperand {
    match o {
        Operand::Const(c) => TapeOperand::Const(c),
        Operand::Var(i) => TapeOperand::Var(i),
        Operand::Slot(i) => TapeOperand::Step(i),
    }
}

impl CompiledExpr {
    /// The tape as data, for algebra on the expression other than evaluation (the exact
    /// LFT of `model::expr_lft` builds one realization per step). Each step's operands
    /// refer only to earlier steps.
    pub fn steps(&self) -> Vec<TapeStep> {
        self.tape
            .iter()
            .map(|i| {
                let o = public_operand;
                let op = match i.op {
                    Op::Add(a, b) => TapeOp::Add(o(a), o(b)),
                    Op::Sub(a, b) => TapeOp::Sub(o(a), o(b)),
                    Op::Mul(a, b) => TapeOp::Mul(o(a), o(b)),
                    Op::Div(a, b) => TapeOp::Div(o(a), o(b)),
                    Op::Neg(a) => TapeOp::Neg(o(a)),
                    Op::Powi(a, n) => TapeOp::Powi(o(a), n),
                    Op::Powf(a, p) => TapeOp::Powf(o(a), p),
                    Op::Pow(a, b) => TapeOp::Pow(o(a), o(b)),
                };
                TapeStep {
                    op,
                    definition: i.site.definition.as_deref().map(str::to_string),
                    at: i.site.at,
                }
            })
            .collect()
    }

    /// What the expression's value is: a constant, a variable, or the result of a step.
    pub fn result_operand(&self) -> TapeOperand {
        public_operand(self.result)
    }
}

/// Text for `x` that parses back to exactly `x`, parenthesized when negative so it can
/// be spliced anywhere (`-3^2` would be `-(3^2)`); `None` for inf/NaN.
pub fn format_literal(x: f64) -> Option<String> {
    if !x.is_finite() {
        return None;
    }
    // `{:?}` prints the shortest text that round-trips, with an exponent when long.
    let s = format!("{x:?}");
    Some(if x.is_sign_negative() {
        format!("({s})")
    } else {
        s
    })
}

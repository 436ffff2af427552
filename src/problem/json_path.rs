//! Byte offsets of values inside a JSON text, by path (`matrices[2].re[3]`), so that errors
//! found after parsing (a row of the wrong length, a NaN) can still name the line and
//! column. serde_json keeps no spans; this scanner walks the text once along the path.

/// One step of a path into a JSON document.
#[derive(Debug, Clone, PartialEq)]
pub enum JsonStep<'a> {
    Key(&'a str),
    Index(usize),
}

/// Offset of the value at `path`, or of the deepest enclosing value found.
pub fn locate(text: &str, path: &[JsonStep<'_>]) -> usize {
    let b = text.as_bytes();
    let mut pos = skip_ws(b, 0);
    for step in path {
        match find_child(b, pos, step) {
            Some(p) => pos = p,
            None => break,
        }
    }
    pos
}

fn skip_ws(b: &[u8], mut i: usize) -> usize {
    while i < b.len() && b[i].is_ascii_whitespace() {
        i += 1;
    }
    i
}

/// End (exclusive) of the string starting at `i` (which holds '"').
fn skip_string(b: &[u8], mut i: usize) -> Option<usize> {
    i += 1;
    while i < b.len() {
        match b[i] {
            b'\\' => i += 2,
            b'"' => return Some(i + 1),
            _ => i += 1,
        }
    }
    None
}

/// End (exclusive) of the value starting at `i`.
fn skip_value(b: &[u8], i: usize) -> Option<usize> {
    let i = skip_ws(b, i);
    match *b.get(i)? {
        b'"' => skip_string(b, i),
        b'{' | b'[' => {
            let mut depth = 0usize;
            let mut j = i;
            while j < b.len() {
                match b[j] {
                    b'"' => {
                        j = skip_string(b, j)?;
                        continue;
                    }
                    b'{' | b'[' => depth += 1,
                    b'}' | b']' => {
                        depth -= 1;
                        if depth == 0 {
                            return Some(j + 1);
                        }
                    }
                    _ => {}
                }
                j += 1;
            }
            None
        }
        _ => {
            let mut j = i;
            while j < b.len() && !matches!(b[j], b',' | b'}' | b']') && !b[j].is_ascii_whitespace()
            {
                j += 1;
            }
            Some(j)
        }
    }
}

fn find_child(b: &[u8], pos: usize, step: &JsonStep<'_>) -> Option<usize> {
    let pos = skip_ws(b, pos);
    match (step, b.get(pos)?) {
        (JsonStep::Key(key), b'{') => {
            let mut i = pos + 1;
            loop {
                i = skip_ws(b, i);
                if *b.get(i)? != b'"' {
                    return None;
                }
                let end = skip_string(b, i)?;
                let name = std::str::from_utf8(&b[i + 1..end - 1]).ok()?;
                i = skip_ws(b, end);
                if *b.get(i)? != b':' {
                    return None;
                }
                let value = skip_ws(b, i + 1);
                if name == *key {
                    return Some(value);
                }
                i = skip_ws(b, skip_value(b, value)?);
                if *b.get(i)? != b',' {
                    return None;
                }
                i += 1;
            }
        }
        (JsonStep::Index(k), b'[') => {
            let mut i = pos + 1;
            let mut n = 0;
            loop {
                let value = skip_ws(b, i);
                if *b.get(value)? == b']' {
                    return None;
                }
                if n == *k {
                    return Some(value);
                }
                i = skip_ws(b, skip_value(b, value)?);
                if *b.get(i)? != b',' {
                    return None;
                }
                i += 1;
                n += 1;
            }
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_nested_values() {
        let t = r#"{ "a": [1, {"b": "x]"}, [3, 4]], "c": {"d": 5} }"#;
        assert_eq!(
            &t[locate(t, &[JsonStep::Key("c"), JsonStep::Key("d")])..][..1],
            "5"
        );
        assert_eq!(
            &t[locate(
                t,
                &[JsonStep::Key("a"), JsonStep::Index(2), JsonStep::Index(1)]
            )..][..1],
            "4"
        );
        assert_eq!(
            &t[locate(
                t,
                &[JsonStep::Key("a"), JsonStep::Index(1), JsonStep::Key("b")]
            )..][..4],
            "\"x]\""
        );
        // a missing step stops at the deepest value found
        assert_eq!(
            &t[locate(t, &[JsonStep::Key("a"), JsonStep::Index(9)])..][..1],
            "["
        );
    }
}

//! The hand-spec TOML parser never panics and fails only with a `ConfigError`-class error
//! (`Toml`, `Config`, `UnknownName`): on arbitrary text and on mutated preset specs. A
//! syntax or schema error names its line and column; a validation error names its field.

use deltahands_core::{preset, Error, Hand, PRESETS};
use proptest::prelude::*;

fn check(text: &str) -> Result<(), TestCaseError> {
    match Hand::from_toml(text) {
        Ok(_) => {}
        Err(Error::Toml(m)) => {
            prop_assert!(
                m.contains("line") && m.contains("column"),
                "a TOML error without line and column: {m}"
            );
        }
        Err(Error::Config(problems)) => {
            prop_assert!(!problems.is_empty());
            for p in &problems {
                prop_assert!(!p.field.is_empty(), "a problem without its field: {p:?}");
            }
        }
        Err(Error::UnknownName { .. }) => {}
        Err(other) => prop_assert!(false, "unexpected error class: {other:?}"),
    }
    Ok(())
}

/// One edit of a document: delete a span, duplicate a line, insert a token, or replace
/// a number with another (huge, negative, NaN, a string).
#[derive(Debug, Clone)]
enum Mutation {
    Delete(usize, usize),
    DuplicateLine(usize),
    Insert(usize, &'static str),
    Number(usize, &'static str),
}

const TOKENS: [&str; 12] = [
    "=",
    "[",
    "]",
    "\"",
    "\n",
    "[[fingers]]\n",
    "x = 1\n",
    "{",
    ",",
    "#",
    "nan",
    "'",
];
const NUMBERS: [&str; 10] = [
    "0",
    "-1",
    "1e308",
    "-0.0",
    "nan",
    "inf",
    "\"7\"",
    "true",
    "[]",
    "99999999999999999999",
];

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), 1usize..40).prop_map(|(a, n)| Mutation::Delete(a, n)),
        any::<usize>().prop_map(Mutation::DuplicateLine),
        (any::<usize>(), 0..TOKENS.len()).prop_map(|(a, t)| Mutation::Insert(a, TOKENS[t])),
        (any::<usize>(), 0..NUMBERS.len()).prop_map(|(a, t)| Mutation::Number(a, NUMBERS[t])),
    ]
}

fn boundary(s: &str, at: usize) -> usize {
    let mut i = at % (s.len() + 1);
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

fn apply(mut s: String, m: &Mutation) -> String {
    match *m {
        Mutation::Delete(a, n) => {
            let i = boundary(&s, a);
            let j = boundary(&s, i + n.min(s.len() - i));
            s.replace_range(i..j.max(i), "");
        }
        Mutation::DuplicateLine(a) => {
            let lines: Vec<&str> = s.lines().collect();
            if !lines.is_empty() {
                let k = a % lines.len();
                let mut out: Vec<&str> = lines.clone();
                out.insert(k, lines[k]);
                s = out.join("\n");
            }
        }
        Mutation::Insert(a, t) => {
            let i = boundary(&s, a);
            s.insert_str(i, t);
        }
        Mutation::Number(a, t) => {
            // The a-th number in the text (mod their count) becomes `t`.
            let spans: Vec<(usize, usize)> = {
                let b = s.as_bytes();
                let mut v = Vec::new();
                let mut i = 0;
                while i < b.len() {
                    if b[i].is_ascii_digit() {
                        let j = (i..b.len())
                            .find(|&j| {
                                !(b[j].is_ascii_digit()
                                    || b[j] == b'.'
                                    || b[j] == b'e'
                                    || b[j] == b'-')
                            })
                            .unwrap_or(b.len());
                        v.push((i, j));
                        i = j;
                    } else {
                        i += 1;
                    }
                }
                v
            };
            if !spans.is_empty() {
                let (i, j) = spans[a % spans.len()];
                s.replace_range(i..j, t);
            }
        }
    }
    s
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_text_is_an_error_not_a_panic(text in any::<String>()) {
        check(&text)?;
    }

    #[test]
    fn toml_like_text_is_an_error_not_a_panic(text in "([a-z_]{1,8} = [-0-9.e]{1,6}\n|\\[\\[?[a-z]{1,8}\\]\\]?\n|[\\[\\]=\"#,{} \n]){1,30}") {
        check(&text)?;
    }

    #[test]
    fn mutated_presets_are_errors_not_panics(p in 0..PRESETS.len(), edits in prop::collection::vec(mutation(), 1..4)) {
        let mut text = preset(PRESETS[p]).expect("a preset").to_toml();
        for m in &edits {
            text = apply(text, m);
        }
        check(&text)?;
    }
}

#[test]
fn errors_name_line_column_and_field() {
    let text = preset("paper-9").unwrap().to_toml();
    match Hand::from_toml(&format!("{text}\n[oops")) {
        Err(Error::Toml(m)) => assert!(m.contains("line") && m.contains("column"), "{m}"),
        other => panic!("expected a TOML error, got {other:?}"),
    }
    // A schema error (a string where a number goes) names its line and column too.
    let bad = text.replacen("stroke = 0.02", "stroke = \"long\"", 1);
    assert_ne!(bad, text, "the preset has a stroke line");
    match Hand::from_toml(&bad) {
        Err(Error::Toml(m)) => assert!(m.contains("line") && m.contains("stroke"), "{m}"),
        other => panic!("expected a TOML error, got {other:?}"),
    }
    // A validation error names its field.
    let neg = text.replacen("stroke = 0.02", "stroke = -0.02", 1);
    match Hand::from_toml(&neg) {
        Err(Error::Config(p)) => assert!(p.iter().any(|p| p.field.contains("stroke")), "{p:?}"),
        other => panic!("expected a config error, got {other:?}"),
    }
}

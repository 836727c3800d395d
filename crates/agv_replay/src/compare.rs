//! Bit-exact comparison of step states: the first field (as a JSON path)
//! whose value differs. Numbers are compared by their f64 bits, so a
//! difference in the last ulp is found.

use serde::Serialize;
use serde_json::Value;

/// The first differing field of two serialisable values, with both values
/// rendered; `None` when they are identical.
pub fn first_difference<T: Serialize>(
    logged: &T,
    replayed: &T,
) -> Option<(String, String, String)> {
    let a = serde_json::to_value(logged).ok()?;
    let b = serde_json::to_value(replayed).ok()?;
    diff(&a, &b, String::new())
}

fn same_number(a: &serde_json::Number, b: &serde_json::Number) -> bool {
    match (a.as_f64(), b.as_f64()) {
        (Some(x), Some(y)) => x.to_bits() == y.to_bits(),
        _ => a == b,
    }
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() { key.to_string() } else { format!("{path}.{key}") }
}

fn diff(a: &Value, b: &Value, path: String) -> Option<(String, String, String)> {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for (k, va) in x {
                match y.get(k) {
                    Some(vb) => {
                        if let Some(d) = diff(va, vb, join(&path, k)) {
                            return Some(d);
                        }
                    }
                    None => return Some((join(&path, k), va.to_string(), "(absent)".into())),
                }
            }
            y.keys()
                .find(|k| !x.contains_key(*k))
                .map(|k| (join(&path, k), "(absent)".into(), y[k].to_string()))
        }
        (Value::Array(x), Value::Array(y)) => {
            for (i, (va, vb)) in x.iter().zip(y).enumerate() {
                if let Some(d) = diff(va, vb, format!("{path}[{i}]")) {
                    return Some(d);
                }
            }
            (x.len() != y.len())
                .then(|| (format!("{path}.len()"), x.len().to_string(), y.len().to_string()))
        }
        (Value::Number(x), Value::Number(y)) if same_number(x, y) => None,
        _ if a == b => None,
        _ => Some((path, a.to_string(), b.to_string())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use agv_types::state::StepState;

    #[test]
    fn finds_the_first_field_to_the_last_bit() {
        let a = StepState::default();
        assert_eq!(first_difference(&a, &a.clone()), None);
        let mut b = a.clone();
        b.pose.y_m = f64::from_bits(0.0f64.to_bits() + 1);
        let (field, _, _) = first_difference(&a, &b).unwrap();
        assert_eq!(field, "pose.y_m");
        let mut c = a.clone();
        c.status = agv_types::state::Status::Finished;
        assert_eq!(first_difference(&a, &c).unwrap().0, "status.kind");
    }
}

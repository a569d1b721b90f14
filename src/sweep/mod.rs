//! Sweeps: a base spec and axes of values for any of its fields, expanded into one
//! job spec per point of the axes' product, and the table of the points' results.
//! Plain data: the service stores and runs the points, `granflow sweep` runs them on
//! one machine; both read this module's table.

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use crate::bounds::{path_error, MAX_AXES, MAX_COLUMNS};
pub use crate::bounds::{MAX_ERRORS, MAX_POINTS};
use crate::spec::{FieldError, ParseError};

/// The table's columns when none are asked for: summary fields by their path.
pub const DEFAULT_COLUMNS: &[&str] =
    &["wall_seconds", "collisions", "q6.final", "stress.top.mean", "stress.top.std", "stress.top.best_fit"];

/// What a user submits: `{"base": <job spec>, "axes": {"<field path>": <axis>, …}}`.
/// An axis is a list of values, `{"range": [a, b], "points": n}`,
/// `{"log": [a, b], "points": n}` or `{"count": n}` (n integers from the base's
/// value, e.g. seeds).
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    pub base: Value,
    pub axes: Map<String, Value>,
}

/// One axis: a field and the values it takes.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    pub path: String,
    pub values: Vec<Value>,
}

/// One point of a sweep: its number (in the product's order, the last axis
/// fastest), its axes' values and its job spec.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    pub index: usize,
    pub values: Vec<Value>,
    pub spec: Value,
}

impl SweepSpec {
    /// The axes, in the order of their paths (a JSON object's keys are sorted).
    pub fn axes(&self) -> Result<Vec<Axis>, Vec<FieldError>> {
        if self.axes.len() > MAX_AXES {
            let allowed = format!("at most {MAX_AXES} axes");
            return Err(vec![FieldError { path: "axes".into(), value: self.axes.len().into(), allowed }]);
        }
        let mut axes = Vec::new();
        let mut errors = Vec::new();
        for (path, axis) in &self.axes {
            // a path past the bounds is named by its start, and its value not echoed
            if let Some(allowed) = path_error(path) {
                errors.push(FieldError { path: format!("axes.{}", shortened(path)), value: Value::Null, allowed });
                continue;
            }
            match axis_values(&self.base, path, axis) {
                Ok(values) => axes.push(Axis { path: path.clone(), values }),
                Err(allowed) => errors.push(FieldError { path: format!("axes.{path}"), value: axis.clone(), allowed }),
            }
        }
        if self.axes.is_empty() {
            errors.push(FieldError {
                path: "axes".into(),
                value: Value::Object(Map::new()),
                allowed: "at least one axis".into(),
            });
        }
        if errors.is_empty() {
            Ok(axes)
        } else {
            Err(errors)
        }
    }

    /// Every point, or every error of the axes and of where they are set.
    pub fn points(&self) -> Result<(Vec<Axis>, Vec<Point>), Vec<FieldError>> {
        if !self.base.is_object() {
            let allowed = "a job spec (a JSON object)".to_string();
            return Err(vec![FieldError { path: "base".into(), value: self.base.clone(), allowed }]);
        }
        let axes = self.axes()?;
        let count = axes.iter().try_fold(1usize, |n, a| n.checked_mul(a.values.len())).unwrap_or(usize::MAX);
        if count > MAX_POINTS {
            let allowed = format!("axes whose product has at most {MAX_POINTS} points");
            return Err(vec![FieldError { path: "axes".into(), value: count.into(), allowed }]);
        }
        let mut points = Vec::with_capacity(count);
        for index in 0..count {
            let mut rest = index;
            let mut values = vec![Value::Null; axes.len()];
            for (k, axis) in axes.iter().enumerate().rev() {
                values[k] = axis.values[rest % axis.values.len()].clone();
                rest /= axis.values.len();
            }
            let mut spec = self.base.clone();
            for (axis, value) in axes.iter().zip(&values) {
                set_path(&mut spec, &axis.path, value.clone()).map_err(|allowed| {
                    vec![FieldError { path: format!("axes.{}", axis.path), value: value.clone(), allowed }]
                })?;
            }
            points.push(Point { index, values, spec });
        }
        Ok((axes, points))
    }
}

impl Point {
    /// `material.friction = 0.41, run.seed = 2`: where a point lies, for messages.
    pub fn label(&self, axes: &[Axis]) -> String {
        axes.iter().zip(&self.values).map(|(a, v)| format!("{} = {v}", a.path)).collect::<Vec<_>>().join(", ")
    }
}

/// A point's spec that does not parse, as the error of its field: the value is the
/// point's own at the path where parsing stopped.
pub fn parse_error_at(point: &Point, e: ParseError) -> FieldError {
    let value = get_path(&point.spec, &e.path).cloned().unwrap_or(Value::Null);
    FieldError { path: e.path, value, allowed: e.message }
}

/// The errors of every point, each named by its point and where it lies, at most
/// `MAX_ERRORS` of them and a count of the rest.
pub fn point_errors(failed: Vec<(Point, Vec<FieldError>)>, axes: &[Axis]) -> Vec<FieldError> {
    let mut out = Vec::new();
    let mut unlisted = 0usize;
    for (point, errors) in failed {
        for e in errors {
            if out.len() == MAX_ERRORS {
                unlisted += 1;
                continue;
            }
            out.push(FieldError {
                path: format!("points[{}].{}", point.index, e.path),
                value: e.value,
                allowed: format!("{} (at {})", e.allowed, point.label(axes)),
            });
        }
    }
    if unlisted > 0 {
        out.push(FieldError {
            path: "points".into(),
            value: unlisted.into(),
            allowed: "more errors, not listed".into(),
        });
    }
    out
}

fn axis_values(base: &Value, path: &str, axis: &Value) -> Result<Vec<Value>, String> {
    const SHAPES: &str =
        "a list of values, {\"range\": [a, b], \"points\": n}, {\"log\": [a, b], \"points\": n} or {\"count\": n}";
    let points = |obj: &Map<String, Value>| -> Result<usize, String> {
        match obj.get("points").and_then(Value::as_u64) {
            Some(n) if (1..=MAX_POINTS as u64).contains(&n) => Ok(n as usize),
            _ => Err(format!("\"points\": a whole number in [1, {MAX_POINTS}]")),
        }
    };
    let ends = |v: &Value, positive: bool| -> Result<[f64; 2], String> {
        let ends = v.as_array().filter(|a| a.len() == 2).and_then(|a| Some([a[0].as_f64()?, a[1].as_f64()?]));
        match ends {
            Some([a, b]) if a.is_finite() && b.is_finite() && (!positive || (a > 0.0 && b > 0.0)) => Ok([a, b]),
            _ if positive => Err("\"log\": two numbers above 0, [from, to]".into()),
            _ => Err("\"range\": two finite numbers, [from, to]".into()),
        }
    };
    // n values from a to b, both included, evenly spaced by `along`
    let spaced = |[a, b]: [f64; 2], n: usize, along: fn(f64, f64, f64) -> f64| -> Vec<Value> {
        (0..n).map(|k| if n == 1 { a } else { along(a, b, k as f64 / (n - 1) as f64) }).map(Value::from).collect()
    };
    match axis {
        Value::Array(values) if !values.is_empty() && values.len() <= MAX_POINTS => Ok(values.clone()),
        Value::Array(_) => Err(format!("a list of 1 to {MAX_POINTS} values")),
        Value::Object(obj) if obj.len() == 2 && obj.contains_key("range") => {
            Ok(spaced(ends(&obj["range"], false)?, points(obj)?, |a, b, f| a + (b - a) * f))
        }
        Value::Object(obj) if obj.len() == 2 && obj.contains_key("log") => {
            Ok(spaced(ends(&obj["log"], true)?, points(obj)?, |a, b, f| a * (b / a).powf(f)))
        }
        Value::Object(obj) if obj.len() == 1 && obj.contains_key("count") => {
            let n = obj["count"].as_u64().filter(|n| (1..=MAX_POINTS as u64).contains(n));
            let n = n.ok_or_else(|| format!("\"count\": a whole number in [1, {MAX_POINTS}]"))?;
            let from = match get_path(base, path) {
                None => crate::spec::defaults::seed(),
                Some(v) => v.as_u64().ok_or("a count from a base value that is a whole number")?,
            };
            (0..n).map(|k| from.checked_add(k).map(Value::from).ok_or("a count that stays below 2^64".into())).collect()
        }
        _ => Err(SHAPES.into()),
    }
}

/// A path as an error names it: its first 40 characters, and … where it goes on.
fn shortened(path: &str) -> String {
    match path.char_indices().nth(40) {
        Some((cut, _)) => format!("{}…", &path[..cut]),
        None => path.to_string(),
    }
}

/// Sets the field at a dotted path, making the objects on the way that are missing.
fn set_path(spec: &mut Value, path: &str, value: Value) -> Result<(), String> {
    let mut here = spec;
    let keys: Vec<&str> = path.split('.').collect();
    for (depth, key) in keys.iter().enumerate() {
        let Value::Object(obj) = here else {
            return Err(format!("a path through objects: {} is not one", keys[..depth].join(".")));
        };
        if depth + 1 == keys.len() {
            obj.insert((*key).to_string(), value);
            return Ok(());
        }
        here = obj.entry(*key).or_insert_with(|| Value::Object(Map::new()));
    }
    Ok(())
}

/// The value at a dotted path, if there is one.
pub fn get_path<'a>(value: &'a Value, path: &str) -> Option<&'a Value> {
    path.split('.').try_fold(value, |v, key| v.get(key))
}

/// How one point of a sweep stands: its job, the job's status, and its summary
/// once finished.
#[derive(Clone, Debug, PartialEq)]
pub struct PointResult {
    pub index: usize,
    pub job: String,
    pub status: String,
    pub summary: Option<Value>,
}

/// A sweep's table: one row per point with its axes' values and the summary fields
/// asked for (null where a point has no summary or the summary no such field).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Table {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<Value>>,
}

impl Table {
    pub fn new(axes: &[Axis], points: &[Point], results: &[PointResult], fields: &[String]) -> Table {
        let mut columns: Vec<String> = ["point", "job", "status"].map(String::from).to_vec();
        columns.extend(axes.iter().map(|a| a.path.clone()));
        columns.extend(fields.iter().cloned());
        let rows = results
            .iter()
            .map(|r| {
                let mut row = vec![Value::from(r.index), Value::from(r.job.clone()), Value::from(r.status.clone())];
                let values = points.get(r.index).map(|p| p.values.clone()).unwrap_or_default();
                row.extend((0..axes.len()).map(|k| values.get(k).cloned().unwrap_or(Value::Null)));
                row.extend(fields.iter().map(|f| {
                    r.summary
                        .as_ref()
                        .and_then(|s| get_path(s, f))
                        .filter(|v| !v.is_object())
                        .cloned()
                        .unwrap_or(Value::Null)
                }));
                row
            })
            .collect();
        Table { columns, rows }
    }

    /// The table as CSV: numbers as written, text quoted where it must be, null empty.
    pub fn csv(&self) -> String {
        let cell = |v: &Value| match v {
            Value::Null => String::new(),
            Value::String(s) if s.contains([',', '"', '\n']) => format!("\"{}\"", s.replace('"', "\"\"")),
            Value::String(s) => s.clone(),
            other => other.to_string(),
        };
        let mut out = self.columns.iter().map(|c| cell(&Value::from(c.clone()))).collect::<Vec<_>>().join(",");
        out.push('\n');
        for row in &self.rows {
            out.push_str(&row.iter().map(cell).collect::<Vec<_>>().join(","));
            out.push('\n');
        }
        out
    }
}

/// The columns a user asks for (`q6.final,stress.top.mean`), or the defaults; at
/// most `MAX_COLUMNS`, each a path within the bounds.
pub fn columns(asked: Option<&str>) -> Result<Vec<String>, FieldError> {
    checked_columns(asked.unwrap_or_default().split(',').map(String::from))
}

/// Columns given one by one (gRPC), checked as `columns` checks them: blank names
/// are skipped, and none given are the defaults.
pub fn checked_columns(asked: impl IntoIterator<Item = String>) -> Result<Vec<String>, FieldError> {
    let mut columns = Vec::new();
    let named = asked.into_iter().map(|c| c.trim().to_string()).filter(|c| !c.is_empty());
    for (k, column) in named.enumerate() {
        if k == MAX_COLUMNS {
            let allowed = format!("at most {MAX_COLUMNS} columns");
            return Err(FieldError { path: "columns".into(), value: Value::Null, allowed });
        }
        if let Some(allowed) = path_error(&column) {
            return Err(FieldError { path: format!("columns[{k}]"), value: shortened(&column).into(), allowed });
        }
        columns.push(column);
    }
    if columns.is_empty() {
        return Ok(DEFAULT_COLUMNS.iter().map(|c| c.to_string()).collect());
    }
    Ok(columns)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn sweep(axes: Value) -> SweepSpec {
        serde_json::from_value(json!({"base": {"scene": {"kind": "couette"}, "run": {"seed": 5}}, "axes": axes}))
            .unwrap()
    }

    /// The product runs the last axis fastest, sets each value at its path, and
    /// makes the objects on the way.
    #[test]
    fn points_are_the_product_of_the_axes() {
        let s = sweep(json!({"material.friction": [0, 0.41], "scene.shear_rate": {"log": [0.25, 16], "points": 4}}));
        let (axes, points) = s.points().unwrap();
        assert_eq!(axes.iter().map(|a| a.path.as_str()).collect::<Vec<_>>(), ["material.friction", "scene.shear_rate"]);
        assert_eq!(points.len(), 8);
        let rates: Vec<f64> = axes[1].values.iter().map(|v| v.as_f64().unwrap()).collect();
        for (rate, want) in rates.iter().zip([0.25, 1.0, 4.0, 16.0]) {
            assert!((rate / want - 1.0).abs() < 1e-15, "{rates:?}");
        }
        assert_eq!(points[5].values, vec![json!(0.41), axes[1].values[1].clone()]);
        assert_eq!(points[5].spec["material"]["friction"], json!(0.41));
        assert_eq!(points[5].spec["scene"]["shear_rate"], axes[1].values[1]);
        assert_eq!(points[5].spec["scene"]["kind"], json!("couette"));
        assert_eq!(points[5].label(&axes), format!("material.friction = 0.41, scene.shear_rate = {}", rates[1]));
    }

    /// A linear range includes both ends; a count goes on from the base's value (or
    /// the default seed where the base has none).
    #[test]
    fn ranges_and_counts() {
        let s = sweep(json!({"run.seed": {"count": 3}, "scene.solid_fraction": {"range": [0.5, 0.6], "points": 3}}));
        let axes = s.axes().unwrap();
        assert_eq!(axes[0].values, vec![json!(5), json!(6), json!(7)]);
        let phi: Vec<f64> = axes[1].values.iter().map(|v| v.as_f64().unwrap()).collect();
        assert_eq!(phi, [0.5, 0.55, 0.6]);
        let unseeded: SweepSpec =
            serde_json::from_value(json!({"base": {}, "axes": {"run.seed": {"count": 2}}})).unwrap();
        assert_eq!(unseeded.axes().unwrap()[0].values, vec![json!(1), json!(2)]);
    }

    /// Every bad axis is named, with what it may be; so is a path through a
    /// value that is not an object, and a product too large.
    #[test]
    fn bad_axes_are_each_named() {
        let s = sweep(json!({
            "a": [], "b": {"log": [0, 1], "points": 3}, "c": {"range": [1, 2]}, "d": {"count": 0}, "e..f": [1], "g": 3
        }));
        let errors = s.axes().unwrap_err();
        let paths: Vec<&str> = errors.iter().map(|e| e.path.as_str()).collect();
        assert_eq!(paths, ["axes.a", "axes.b", "axes.c", "axes.d", "axes.e..f", "axes.g"]);
        assert!(errors[1].allowed.contains("above 0"), "{}", errors[1].allowed);
        let through = sweep(json!({"scene.kind.x": [1]})).points().unwrap_err();
        assert_eq!(through[0].path, "axes.scene.kind.x");
        assert!(through[0].allowed.contains("scene.kind is not one"), "{}", through[0].allowed);
        let many = sweep(json!({"a": {"count": 2000}, "b": [1, 2]})).points().unwrap_err();
        assert_eq!((many[0].path.as_str(), many[0].value.clone()), ("axes", json!(4000)));
        let empty = sweep(json!({})).points().unwrap_err();
        assert_eq!(empty[0].path, "axes");
    }

    /// The errors of the points are named by point and place, and cut at MAX_ERRORS.
    #[test]
    fn point_errors_name_the_point() {
        let s = sweep(json!({"x": {"count": 60}}));
        let (axes, points) = s.points().unwrap();
        let failed = points
            .into_iter()
            .map(|p| (p, vec![FieldError { path: "scene.x".into(), value: json!(1), allowed: "none".into() }]))
            .collect();
        let errors = point_errors(failed, &axes);
        assert_eq!(errors.len(), MAX_ERRORS + 1);
        assert_eq!(errors[1].path, "points[1].scene.x");
        assert_eq!(errors[1].allowed, "none (at x = 2)");
        assert_eq!(errors[MAX_ERRORS].value, json!(10));
    }

    /// The table holds the axes' values and the asked summary fields, null where a
    /// point has none; its CSV quotes what must be quoted.
    #[test]
    fn the_table_and_its_csv() {
        let s = sweep(json!({"material.friction": [0, 0.5]}));
        let (axes, points) = s.points().unwrap();
        let results = vec![
            PointResult {
                index: 0,
                job: "job-1".into(),
                status: "succeeded".into(),
                summary: Some(json!({"q6": {"final": 0.45}, "name": "a,\"b\""})),
            },
            PointResult { index: 1, job: "job-2".into(), status: "running".into(), summary: None },
        ];
        let table = Table::new(&axes, &points, &results, &columns(Some("q6.final, name,q6")).unwrap());
        assert_eq!(table.columns, ["point", "job", "status", "material.friction", "q6.final", "name", "q6"]);
        assert_eq!(
            table.rows[0],
            vec![json!(0), json!("job-1"), json!("succeeded"), json!(0), json!(0.45), json!("a,\"b\""), Value::Null]
        );
        assert_eq!(table.rows[1][3..], [json!(0.5), Value::Null, Value::Null, Value::Null]);
        let csv = table.csv();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], "point,job,status,material.friction,q6.final,name,q6");
        assert_eq!(lines[1], "0,job-1,succeeded,0,0.45,\"a,\"\"b\"\"\",");
        assert_eq!(lines[2], "1,job-2,running,0.5,,,");
        assert_eq!(columns(None).unwrap().len(), DEFAULT_COLUMNS.len());
    }

    /// Axes and columns past their bounds are refused by name before any work: a
    /// path of 8000 segments (it overflowed the stack), more than 16 axes, 10,000
    /// columns (a 100 MB table), a column of 200 bytes.
    #[test]
    fn what_a_request_names_is_bounded() {
        let deep = ["a"; 8000].join(".");
        let errors = sweep(json!({ deep.clone(): [1] })).points().unwrap_err();
        assert_eq!(errors.len(), 1);
        assert!(errors[0].path.starts_with("axes.a.a") && errors[0].path.ends_with('…'), "{errors:?}");
        assert!(errors[0].allowed.contains("at most 128 bytes"), "{errors:?}");
        let many: Map<String, Value> = (0..17).map(|k| (format!("x{k}"), json!([1]))).collect();
        let errors = sweep(Value::Object(many)).points().unwrap_err();
        assert_eq!((errors[0].path.as_str(), errors[0].value.clone()), ("axes", json!(17)));
        let wide = vec!["a"; 10_000].join(",");
        assert_eq!(columns(Some(&wide)).unwrap_err().allowed, "at most 64 columns");
        assert_eq!(columns(Some(&vec!["a"; 64].join(","))).unwrap().len(), 64);
        let long = columns(Some(&"b".repeat(200))).unwrap_err();
        assert_eq!(long.path, "columns[0]");
        assert!(checked_columns(vec!["x".repeat(129)]).is_err());
        assert_eq!(checked_columns(Vec::new()).unwrap().len(), DEFAULT_COLUMNS.len());
    }
}

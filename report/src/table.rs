//! `tasks.csv`: one row per [`TaskRecord`], its columns derived from the record's serde output.
//!
//! The csv crate cannot serialise a struct with a flattened or nested struct, and a record is its
//! setup fields plus envs' `TaskMetrics` flattened in. So a small serde serialiser ([`Leaves`])
//! turns a record into its leaves in field order: a nested struct's or map's fields become columns
//! named `parent.field`, `None` an empty cell; sequences have no column form and are refused.
//! Whatever field envs adds to `TaskMetrics` appears as a column without a change here, and the
//! record check sees every float (NaN included) through the same leaves. Reading a file back
//! ([`read_tasks_csv`]) reverses this, with the column types taken from the record's own serde
//! output, so a string column that looks like a number stays a string.
//!
//! Floats are written by serde_json's shortest round-trip formatting (the same `ryu` digits the
//! csv crate writes) and parsed back with `str::parse::<f64>`, which is exact: a round trip
//! through `tasks.csv` is bit-identical.

use std::fmt::Display;
use std::io::{Read, Write};
use std::path::Path;

use serde::Serialize;
use serde::ser::{self, Impossible};
use serde_json::{Map, Number, Value};

use super::{ReportError, TaskRecord};

/// Separator of a nested field's column name (`damage.rupture`).
const NESTING: char = '.';

/// One cell's value as serde produced it.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Leaf {
    /// `None` or a unit.
    Null,
    /// A bool.
    Bool(bool),
    /// An unsigned integer.
    U64(u64),
    /// A signed integer.
    I64(i64),
    /// A float (NaN and ±∞ kept, so a check can name them).
    F64(f64),
    /// A string, char or unit enum variant.
    Str(String),
}

impl Leaf {
    fn cell(&self) -> String {
        match self {
            Leaf::Null => String::new(),
            Leaf::Bool(b) => b.to_string(),
            Leaf::U64(u) => u.to_string(),
            Leaf::I64(i) => i.to_string(),
            // serde_json's float text: ryu's shortest round trip, `.0` on whole numbers.
            Leaf::F64(f) => Number::from_f64(*f).map_or_else(|| f.to_string(), |n| n.to_string()),
            Leaf::Str(s) => s.clone(),
        }
    }
}

/// Why a value has no row form.
#[derive(Debug)]
pub(super) struct RowError(String);

impl Display for RowError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for RowError {}

impl ser::Error for RowError {
    fn custom<T: Display>(msg: T) -> Self {
        RowError(msg.to_string())
    }
}

/// Serialises a value into (column, leaf) pairs: scalars become one leaf named by `prefix`,
/// structs and maps recurse with `prefix.field`. Sequences and data-carrying enum variants have
/// no column form and are refused.
struct Leaves<'a> {
    prefix: String,
    out: &'a mut Vec<(String, Leaf)>,
}

impl<'a> Leaves<'a> {
    fn push(self, leaf: Leaf) -> Result<(), RowError> {
        self.out.push((self.prefix, leaf));
        Ok(())
    }

    fn child(&mut self, key: &str) -> Leaves<'_> {
        let prefix = if self.prefix.is_empty() {
            key.to_string()
        } else {
            format!("{}{NESTING}{key}", self.prefix)
        };
        Leaves {
            prefix,
            out: self.out,
        }
    }

    fn unsupported(&self, what: &str) -> RowError {
        RowError(format!(
            "field `{}`: {what} has no tasks.csv column form",
            self.prefix
        ))
    }
}

/// A map or struct being serialised; `key` holds a map key until its value arrives.
struct Fields<'a> {
    leaves: Leaves<'a>,
    key: Option<String>,
}

macro_rules! leaf_fns {
    ($($f:ident: $t:ty => $leaf:expr;)*) => {
        $(fn $f(self, v: $t) -> Result<(), RowError> {
            let leaf = $leaf;
            self.push(leaf(v))
        })*
    };
}

impl<'a> ser::Serializer for Leaves<'a> {
    type Ok = ();
    type Error = RowError;
    type SerializeSeq = Impossible<(), RowError>;
    type SerializeTuple = Impossible<(), RowError>;
    type SerializeTupleStruct = Impossible<(), RowError>;
    type SerializeTupleVariant = Impossible<(), RowError>;
    type SerializeMap = Fields<'a>;
    type SerializeStruct = Fields<'a>;
    type SerializeStructVariant = Impossible<(), RowError>;

    leaf_fns! {
        serialize_bool: bool => Leaf::Bool;
        serialize_i8: i8 => |v| Leaf::I64(i64::from(v));
        serialize_i16: i16 => |v| Leaf::I64(i64::from(v));
        serialize_i32: i32 => |v| Leaf::I64(i64::from(v));
        serialize_i64: i64 => Leaf::I64;
        serialize_u8: u8 => |v| Leaf::U64(u64::from(v));
        serialize_u16: u16 => |v| Leaf::U64(u64::from(v));
        serialize_u32: u32 => |v| Leaf::U64(u64::from(v));
        serialize_u64: u64 => Leaf::U64;
        serialize_f32: f32 => |v| Leaf::F64(f64::from(v));
        serialize_f64: f64 => Leaf::F64;
        serialize_char: char => |v: char| Leaf::Str(v.to_string());
        serialize_str: &str => |v: &str| Leaf::Str(v.to_string());
    }

    fn serialize_bytes(self, _: &[u8]) -> Result<(), RowError> {
        Err(self.unsupported("a byte string"))
    }
    fn serialize_none(self) -> Result<(), RowError> {
        self.push(Leaf::Null)
    }
    fn serialize_some<T: ?Sized + Serialize>(self, value: &T) -> Result<(), RowError> {
        value.serialize(self)
    }
    fn serialize_unit(self) -> Result<(), RowError> {
        self.push(Leaf::Null)
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<(), RowError> {
        self.push(Leaf::Null)
    }
    fn serialize_unit_variant(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
    ) -> Result<(), RowError> {
        self.push(Leaf::Str(variant.to_string()))
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        value: &T,
    ) -> Result<(), RowError> {
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<(), RowError> {
        Err(self.unsupported("an enum variant with data"))
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, RowError> {
        Err(self.unsupported("a sequence"))
    }
    fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, RowError> {
        Err(self.unsupported("a tuple"))
    }
    fn serialize_tuple_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleStruct, RowError> {
        Err(self.unsupported("a tuple struct"))
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, RowError> {
        Err(self.unsupported("an enum variant with data"))
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Fields<'a>, RowError> {
        Ok(Fields {
            leaves: self,
            key: None,
        })
    }
    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Fields<'a>, RowError> {
        Ok(Fields {
            leaves: self,
            key: None,
        })
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, RowError> {
        Err(self.unsupported("an enum variant with data"))
    }
}

impl ser::SerializeMap for Fields<'_> {
    type Ok = ();
    type Error = RowError;
    fn serialize_key<T: ?Sized + Serialize>(&mut self, key: &T) -> Result<(), RowError> {
        // Map keys are strings, unit variants or integers: their JSON form names the column.
        self.key = Some(match serde_json::to_value(key) {
            Ok(Value::String(s)) => s,
            Ok(v @ (Value::Number(_) | Value::Bool(_))) => v.to_string(),
            _ => return Err(self.leaves.unsupported("a map with non-scalar keys")),
        });
        Ok(())
    }
    fn serialize_value<T: ?Sized + Serialize>(&mut self, value: &T) -> Result<(), RowError> {
        let key = self.key.take().unwrap_or_default();
        value.serialize(self.leaves.child(&key))
    }
    fn end(self) -> Result<(), RowError> {
        Ok(())
    }
}

impl ser::SerializeStruct for Fields<'_> {
    type Ok = ();
    type Error = RowError;
    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<(), RowError> {
        value.serialize(self.leaves.child(key))
    }
    fn end(self) -> Result<(), RowError> {
        Ok(())
    }
}

/// A record as (column, leaf) pairs, in serde's field order.
pub(super) fn leaves(record: &TaskRecord) -> Result<Vec<(String, Leaf)>, RowError> {
    let mut out = Vec::new();
    record.serialize(Leaves {
        prefix: String::new(),
        out: &mut out,
    })?;
    Ok(out)
}

/// A record to learn the columns from: which hold strings, and the header when there are no
/// records.
fn template() -> TaskRecord {
    TaskRecord {
        condition: microassist_envs::Condition::A,
        operator: String::new(),
        initial_height_um: 0.0,
        seed: 0,
        cell_diameter_um: 0.0,
        training_seed: Some(0),
        metrics: microassist_envs::TaskMetrics::default(),
    }
}

/// Writes `tasks.csv`: a header row and one row per record. Every record must have the same
/// columns (a map-valued field with different keys in two records is refused).
pub fn write_tasks_csv(
    w: impl Write,
    path: &Path,
    records: &[TaskRecord],
) -> Result<(), ReportError> {
    let csv_error = |source| ReportError::Csv {
        path: path.to_path_buf(),
        source,
    };
    let row_error = |index: usize| {
        move |e: RowError| ReportError::BadRecord {
            index,
            field: String::new(),
            message: e.to_string(),
        }
    };
    let mut w = csv::Writer::from_writer(w);
    let header: Vec<String> = leaves(records.first().unwrap_or(&template()))
        .map_err(row_error(0))?
        .into_iter()
        .map(|(n, _)| n)
        .collect();
    w.write_record(&header).map_err(csv_error)?;
    for (i, r) in records.iter().enumerate() {
        let row = leaves(r).map_err(row_error(i))?;
        if row.len() != header.len() || row.iter().zip(&header).any(|((n, _), h)| n != h) {
            return Err(ReportError::Inconsistent(format!(
                "task record {i} has other tasks.csv columns than record 0: {:?} vs {header:?}",
                row.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>()
            )));
        }
        w.write_record(row.iter().map(|(_, v)| v.cell()))
            .map_err(csv_error)?;
    }
    w.flush().map_err(|source| ReportError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// A cell as the JSON value serde reads the field from: text for a string column, otherwise
/// empty → `null`, `true`/`false`, an integer, or a float (parsed exactly).
fn parse_cell(text: &str, string_column: bool) -> Value {
    if string_column {
        return Value::String(text.to_string());
    }
    if text.is_empty() {
        return Value::Null;
    }
    if let Ok(b) = text.parse::<bool>() {
        return Value::Bool(b);
    }
    if let Ok(u) = text.parse::<u64>() {
        return Value::Number(u.into());
    }
    if let Ok(i) = text.parse::<i64>() {
        return Value::Number(i.into());
    }
    match text.parse::<f64>().ok().and_then(Number::from_f64) {
        Some(n) => Value::Number(n),
        None => Value::String(text.to_string()),
    }
}

/// Puts `value` at the dotted `name` inside `object`.
fn insert_nested(object: &mut Map<String, Value>, name: &str, value: Value) {
    match name.split_once(NESTING) {
        None => {
            object.insert(name.to_string(), value);
        }
        Some((head, rest)) => {
            let child = object
                .entry(head.to_string())
                .or_insert_with(|| Value::Object(Map::new()));
            if let Value::Object(map) = child {
                insert_nested(map, rest, value);
            }
        }
    }
}

/// Reads the records of a `tasks.csv` that [`super::write_report`] wrote. `path` names the file
/// in errors, which give the line.
pub fn read_tasks_csv(r: impl Read, path: &Path) -> Result<Vec<TaskRecord>, ReportError> {
    let csv_error = |source| ReportError::Csv {
        path: path.to_path_buf(),
        source,
    };
    let string_columns: Vec<String> = leaves(&template())
        .unwrap_or_default()
        .into_iter()
        .filter(|(_, v)| matches!(v, Leaf::Str(_)))
        .map(|(n, _)| n)
        .collect();
    let mut rdr = csv::Reader::from_reader(r);
    let header = rdr.headers().map_err(csv_error)?.clone();
    let mut out = Vec::new();
    for row in rdr.records() {
        let row = row.map_err(csv_error)?;
        let mut object = Map::new();
        for (name, text) in header.iter().zip(row.iter()) {
            let is_string = string_columns.iter().any(|s| s == name);
            insert_nested(&mut object, name, parse_cell(text, is_string));
        }
        let record = serde_json::from_value(Value::Object(object)).map_err(|e| {
            ReportError::Inconsistent(format!(
                "{}: line {}: {e}",
                path.display(),
                row.position().map_or(0, |p| p.line())
            ))
        })?;
        out.push(record);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Columns come in serde's field order, the setup before envs' metrics; `None` is an empty
    /// cell; a non-finite float is kept as such for the record check.
    #[test]
    fn leaves_keep_field_order_and_non_finite_values() {
        let mut r = template();
        r.training_seed = None;
        r.metrics.path_length_um = f64::NAN;
        let l = leaves(&r).unwrap();
        let names: Vec<&str> = l.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(
            &names[..7],
            [
                "condition",
                "operator",
                "initial_height_um",
                "seed",
                "cell_diameter_um",
                "training_seed",
                "completion_time_s"
            ]
        );
        assert_eq!(l[0].1, Leaf::Str("a".into()));
        assert_eq!(l[5].1.cell(), "");
        let path = l.iter().find(|(n, _)| n == "path_length_um").unwrap();
        assert!(matches!(path.1, Leaf::F64(v) if v.is_nan()));
    }

    /// A nested struct's fields become dotted columns and read back into the struct.
    #[test]
    fn nested_fields_become_dotted_columns() {
        #[derive(Serialize)]
        struct Inner {
            rupture: u32,
            bend: f64,
        }
        #[derive(Serialize)]
        struct Outer {
            name: &'static str,
            damage: Inner,
        }
        let mut out = Vec::new();
        Outer {
            name: "x",
            damage: Inner {
                rupture: 2,
                bend: 0.5,
            },
        }
        .serialize(Leaves {
            prefix: String::new(),
            out: &mut out,
        })
        .unwrap();
        let names: Vec<&str> = out.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["name", "damage.rupture", "damage.bend"]);
        let mut object = Map::new();
        for (n, v) in &out {
            insert_nested(&mut object, n, parse_cell(&v.cell(), n == "name"));
        }
        assert_eq!(
            Value::Object(object),
            serde_json::json!({"name": "x", "damage": {"rupture": 2, "bend": 0.5}})
        );
    }
}

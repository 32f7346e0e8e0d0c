//! The output guard: no number vine prints is NaN or infinite.
//!
//! `serde_json` writes a non-finite float as `null`, silently. Every report
//! goes through [`check`] before it is printed or written: a serializer that
//! writes nothing and fails at the first non-finite `f32`/`f64`, naming
//! where it sits (`rows[3].median_s`). Such a failure is a bug, reported as
//! an internal error rather than printed as a number.

use std::fmt;

use serde::Serialize;
use serde::ser;

/// Where the first non-finite number is, if any.
pub fn check<T: Serialize + ?Sized>(value: &T) -> Result<(), String> {
    let mut path = Vec::new();
    match value.serialize(Checker { path: &mut path }) {
        Ok(()) => Ok(()),
        Err(Found(at)) => Err(at),
    }
}

#[derive(Debug)]
struct Found(String);

impl fmt::Display for Found {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "non-finite number at {}", self.0)
    }
}

impl std::error::Error for Found {}

impl ser::Error for Found {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        Found(msg.to_string())
    }
}

struct Checker<'a> {
    path: &'a mut Vec<String>,
}

impl Checker<'_> {
    fn float(&self, v: f64) -> Result<(), Found> {
        if v.is_finite() {
            Ok(())
        } else {
            let at = if self.path.is_empty() { "the top level".to_string() } else { self.path.concat() };
            Err(Found(format!("{at} ({v})")))
        }
    }

    fn nested<T: Serialize + ?Sized>(&mut self, part: String, v: &T) -> Result<(), Found> {
        self.path.push(part);
        let r = v.serialize(Checker { path: self.path });
        self.path.pop();
        r
    }
}

macro_rules! ok_scalars {
    ($($name:ident: $t:ty),*) => {
        $(fn $name(self, _: $t) -> Result<(), Found> { Ok(()) })*
    };
}

impl<'a> ser::Serializer for Checker<'a> {
    type Ok = ();
    type Error = Found;
    type SerializeSeq = Compound<'a>;
    type SerializeTuple = Compound<'a>;
    type SerializeTupleStruct = Compound<'a>;
    type SerializeTupleVariant = Compound<'a>;
    type SerializeMap = Compound<'a>;
    type SerializeStruct = Compound<'a>;
    type SerializeStructVariant = Compound<'a>;

    ok_scalars!(serialize_bool: bool, serialize_i8: i8, serialize_i16: i16, serialize_i32: i32, serialize_i64: i64,
        serialize_u8: u8, serialize_u16: u16, serialize_u32: u32, serialize_u64: u64, serialize_char: char,
        serialize_str: &str, serialize_bytes: &[u8], serialize_unit_struct: &'static str,
        serialize_i128: i128, serialize_u128: u128);

    fn serialize_f32(self, v: f32) -> Result<(), Found> {
        self.float(v as f64)
    }
    fn serialize_f64(self, v: f64) -> Result<(), Found> {
        self.float(v)
    }
    fn serialize_none(self) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_some<T: Serialize + ?Sized>(self, v: &T) -> Result<(), Found> {
        v.serialize(self)
    }
    fn serialize_unit(self) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_unit_variant(self, _: &'static str, _: u32, _: &'static str) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(self, _: &'static str, v: &T) -> Result<(), Found> {
        v.serialize(self)
    }
    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        mut self,
        _: &'static str,
        _: u32,
        variant: &'static str,
        v: &T,
    ) -> Result<(), Found> {
        self.nested(format!(".{variant}"), v)
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Compound<'a>, Found> {
        Ok(Compound::of(self.path))
    }
    fn serialize_tuple(self, _: usize) -> Result<Compound<'a>, Found> {
        Ok(Compound::of(self.path))
    }
    fn serialize_tuple_struct(self, _: &'static str, _: usize) -> Result<Compound<'a>, Found> {
        Ok(Compound::of(self.path))
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Compound<'a>, Found> {
        Ok(Compound::of(self.path))
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Compound<'a>, Found> {
        Ok(Compound::of(self.path))
    }
    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Compound<'a>, Found> {
        Ok(Compound::of(self.path))
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Compound<'a>, Found> {
        Ok(Compound::of(self.path))
    }
}

/// Sequences, tuples, maps and structs: each element checked in turn.
struct Compound<'a> {
    path: &'a mut Vec<String>,
    index: usize,
}

impl<'a> Compound<'a> {
    /// A compound at `path`, before its first element.
    fn of(path: &'a mut Vec<String>) -> Self {
        Compound { path, index: 0 }
    }

    fn element<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), Found> {
        let part = format!("[{}]", self.index);
        self.index += 1;
        Checker { path: self.path }.nested(part, v)
    }

    fn field<T: Serialize + ?Sized>(&mut self, key: &'static str, v: &T) -> Result<(), Found> {
        let part = if self.path.is_empty() { key.to_string() } else { format!(".{key}") };
        Checker { path: self.path }.nested(part, v)
    }
}

macro_rules! seq_like {
    ($($tr:ident :: $m:ident),*) => {
        $(impl ser::$tr for Compound<'_> {
            type Ok = ();
            type Error = Found;
            fn $m<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), Found> {
                self.element(v)
            }
            fn end(self) -> Result<(), Found> {
                Ok(())
            }
        })*
    };
}

seq_like!(
    SerializeSeq::serialize_element,
    SerializeTuple::serialize_element,
    SerializeTupleStruct::serialize_field,
    SerializeTupleVariant::serialize_field
);

macro_rules! struct_like {
    ($($tr:ident),*) => {
        $(impl ser::$tr for Compound<'_> {
            type Ok = ();
            type Error = Found;
            fn serialize_field<T: Serialize + ?Sized>(&mut self, key: &'static str, v: &T) -> Result<(), Found> {
                self.field(key, v)
            }
            fn end(self) -> Result<(), Found> {
                Ok(())
            }
        })*
    };
}

struct_like!(SerializeStruct, SerializeStructVariant);

impl ser::SerializeMap for Compound<'_> {
    type Ok = ();
    type Error = Found;
    fn serialize_key<T: Serialize + ?Sized>(&mut self, k: &T) -> Result<(), Found> {
        // Map keys are checked like values (a float key would be odd).
        k.serialize(Checker { path: self.path })
    }
    fn serialize_value<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), Found> {
        self.element(v)
    }
    fn end(self) -> Result<(), Found> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize)]
    struct Row {
        name: &'static str,
        t: f64,
        opt: Option<f64>,
        pair: (f64, f64),
    }

    #[derive(Serialize)]
    struct Report {
        rows: Vec<Row>,
    }

    #[test]
    fn finds_the_first_non_finite_number() {
        let ok = Report { rows: vec![Row { name: "a", t: 1.0, opt: None, pair: (1.0, 2.0) }] };
        assert_eq!(check(&ok), Ok(()));
        let bad = Report {
            rows: vec![
                Row { name: "a", t: 1.0, opt: Some(2.0), pair: (1.0, 2.0) },
                Row { name: "b", t: 1.0, opt: None, pair: (1.0, f64::INFINITY) },
            ],
        };
        assert_eq!(check(&bad), Err("rows[1].pair[1] (inf)".into()));
        let nan = Row { name: "c", t: f64::NAN, opt: None, pair: (0.0, 0.0) };
        assert_eq!(check(&nan), Err("t (NaN)".into()));
        assert_eq!(check(&Some(f64::NAN)), Err("the top level (NaN)".into()));
    }
}

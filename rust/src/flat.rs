//! Flat state vectors: a `serde` [`Serializer`](ser::Serializer) and
//! [`Deserializer`](de::Deserializer) over `f64`, so that the `serde` derive of a
//! stateful object ([`crate::state`]) gives its complete state as one numeric vector —
//! python-control's discrete-time `NonlinearIOSystem` carries its state as such a vector
//! (`lqgltr.AdaptiveController.to_control`).
//!
//! The serde data model, entry by entry:
//!
//! | value | entries |
//! |---|---|
//! | `f64`, `f32` | the value as it is (NaN and infinities too) |
//! | `bool` | 0 or 1 |
//! | `u8` … `u32`, `i8` … `i32`, `char` | the integer, exactly |
//! | `u64`, `usize`, `i64` | two 32-bit halves (high first; `i64` by its bits) |
//! | sequence, map, string | its length, then the elements (pairs, bytes) |
//! | struct, tuple, array | the fields in order, no length |
//! | enum | the variant's index, then its fields |
//! | `Option` | 0 (`None`) or 1 followed by the value |
//!
//! Reading back checks every entry that is not a real: an integer must be one, in range,
//! a flag 0 or 1, a variant index one of the enum's, a length no longer than what is
//! left; NaN or infinity there is [`Error::NonFinite`], another value
//! [`Error::InvalidValue`], a vector that ends early [`Error::Shape`]. A vector that did
//! not come from [`to_vec`] is refused with one of them, never misread into a panic.
//!
//! The length of the vector is fixed by the shape of the value: sequence lengths, enum
//! variants and `Option`s. The stateful objects keep these fixed for a configuration
//! ([`crate::state`]), so that python-control's `nstates` holds for the whole run.

use std::fmt;

use serde::de::{self, DeserializeSeed, IntoDeserializer, Visitor};
use serde::ser::{self, Serialize};

/// What an entry holds: how it is checked on the way back and named in messages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum What {
    Real,
    Int,
    High,
    Low,
    Flag,
    Len,
    Variant,
    Some,
}

/// Why a vector was refused (entry `pos`).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct FlatError {
    pub(crate) why: Why,
    /// The entry at fault (for a vector that ends early: its length).
    pub(crate) pos: usize,
    pub(crate) msg: String,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Why {
    /// The vector ends inside a value.
    Short,
    /// NaN or infinity where an integer, flag, length or variant index belongs.
    NonFinite,
    /// Anything else the value cannot be.
    Invalid,
}

impl fmt::Display for FlatError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "entry {}: {}", self.pos, self.msg)
    }
}

impl std::error::Error for FlatError {}

impl ser::Error for FlatError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        FlatError { why: Why::Invalid, pos: 0, msg: msg.to_string() }
    }
}

impl de::Error for FlatError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        FlatError { why: Why::Invalid, pos: usize::MAX, msg: msg.to_string() }
    }
}

type SResult<T> = std::result::Result<T, FlatError>;

/// Where the entries go: the vector, a count, or their names.
pub(crate) trait Sink {
    fn put(&mut self, v: f64, what: What);
    #[inline(always)]
    fn enter(&mut self, _seg: Seg) {}
    #[inline(always)]
    fn leave(&mut self) {}
}

/// One step of the path to an entry (its name, [`names`]).
#[derive(Clone, Copy, Debug)]
pub(crate) enum Seg {
    Field(&'static str),
    Index(usize),
}

impl Sink for Vec<f64> {
    #[inline(always)]
    fn put(&mut self, v: f64, _what: What) {
        self.push(v);
    }
}

/// Counts the entries without storing them.
pub(crate) struct Count(pub(crate) usize);

impl Sink for Count {
    #[inline(always)]
    fn put(&mut self, _v: f64, _what: What) {
        self.0 += 1;
    }
}

/// Names every entry by its path (`est.dg[2]`, `t.hi`, `law.variant`).
#[derive(Default)]
pub(crate) struct Names {
    path: Vec<Seg>,
    pub(crate) out: Vec<String>,
}

impl Sink for Names {
    fn put(&mut self, _v: f64, what: What) {
        let mut s = String::new();
        for seg in &self.path {
            match seg {
                Seg::Field(f) => {
                    if !s.is_empty() {
                        s.push('.');
                    }
                    s.push_str(f);
                }
                Seg::Index(i) => s.push_str(&format!("[{i}]")),
            }
        }
        let suffix = match what {
            What::Real | What::Int | What::Flag => "",
            What::High => "hi",
            What::Low => "lo",
            What::Len => "len",
            What::Variant => "variant",
            What::Some => "some",
        };
        if !suffix.is_empty() {
            if !s.is_empty() {
                s.push('.');
            }
            s.push_str(suffix);
        }
        self.out.push(s);
    }

    fn enter(&mut self, seg: Seg) {
        self.path.push(seg);
    }

    fn leave(&mut self) {
        self.path.pop();
    }
}

/// The serializer: every value of the data model into `sink`.
pub(crate) struct Flattener<S: Sink>(pub(crate) S);

impl<S: Sink> Flattener<S> {
    #[inline]
    fn word(&mut self, v: u64) {
        self.0.put((v >> 32) as f64, What::High);
        self.0.put((v & 0xFFFF_FFFF) as f64, What::Low);
    }

    fn bytes(&mut self, v: &[u8]) {
        self.0.put(v.len() as f64, What::Len);
        for (i, b) in v.iter().enumerate() {
            self.0.enter(Seg::Index(i));
            self.0.put(f64::from(*b), What::Int);
            self.0.leave();
        }
    }
}

/// `value` as a flat vector (appended to `out`).
pub(crate) fn write<T: Serialize + ?Sized>(value: &T, out: &mut Vec<f64>) -> SResult<()> {
    let mut f = Flattener(std::mem::take(out));
    let r = value.serialize(&mut f);
    *out = f.0;
    r
}

/// The number of entries of `value`'s flat vector.
pub(crate) fn count<T: Serialize + ?Sized>(value: &T) -> SResult<usize> {
    let mut f = Flattener(Count(0));
    value.serialize(&mut f)?;
    Ok(f.0 .0)
}

/// The name of every entry of `value`'s flat vector.
pub(crate) fn names<T: Serialize + ?Sized>(value: &T) -> SResult<Vec<String>> {
    let mut f = Flattener(Names::default());
    value.serialize(&mut f)?;
    Ok(f.0.out)
}

/// A struct, tuple, sequence or map being written; `i` counts its elements.
pub(crate) struct Compound<'a, S: Sink> {
    f: &'a mut Flattener<S>,
    i: usize,
}

impl<S: Sink> Compound<'_, S> {
    fn element<T: Serialize + ?Sized>(&mut self, v: &T) -> SResult<()> {
        self.f.0.enter(Seg::Index(self.i));
        self.i += 1;
        let r = v.serialize(&mut *self.f);
        self.f.0.leave();
        r
    }

    fn field<T: Serialize + ?Sized>(&mut self, key: &'static str, v: &T) -> SResult<()> {
        self.f.0.enter(Seg::Field(key));
        let r = v.serialize(&mut *self.f);
        self.f.0.leave();
        r
    }
}

/// The `Serializer` methods of the integer types of at most 32 bits: the value as one
/// flat entry (exact in `f64`).
macro_rules! int_entries {
    ($($name:ident: $t:ty),*) => {
        $(
            fn $name(self, v: $t) -> SResult<()> {
                self.0.put(f64::from(v), What::Int);
                Ok(())
            }
        )*
    };
}

impl<'a, S: Sink> ser::Serializer for &'a mut Flattener<S> {
    type Ok = ();
    type Error = FlatError;
    type SerializeSeq = Compound<'a, S>;
    type SerializeTuple = Compound<'a, S>;
    type SerializeTupleStruct = Compound<'a, S>;
    type SerializeTupleVariant = Compound<'a, S>;
    type SerializeMap = Compound<'a, S>;
    type SerializeStruct = Compound<'a, S>;
    type SerializeStructVariant = Compound<'a, S>;

    fn is_human_readable(&self) -> bool {
        false
    }

    fn serialize_bool(self, v: bool) -> SResult<()> {
        self.0.put(if v { 1.0 } else { 0.0 }, What::Flag);
        Ok(())
    }

    // integers up to 32 bits: one entry, exact in f64; 64 bits: a word (`word`)
    int_entries!(serialize_i8: i8, serialize_i16: i16, serialize_i32: i32, serialize_u8: u8, serialize_u16: u16, serialize_u32: u32);

    fn serialize_i64(self, v: i64) -> SResult<()> {
        self.word(v as u64);
        Ok(())
    }

    fn serialize_u64(self, v: u64) -> SResult<()> {
        self.word(v);
        Ok(())
    }

    fn serialize_f32(self, v: f32) -> SResult<()> {
        self.0.put(f64::from(v), What::Real);
        Ok(())
    }

    fn serialize_f64(self, v: f64) -> SResult<()> {
        self.0.put(v, What::Real);
        Ok(())
    }

    fn serialize_char(self, v: char) -> SResult<()> {
        self.serialize_u32(u32::from(v))
    }

    fn serialize_str(self, v: &str) -> SResult<()> {
        self.bytes(v.as_bytes());
        Ok(())
    }

    fn serialize_bytes(self, v: &[u8]) -> SResult<()> {
        self.bytes(v);
        Ok(())
    }

    fn serialize_none(self) -> SResult<()> {
        self.0.put(0.0, What::Some);
        Ok(())
    }

    fn serialize_some<T: Serialize + ?Sized>(self, v: &T) -> SResult<()> {
        self.0.put(1.0, What::Some);
        v.serialize(self)
    }

    fn serialize_unit(self) -> SResult<()> {
        Ok(())
    }

    fn serialize_unit_struct(self, _name: &'static str) -> SResult<()> {
        Ok(())
    }

    fn serialize_unit_variant(self, _name: &'static str, index: u32, _variant: &'static str) -> SResult<()> {
        self.0.put(f64::from(index), What::Variant);
        Ok(())
    }

    fn serialize_newtype_struct<T: Serialize + ?Sized>(self, _name: &'static str, v: &T) -> SResult<()> {
        v.serialize(self)
    }

    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        self,
        _name: &'static str,
        index: u32,
        _variant: &'static str,
        v: &T,
    ) -> SResult<()> {
        self.0.put(f64::from(index), What::Variant);
        v.serialize(self)
    }

    fn serialize_seq(self, len: Option<usize>) -> SResult<Compound<'a, S>> {
        let len = len.ok_or_else(|| <FlatError as ser::Error>::custom("a sequence of unknown length has no flat form"))?;
        self.0.put(len as f64, What::Len);
        Ok(Compound { f: self, i: 0 })
    }

    fn serialize_tuple(self, _len: usize) -> SResult<Compound<'a, S>> {
        Ok(Compound { f: self, i: 0 })
    }

    fn serialize_tuple_struct(self, _name: &'static str, len: usize) -> SResult<Compound<'a, S>> {
        self.serialize_tuple(len)
    }

    fn serialize_tuple_variant(
        self,
        _name: &'static str,
        index: u32,
        _variant: &'static str,
        _len: usize,
    ) -> SResult<Compound<'a, S>> {
        self.0.put(f64::from(index), What::Variant);
        Ok(Compound { f: self, i: 0 })
    }

    fn serialize_map(self, len: Option<usize>) -> SResult<Compound<'a, S>> {
        self.serialize_seq(len)
    }

    fn serialize_struct(self, _name: &'static str, len: usize) -> SResult<Compound<'a, S>> {
        self.serialize_tuple(len)
    }

    fn serialize_struct_variant(
        self,
        name: &'static str,
        index: u32,
        variant: &'static str,
        len: usize,
    ) -> SResult<Compound<'a, S>> {
        self.serialize_tuple_variant(name, index, variant, len) // the variant's index, then its fields
    }
}

/// The compound serializers of elements without names (their entries named by index).
macro_rules! elements {
    ($($tr:ident :: $method:ident),* $(,)?) => {
        $(
            impl<S: Sink> ser::$tr for Compound<'_, S> {
                type Ok = ();
                type Error = FlatError;

                fn $method<T: Serialize + ?Sized>(&mut self, v: &T) -> SResult<()> {
                    self.element(v)
                }

                fn end(self) -> SResult<()> {
                    Ok(())
                }
            }
        )*
    };
}

elements!(
    SerializeSeq::serialize_element,
    SerializeTuple::serialize_element,
    SerializeTupleStruct::serialize_field,
    SerializeTupleVariant::serialize_field,
);

/// The compound serializers of named fields.
macro_rules! fields {
    ($($tr:ident),* $(,)?) => {
        $(
            impl<S: Sink> ser::$tr for Compound<'_, S> {
                type Ok = ();
                type Error = FlatError;

                fn serialize_field<T: Serialize + ?Sized>(&mut self, key: &'static str, v: &T) -> SResult<()> {
                    self.field(key, v)
                }

                fn end(self) -> SResult<()> {
                    Ok(())
                }
            }
        )*
    };
}

fields!(SerializeStruct, SerializeStructVariant);

impl<S: Sink> ser::SerializeMap for Compound<'_, S> {
    type Ok = ();
    type Error = FlatError;

    fn serialize_key<T: Serialize + ?Sized>(&mut self, k: &T) -> SResult<()> {
        self.element(k)
    }

    fn serialize_value<T: Serialize + ?Sized>(&mut self, v: &T) -> SResult<()> {
        self.element(v)
    }

    fn end(self) -> SResult<()> {
        Ok(())
    }
}

/// The deserializer: reads a flat vector back, checking every entry that is not a real.
pub(crate) struct Reader<'a> {
    s: &'a [f64],
    pos: usize,
}

impl<'a> Reader<'a> {
    pub(crate) fn new(s: &'a [f64]) -> Self {
        Reader { s, pos: 0 }
    }

    /// The entries not read yet.
    pub(crate) fn remaining(&self) -> usize {
        self.s.len() - self.pos
    }

    fn fail(&self, why: Why, pos: usize, msg: String) -> FlatError {
        FlatError { why, pos, msg }
    }

    fn next(&mut self) -> SResult<f64> {
        let v = *self.s.get(self.pos).ok_or_else(|| self.fail(Why::Short, self.s.len(), "the vector ends inside a value".into()))?;
        self.pos += 1;
        Ok(v)
    }

    /// The next entry as an integer in `lo ..= hi`; `what` names it in the message.
    pub(crate) fn int(&mut self, lo: f64, hi: f64, what: &str) -> SResult<f64> {
        let v = self.next()?;
        if !v.is_finite() {
            return Err(self.fail(Why::NonFinite, self.pos - 1, format!("{v} where {what} belongs")));
        }
        if v.fract() != 0.0 || v < lo || v > hi {
            return Err(self.fail(Why::Invalid, self.pos - 1, format!("{v} is not {what}")));
        }
        Ok(v)
    }

    fn word(&mut self) -> SResult<u64> {
        const HALF: f64 = u32::MAX as f64;
        let hi = self.int(0.0, HALF, "the high half of a 64-bit integer")? as u64;
        let lo = self.int(0.0, HALF, "the low half of a 64-bit integer")? as u64;
        Ok((hi << 32) | lo)
    }

    fn flag(&mut self, what: &str) -> SResult<bool> {
        Ok(self.int(0.0, 1.0, what)? == 1.0)
    }

    /// A sequence length: every element of the sequences of a state takes at least one
    /// entry, so a length beyond the entries left is a vector that ends inside it.
    fn len(&mut self) -> SResult<usize> {
        let n = self.int(0.0, u32::MAX as f64, "a length")?;
        if n > (self.s.len() - self.pos) as f64 {
            return Err(self.fail(Why::Short, self.pos - 1, format!("a sequence of {n} with {} entries left", self.s.len() - self.pos)));
        }
        Ok(n as usize)
    }

    fn bytes(&mut self) -> SResult<Vec<u8>> {
        let n = self.len()?;
        (0..n).map(|_| Ok(self.int(0.0, 255.0, "a byte")? as u8)).collect()
    }

    /// A custom error of a `Deserialize` impl (a matrix whose sizes do not match its
    /// data, an unknown variant) at the entry read last.
    fn at_last(&self, mut e: FlatError) -> FlatError {
        if e.pos == usize::MAX {
            e.pos = self.pos.saturating_sub(1);
        }
        e
    }
}

/// Reads `n` elements (a sequence, tuple or struct) or `n` pairs (a map).
struct Elements<'r, 'a> {
    r: &'r mut Reader<'a>,
    n: usize,
}

impl<'de> de::SeqAccess<'de> for Elements<'_, '_> {
    type Error = FlatError;

    fn next_element_seed<T: DeserializeSeed<'de>>(&mut self, seed: T) -> SResult<Option<T::Value>> {
        if self.n == 0 {
            return Ok(None);
        }
        self.n -= 1;
        seed.deserialize(&mut *self.r).map(Some)
    }

    fn size_hint(&self) -> Option<usize> {
        Some(self.n)
    }
}

impl<'de> de::MapAccess<'de> for Elements<'_, '_> {
    type Error = FlatError;

    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> SResult<Option<K::Value>> {
        if self.n == 0 {
            return Ok(None);
        }
        self.n -= 1;
        seed.deserialize(&mut *self.r).map(Some)
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> SResult<V::Value> {
        seed.deserialize(&mut *self.r)
    }

    fn size_hint(&self) -> Option<usize> {
        Some(self.n)
    }
}

macro_rules! small_int {
    ($($method:ident => $visit:ident : $t:ty),* $(,)?) => {
        $(
            fn $method<V: Visitor<'de>>(self, visitor: V) -> SResult<V::Value> {
                let v = self.int(<$t>::MIN as f64, <$t>::MAX as f64, concat!("a ", stringify!($t)))?;
                let r = visitor.$visit(v as $t);
                r.map_err(|e| self.at_last(e))
            }
        )*
    };
}

impl<'de> de::Deserializer<'de> for &mut Reader<'_> {
    type Error = FlatError;

    fn is_human_readable(&self) -> bool {
        false
    }

    fn deserialize_any<V: Visitor<'de>>(self, _visitor: V) -> SResult<V::Value> {
        Err(self.fail(Why::Invalid, self.pos, "a flat vector does not describe itself".into()))
    }

    small_int!(
        deserialize_i8 => visit_i8: i8,
        deserialize_i16 => visit_i16: i16,
        deserialize_i32 => visit_i32: i32,
        deserialize_u8 => visit_u8: u8,
        deserialize_u16 => visit_u16: u16,
        deserialize_u32 => visit_u32: u32,
    );

    fn deserialize_bool<V: Visitor<'de>>(self, visitor: V) -> SResult<V::Value> {
        let v = self.flag("a flag (0 or 1)")?;
        visitor.visit_bool(v)
    }

    fn deserialize_i64<V: Visitor<'de>>(self, visitor: V) -> SResult<V::Value> {
        let v = self.word()?;
        visitor.visit_i64(v as i64).map_err(|e| self.at_last(e))
    }

    fn deserialize_u64<V: Visitor<'de>>(self, visitor: V) -> SResult<V::Value> {
        let v = self.word()?;
        visitor.visit_u64(v).map_err(|e| self.at_last(e))
    }

    fn deserialize_f32<V: Visitor<'de>>(self, visitor: V) -> SResult<V::Value> {
        let v = self.next()?;
        visitor.visit_f32(v as f32)
    }

    fn deserialize_f64<V: Visitor<'de>>(self, visitor: V) -> SResult<V::Value> {
        let v = self.next()?;
        visitor.visit_f64(v)
    }

    fn deserialize_char<V: Visitor<'de>>(self, visitor: V) -> SResult<V::Value> {
        let v = self.int(0.0, f64::from(char::MAX as u32), "a character")?;
        let c = char::from_u32(v as u32).ok_or_else(|| self.fail(Why::Invalid, self.pos - 1, format!("{v} is not a character")))?;
        visitor.visit_char(c)
    }

    fn deserialize_str<V: Visitor<'de>>(self, visitor: V) -> SResult<V::Value> {
        self.deserialize_string(visitor)
    }

    fn deserialize_string<V: Visitor<'de>>(self, visitor: V) -> SResult<V::Value> {
        let b = self.bytes()?;
        let s = String::from_utf8(b).map_err(|_| self.fail(Why::Invalid, self.pos - 1, "not UTF-8 text".into()))?;
        visitor.visit_string(s).map_err(|e| self.at_last(e))
    }

    fn deserialize_bytes<V: Visitor<'de>>(self, visitor: V) -> SResult<V::Value> {
        self.deserialize_byte_buf(visitor)
    }

    fn deserialize_byte_buf<V: Visitor<'de>>(self, visitor: V) -> SResult<V::Value> {
        let b = self.bytes()?;
        visitor.visit_byte_buf(b).map_err(|e| self.at_last(e))
    }

    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> SResult<V::Value> {
        if self.flag("a presence flag (0 or 1)")? {
            visitor.visit_some(self)
        } else {
            visitor.visit_none()
        }
    }

    fn deserialize_unit<V: Visitor<'de>>(self, visitor: V) -> SResult<V::Value> {
        visitor.visit_unit()
    }

    fn deserialize_unit_struct<V: Visitor<'de>>(self, _name: &'static str, visitor: V) -> SResult<V::Value> {
        visitor.visit_unit()
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(self, _name: &'static str, visitor: V) -> SResult<V::Value> {
        visitor.visit_newtype_struct(self)
    }

    fn deserialize_seq<V: Visitor<'de>>(self, visitor: V) -> SResult<V::Value> {
        let n = self.len()?;
        let r = visitor.visit_seq(Elements { r: &mut *self, n });
        r.map_err(|e| self.at_last(e))
    }

    fn deserialize_tuple<V: Visitor<'de>>(self, n: usize, visitor: V) -> SResult<V::Value> {
        let r = visitor.visit_seq(Elements { r: &mut *self, n });
        r.map_err(|e| self.at_last(e))
    }

    fn deserialize_tuple_struct<V: Visitor<'de>>(self, _name: &'static str, n: usize, visitor: V) -> SResult<V::Value> {
        self.deserialize_tuple(n, visitor)
    }

    fn deserialize_map<V: Visitor<'de>>(self, visitor: V) -> SResult<V::Value> {
        let n = self.len()?;
        let r = visitor.visit_map(Elements { r: &mut *self, n });
        r.map_err(|e| self.at_last(e))
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> SResult<V::Value> {
        self.deserialize_tuple(fields.len(), visitor)
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        variants: &'static [&'static str],
        visitor: V,
    ) -> SResult<V::Value> {
        let last = variants.len().saturating_sub(1) as f64;
        let index = self.int(0.0, last, "a variant of this enum")? as u32;
        let r = visitor.visit_enum(Variant { r: &mut *self, index });
        r.map_err(|e| self.at_last(e))
    }

    fn deserialize_identifier<V: Visitor<'de>>(self, visitor: V) -> SResult<V::Value> {
        self.deserialize_any(visitor)
    }

    fn deserialize_ignored_any<V: Visitor<'de>>(self, visitor: V) -> SResult<V::Value> {
        self.deserialize_any(visitor)
    }
}

/// An enum whose variant index has been read.
struct Variant<'r, 'a> {
    r: &'r mut Reader<'a>,
    index: u32,
}

impl<'de, 'r, 'a> de::EnumAccess<'de> for Variant<'r, 'a> {
    type Error = FlatError;
    type Variant = &'r mut Reader<'a>;

    fn variant_seed<T: DeserializeSeed<'de>>(self, seed: T) -> SResult<(T::Value, Self::Variant)> {
        let v = seed.deserialize(self.index.into_deserializer())?;
        Ok((v, self.r))
    }
}

impl<'de> de::VariantAccess<'de> for &mut Reader<'_> {
    type Error = FlatError;

    fn unit_variant(self) -> SResult<()> {
        Ok(())
    }

    fn newtype_variant_seed<T: DeserializeSeed<'de>>(self, seed: T) -> SResult<T::Value> {
        seed.deserialize(self)
    }

    fn tuple_variant<V: Visitor<'de>>(self, n: usize, visitor: V) -> SResult<V::Value> {
        de::Deserializer::deserialize_tuple(self, n, visitor)
    }

    fn struct_variant<V: Visitor<'de>>(self, fields: &'static [&'static str], visitor: V) -> SResult<V::Value> {
        de::Deserializer::deserialize_tuple(self, fields.len(), visitor)
    }
}

/// Read a `T` from the start of `r`.
pub(crate) fn read<'de, T: de::Deserialize<'de>>(r: &mut Reader<'_>) -> SResult<T> {
    T::deserialize(&mut *r).map_err(|e| r.at_last(e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::{Deserialize, Serialize};

    #[derive(Serialize, Deserialize, Debug, PartialEq)]
    enum E {
        A,
        B(f64),
        C { x: u8, y: bool },
        D(i32, i64),
    }

    #[derive(Serialize, Deserialize, Debug, PartialEq)]
    struct All {
        r: f64,
        f: f32,
        b: bool,
        i: i32,
        u: u32,
        w: u64,
        s: usize,
        n: i64,
        c: char,
        text: String,
        v: Vec<f64>,
        a: [u64; 2],
        t: (u8, i16),
        o: Option<f64>,
        none: Option<Vec<u8>>,
        e: Vec<E>,
        m: std::collections::BTreeMap<u16, bool>,
        unit: (),
    }

    fn sample() -> All {
        All {
            r: -0.0,
            f: 1.5,
            b: true,
            i: -7,
            u: u32::MAX,
            w: u64::MAX - 5,
            s: 1 << 40,
            n: -3,
            c: 'θ',
            text: "ab".into(),
            v: vec![f64::NAN, f64::INFINITY, 2.5],
            a: [1, 1 << 63],
            t: (255, -300),
            o: Some(3.0),
            none: None,
            e: vec![E::A, E::B(0.5), E::C { x: 9, y: false }, E::D(-1, i64::MIN)],
            m: [(3, true), (5, false)].into_iter().collect(),
            unit: (),
        }
    }

    fn back(v: &[f64]) -> SResult<All> {
        let mut r = Reader::new(v);
        let a = read::<All>(&mut r)?;
        assert_eq!(r.remaining(), 0);
        Ok(a)
    }

    #[test]
    fn every_kind_of_value_round_trips_exactly() {
        let a = sample();
        let mut v = Vec::new();
        write(&a, &mut v).unwrap();
        assert_eq!(v.len(), count(&a).unwrap());
        let names = names(&a).unwrap();
        assert_eq!(names.len(), v.len());
        assert_eq!(names[0], "r");
        assert!(names.contains(&"w.hi".to_string()) && names.contains(&"v[1]".to_string()));
        assert!(names.contains(&"e[2].variant".to_string()) && names.contains(&"e[2].x".to_string()));
        let b = back(&v).unwrap();
        assert_eq!(b.r.to_bits(), a.r.to_bits());
        assert!(b.v[0].is_nan());
        let (mut a2, mut b2) = (a, b);
        a2.v[0] = 0.0;
        b2.v[0] = 0.0;
        assert_eq!(a2, b2);
    }

    #[test]
    fn what_is_not_a_flat_vector_is_refused_by_kind() {
        let a = sample();
        let mut v = Vec::new();
        write(&a, &mut v).unwrap();
        let names = names(&a).unwrap();
        let at = |n: &str| names.iter().position(|x| x == n).unwrap();
        for cut in 0..v.len() {
            assert_eq!(back(&v[..cut]).unwrap_err().why, Why::Short, "cut at {cut}");
        }
        let bad = |i: usize, x: f64| {
            let mut w = v.clone();
            w[i] = x;
            back(&w)
        };
        for (name, x) in [("b", 0.5), ("i", 0.5), ("u", -1.0), ("w.hi", 4294967296.0), ("w.lo", 0.25), ("t[0]", 256.0)] {
            let e = bad(at(name), x).unwrap_err();
            assert_eq!((e.why, e.pos), (Why::Invalid, at(name)), "{name}");
        }
        for name in ["b", "s.hi", "o.some", "e[1].variant", "v.len"] {
            assert_eq!(bad(at(name), f64::NAN).unwrap_err().why, Why::NonFinite, "{name}");
        }
        assert_eq!(bad(at("e[0].variant"), 4.0).unwrap_err().why, Why::Invalid); // E has 4 variants
        assert_eq!(bad(at("c"), 55296.0).unwrap_err().why, Why::Invalid); // a surrogate
        assert_eq!(bad(at("text[0]"), 255.0).unwrap_err().why, Why::Invalid); // not UTF-8
        assert_eq!(bad(at("v.len"), 1e9).unwrap_err().why, Why::Short);
        // reals are taken as they are
        assert!(bad(at("r"), f64::NAN).is_ok());
    }
}

//! Versioned state of the core's stateful objects ([`Controller`], [`Estimator`]): what Python's pickling stores, and the numeric
//! state vector of python-control's `NonlinearIOSystem` (`lqgltr.AdaptiveController.to_control`),
//! so that a restored object continues bit for bit.
//!
//! One field list, two encodings. Every field is covered by a `serde` derive on its
//! struct (a field added later needs nothing but that derive), and that derive gives
//! both:
//!
//! - the **blob** ([`encode`], [`decode`]): `postcard` (a stable, documented 1.x wire
//!   format: varint integers and lengths, little-endian floats) in a frame:
//!
//!   | bytes | content |
//!   |---|---|
//!   | 8 | magic `LQGLTRS\0` |
//!   | 2 | format version ([`VERSION`], little-endian) |
//!   | 1 | kind (1 = controller, 2 = estimator) |
//!   | 8 | payload length |
//!   | n | payload (postcard) |
//!   | 8 | FNV-1a 64 checksum of everything before it |
//!
//! - the **flat vector** ([`to_flat`], [`restore_flat`]): `f64` entries, the header
//!   `[FLAT_MAGIC, VERSION, kind]` and then the same fields through the serializer of
//!   `crate::flat` (reals as they are, integers and flags exactly, a `u64` as two
//!   32-bit halves, lengths and variant indices as entries).
//!
//! The flat vector's length is that of a fresh object of the same configuration for the
//! whole run ([`flat_len`]): every sequence of a state has a length fixed by the
//! configuration, every enum a variant fixed by it, and what comes and goes during a
//! run has one shape either way — the probing generator's cached deviate is a presence
//! flag and a value (`opt_f64`), a Riccati warm start a matrix and a validity flag;
//! a pending fault injection (a test hook) is not state and is dropped by a round trip.
//!
//! [`decode`] refuses a blob with another magic, version or kind, a wrong length or
//! checksum, or a payload that does not decode; [`restore_flat`] a vector of another
//! length, header or configuration, or one with an entry no state holds (a fractional
//! count, a flag that is neither 0 nor 1, NaN in a filter state, a covariance factor
//! `D ≤ 0`: [`Stateful::check_values`]). Both then compare the decoded object with the
//! one it replaces — its configuration ([`Stateful::misfit`]) and, by [`same_layout`],
//! every sequence length and enum variant — so that a state that decodes but does not
//! fit is refused too. A refusal is a typed [`Error`], never a panic, and leaves the
//! object as it was.
//!
//! [`Controller`]: crate::adaptive::Controller
//! [`Estimator`]: crate::estimate::Estimator

use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::flat::{self, Why};
use crate::{Error, Result};

/// Format version of the blob and of the flat vector (11: the `fragile_design` count and the scratch of the `p > 1` gain-margin test; 10: the configuration's
/// `directional_forgetting`, `covariance_reset` and `max_trace`, the estimator's
/// directional flag, reset threshold, count and `P0` factors; 9: the configuration's `delay`, the
/// controller's delayed-input line and padded design model; 8: the configuration's `ringing_limit` and
/// `variable_forgetting`, the estimator's information constant, the `ringing_zero`,
/// `unstable_noise_model` and `open_loop` counts and the ARX noise model's workspace; 7: the `fallback` count; 6: one controller for every number
/// of channels, its configuration carrying `p` and `max_cond`; 5: the `p × p` controller carries
/// the set point's steady state, the offset term and the predictor law; 4: one estimator
/// for any number of channels, which carries its model structure; 3: the `postcard`
/// payload and the flat vector from the same derive; 2: the estimators carry their data
/// limit).
pub const VERSION: u16 = 11;
const MAGIC: &[u8; 8] = b"LQGLTRS\0";
const HEADER: usize = 8 + 2 + 1 + 8;

/// The first entry of a flat state vector: `LQGL` read as a big-endian `u32`.
pub const FLAT_MAGIC: f64 = 1_280_395_084.0;
/// Entries of the flat vector's header (`[FLAT_MAGIC, VERSION, kind]`).
pub const FLAT_HEADER: usize = 3;

/// What a blob holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    /// An adaptive [`Controller`](crate::adaptive::Controller) (single- or multivariable).
    Controller = 1,
    /// An [`Estimator`](crate::estimate::Estimator).
    Estimator = 2,
}

impl Kind {
    /// What the messages call an object of this kind.
    fn noun(self) -> &'static str {
        match self {
            Kind::Controller => "controller",
            Kind::Estimator => "estimator",
        }
    }
}

/// An object whose complete state is stored: its `serde` derive is the field list of
/// the blob and of the flat vector.
///
/// ```
/// use lqgltr::adaptive::{Config, Controller, Formulation};
/// use lqgltr::state::Stateful;
///
/// let cfg = Config::new(Formulation::Delta, 0.5, 2);
/// let mut a = Controller::new(cfg.clone(), 1)?;
/// let mut u = [0.0];
/// for t in 0..50 {
///     a.step(&[(t as f64 * 0.3).sin()], &mut u);
/// }
/// // the blob (what pickling stores) and the flat state vector, each restored into a
/// // fresh controller of the same configuration
/// let mut b = Controller::new(cfg.clone(), 2)?;
/// b.restore_state(&a.to_state()?)?;
/// let mut c = Controller::new(cfg, 3)?;
/// c.set_state(&a.state())?;
/// for t in 50..100 {
///     let y = [(t as f64 * 0.3).sin()];
///     let (mut ua, mut ub, mut uc) = ([0.0], [0.0], [0.0]);
///     a.step(&y, &mut ua);
///     b.step(&y, &mut ub);
///     c.step(&y, &mut uc);
///     assert_eq!(ua[0].to_bits(), ub[0].to_bits());
///     assert_eq!(ua[0].to_bits(), uc[0].to_bits());
/// }
/// # Ok::<(), lqgltr::Error>(())
/// ```
pub trait Stateful: Serialize + DeserializeOwned {
    /// What a blob of this type holds.
    const KIND: Kind;

    /// Why `restored` (a decoded state) cannot replace `self`: another configuration,
    /// other dimensions. `None` when it fits (sequence lengths and enum variants are
    /// compared by [`same_layout`] after this).
    fn misfit(&self, restored: &Self) -> Option<String>;

    /// The checks of the values a flat vector carries (a blob's checksum covers its
    /// values): everything the next samples read is finite, covariance factors are
    /// positive, a generator is not all zero. `NonFinite` or `InvalidValue`.
    fn check_values(&self) -> Result<()>;

    /// Move into `restored` what belongs to the object rather than to its state (a
    /// controller's event log), before `restored` replaces `self`. Nothing by default.
    fn keep_across_restore(&mut self, _restored: &mut Self) {}

    /// The complete state as a flat vector ([`to_flat`]): everything the next samples
    /// depend on, [`Stateful::state_len`] floats.
    fn state(&self) -> Vec<f64> {
        to_flat(self)
    }

    /// The length of [`Stateful::state`], fixed by the configuration for the whole run.
    fn state_len(&self) -> usize {
        flat_len(self)
    }

    /// Continue from `state` ([`Stateful::state`] of an object of the same
    /// configuration): `Shape` for the wrong length; `InvalidValue` for the state of
    /// another configuration or an entry no state can hold; `NonFinite` for NaN or
    /// infinity where the next samples read it ([`restore_flat`]). On error `self` is
    /// left as it was; a pending fault injection is dropped.
    fn set_state(&mut self, state: &[f64]) -> Result<()> {
        restore_flat(self, state)
    }

    /// The complete state as a versioned, checksummed blob ([`save`]): what pickling
    /// stores.
    fn to_state(&self) -> Result<Vec<u8>> {
        save(self)
    }

    /// Continue from a blob of [`Stateful::to_state`] of an object of the same
    /// configuration ([`restore`]); `InvalidValue` otherwise, `self` unchanged.
    fn restore_state(&mut self, blob: &[u8]) -> Result<()> {
        restore(self, blob)
    }
}

fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Encode `value` as a framed blob.
pub fn encode<T: Serialize>(kind: Kind, value: &T) -> Result<Vec<u8>> {
    let payload =
        postcard::to_allocvec(value).map_err(|e| Error::InvalidValue(format!("cannot encode the state: {e}")))?;
    let mut out = Vec::with_capacity(HEADER + payload.len() + 8);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.push(kind as u8);
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&payload);
    let sum = fnv1a(&out);
    out.extend_from_slice(&sum.to_le_bytes());
    Ok(out)
}

pub(crate) fn bad(why: &str) -> Error {
    Error::InvalidValue(format!("not a valid lqgltr state: {why}"))
}

fn version_message(found: impl std::fmt::Display) -> String {
    format!("state format version {found}, this lqgltr reads version {VERSION}")
}

/// Decode a framed blob of `kind`.
pub fn decode<T: DeserializeOwned>(kind: Kind, blob: &[u8]) -> Result<T> {
    if blob.len() < HEADER + 8 || &blob[..8] != MAGIC {
        return Err(bad("no lqgltr state header (foreign or truncated data)"));
    }
    let version = u16::from_le_bytes([blob[8], blob[9]]);
    if version != VERSION {
        return Err(bad(&version_message(version)));
    }
    if blob[10] != kind as u8 {
        return Err(bad(&format!("the state is of kind {}, expected {}", blob[10], kind as u8)));
    }
    let mut len8 = [0u8; 8];
    len8.copy_from_slice(&blob[11..19]);
    let len = u64::from_le_bytes(len8);
    let expect = (HEADER as u64).checked_add(len).and_then(|v| v.checked_add(8));
    if expect != Some(blob.len() as u64) {
        return Err(bad("wrong length (truncated or padded)"));
    }
    let body = blob.len() - 8;
    let mut sum8 = [0u8; 8];
    sum8.copy_from_slice(&blob[body..]);
    if u64::from_le_bytes(sum8) != fnv1a(&blob[..body]) {
        return Err(bad("checksum mismatch (corrupted data)"));
    }
    match postcard::take_from_bytes(&blob[HEADER..body]) {
        Ok((value, [])) => Ok(value),
        Ok((_, rest)) => Err(bad(&format!("{} bytes after the payload", rest.len()))),
        Err(e) => Err(bad(&format!("the payload does not decode ({e})"))),
    }
}

/// The complete state of `value` as a framed blob (what pickling stores).
pub fn save<T: Stateful>(value: &T) -> Result<Vec<u8>> {
    encode(T::KIND, value)
}

/// Replace `target` by the state of `blob` ([`save`] of an object that fits it);
/// `InvalidValue` otherwise, `target` unchanged.
pub fn restore<T: Stateful>(target: &mut T, blob: &[u8]) -> Result<()> {
    let restored: T = decode(T::KIND, blob)?;
    if let Some(why) = target.misfit(&restored) {
        return Err(bad(&why));
    }
    if !layout_fits(&restored, target)? {
        return Err(bad(LAYOUT_MISFIT));
    }
    let mut restored = restored;
    target.keep_across_restore(&mut restored);
    *target = restored;
    Ok(())
}

/// The state types have a flat form: no `u128`, no sequence of unknown length.
const FLAT_FORM: &str = "every field of a state has a flat form";

/// The complete state of `value` as a flat vector of [`flat_len`] entries.
pub fn to_flat<T: Stateful>(value: &T) -> Vec<f64> {
    let mut out = vec![FLAT_MAGIC, f64::from(VERSION), f64::from(T::KIND as u8)];
    flat::write(value, &mut out).expect(FLAT_FORM);
    out
}

/// The length of [`to_flat`] of `value`: fixed by its configuration (module docs).
pub fn flat_len<T: Stateful>(value: &T) -> usize {
    FLAT_HEADER + flat::count(value).expect(FLAT_FORM)
}

/// The name of every entry of [`to_flat`] of `value` (`magic`, `version`, `kind`, then
/// the field paths: `est.dg[2]`, `t.hi`, `law.variant`, `x.len`), for messages and tests.
pub fn flat_names<T: Stateful>(value: &T) -> Vec<String> {
    let mut out: Vec<String> = ["magic", "version", "kind"].map(String::from).into();
    out.extend(flat::names(value).expect(FLAT_FORM));
    out
}

/// Replace `target` by the state of `state` ([`to_flat`] of an object that fits it).
/// `Shape` for another length; `NonFinite` for NaN or infinity where an integer or
/// flag belongs, or in a value the next samples read; `InvalidValue` for another
/// header, configuration or layout, or an entry no state holds. `target` is unchanged
/// on error.
pub fn restore_flat<T: Stateful>(target: &mut T, state: &[f64]) -> Result<()> {
    let noun = T::KIND.noun();
    let not_ours = |why: &str| Error::InvalidValue(format!("the state vector is not one of this {noun}: {why}"));
    let expect = flat_len(target);
    if state.len() != expect {
        return Err(Error::Shape(format!(
            "the state vector has {} entries, a state of this {noun} has {expect}",
            state.len()
        )));
    }
    let header = [
        (FLAT_MAGIC, "the mark of an lqgltr state"),
        (f64::from(VERSION), "the format version"),
        (f64::from(T::KIND as u8), "the kind of object"),
    ];
    for (i, (want, what)) in header.into_iter().enumerate() {
        let v = state[i];
        if !v.is_finite() {
            return Err(Error::NonFinite(format!("state entry {i} ({what}) is {v}")));
        }
        if v != want {
            return Err(not_ours(&match i {
                1 => version_message(v),
                _ => format!("{what} is {v}, expected {want}"),
            }));
        }
    }
    let mut r = flat::Reader::new(&state[FLAT_HEADER..]);
    let restored: T = flat::read(&mut r).map_err(|e| {
        let pos = FLAT_HEADER.saturating_add(e.pos).min(expect - 1);
        let name = flat_names(target).get(pos).cloned().unwrap_or_default();
        match e.why {
            Why::Short => Error::Shape(format!(
                "the state vector ends early at entry {pos} ({name}): {} (its sequence lengths are not those of this {noun})",
                e.msg
            )),
            Why::NonFinite => Error::NonFinite(format!("state entry {pos} ({name}): {}", e.msg)),
            Why::Invalid => not_ours(&format!("state entry {pos} ({name}): {}", e.msg)),
        }
    })?;
    if r.remaining() != 0 {
        return Err(Error::Shape(format!(
            "the state vector has {} entries after a complete state (its sequence lengths are not those of this {noun})",
            r.remaining()
        )));
    }
    if let Some(why) = target.misfit(&restored) {
        return Err(not_ours(&why));
    }
    if !layout_fits(&restored, target)? {
        return Err(not_ours(LAYOUT_MISFIT));
    }
    restored.check_values()?;
    let mut restored = restored;
    target.keep_across_restore(&mut restored);
    *target = restored;
    Ok(())
}

/// A value of a state that the next samples read: `NonFinite` unless every entry is finite.
pub(crate) fn check_finite(what: &str, v: &[f64]) -> Result<()> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(Error::NonFinite(format!("the state's {what} holds {} (entry {i} of it)", v[i]))),
        None => Ok(()),
    }
}

const LAYOUT_MISFIT: &str = "its sizes do not fit the configuration it was restored with";

/// Same structure: sequence lengths, map keys, enum variants and the types of the
/// leaves agree (numbers' values may differ).
fn same_shape(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    use serde_json::Value as V;
    match (a, b) {
        (V::Array(x), V::Array(y)) => x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same_shape(p, q)),
        (V::Object(x), V::Object(y)) => {
            x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| same_shape(v, w)))
        }
        (V::String(x), V::String(y)) => x == y, // unit enum variants
        // NaN and infinities serialise as null (the `Option`s of a configuration are
        // compared with the configuration)
        (V::Null, _) | (_, V::Null) => true,
        (V::Number(_), V::Number(_)) | (V::Bool(_), V::Bool(_)) => true,
        _ => false,
    }
}


/// `serde` for nalgebra's `DMatrix<f64>`: the data column-major, then the sizes (the
/// fields of nalgebra's own encoding `(data, nrows, ncols)`, named). The core builds
/// nalgebra without its `std` feature, which would hand products of dynamic matrices
/// larger than 5 × 5 to `matrixmultiply`, whose kernel (FMA or not) is chosen by CPU;
/// nalgebra implements `serde` for dynamic storage only with `std`.
pub(crate) mod dmat {
    use nalgebra::DMatrix;
    use serde::de::Error as _;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize)]
    struct Out<'a> {
        data: &'a [f64],
        nrows: usize,
        ncols: usize,
    }

    #[derive(Deserialize)]
    struct In {
        data: Vec<f64>,
        nrows: usize,
        ncols: usize,
    }

    pub(crate) fn serialize<S: Serializer>(m: &DMatrix<f64>, s: S) -> std::result::Result<S::Ok, S::Error> {
        Out { data: m.as_slice(), nrows: m.nrows(), ncols: m.ncols() }.serialize(s)
    }

    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<DMatrix<f64>, D::Error> {
        let In { data, nrows: r, ncols: c } = In::deserialize(d)?;
        if r.checked_mul(c) != Some(data.len()) {
            return Err(D::Error::custom(format!("a {r}x{c} matrix with {} entries", data.len())));
        }
        Ok(DMatrix::from_vec(r, c, data))
    }
}


/// `serde` for an `Option<f64>` that comes and goes during a run (the probing
/// generator's cached normal deviate): a presence flag and the value (0 when absent),
/// one shape either way, so that the flat vector's length does not change.
pub(crate) mod opt_f64 {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub(crate) fn serialize<S: Serializer>(v: &Option<f64>, s: S) -> std::result::Result<S::Ok, S::Error> {
        (v.is_some(), v.unwrap_or(0.0)).serialize(s)
    }

    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<Option<f64>, D::Error> {
        let (present, v): (bool, f64) = Deserialize::deserialize(d)?;
        Ok(present.then_some(v))
    }
}

/// Do `restored` and `fresh` have the same layout? (`Err` only if either cannot be
/// inspected.)
fn layout_fits<T: Serialize>(restored: &T, fresh: &T) -> Result<bool> {
    match (serde_json::to_value(restored), serde_json::to_value(fresh)) {
        (Ok(a), Ok(b)) => Ok(same_shape(&a, &b)),
        _ => Err(bad("the state cannot be inspected")),
    }
}

/// `restored` has the layout of `fresh` (built from the same configuration).
pub fn same_layout<T: Serialize>(restored: &T, fresh: &T) -> Result<()> {
    if layout_fits(restored, fresh)? {
        Ok(())
    } else {
        Err(bad(LAYOUT_MISFIT))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roundtrip_and_refusals() {
        let v: Vec<f64> = vec![1.0, f64::NAN, -0.0, f64::INFINITY];
        let blob = encode(Kind::Estimator, &v).unwrap();
        let back: Vec<f64> = decode(Kind::Estimator, &blob).unwrap();
        assert_eq!(back.len(), 4);
        assert!(back[1].is_nan() && back[2].to_bits() == (-0.0f64).to_bits() && back[3] == f64::INFINITY);
        assert!(decode::<Vec<f64>>(Kind::Controller, &blob).is_err());
        for cut in 0..blob.len() {
            assert!(decode::<Vec<f64>>(Kind::Estimator, &blob[..cut]).is_err());
        }
        for i in 0..blob.len() {
            let mut b = blob.clone();
            b[i] ^= 0x10;
            assert!(decode::<Vec<f64>>(Kind::Estimator, &b).is_err(), "flip at {i}");
        }
        assert!(decode::<Vec<f64>>(Kind::Estimator, b"garbage").is_err());
        assert!(same_layout(&vec![1.0, 2.0], &vec![3.0, 4.0]).is_ok());
        assert!(same_layout(&vec![1.0, 2.0], &vec![3.0]).is_err());
    }
}

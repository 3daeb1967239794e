//! Versioned binary state of the core's stateful objects ([`Controller`],
//! [`Estimator`], [`MimoController`], [`MimoEstimator`]): what Python's pickling stores,
//! so that a restored object continues bit for bit.
//!
//! Every field is covered by a `serde` derive on its struct (a field added later needs
//! nothing but that derive). The encoding is `bincode` (fixed-width little-endian) in a
//! frame:
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `LQGLTRS\0` |
//! | 2 | format version ([`VERSION`], little-endian) |
//! | 1 | kind (1 = controller, 2 = estimator, 3 = multivariable controller, 4 = multivariable estimator) |
//! | 8 | payload length |
//! | n | payload (bincode) |
//! | 8 | FNV-1a 64 checksum of everything before it |
//!
//! [`decode`] refuses a blob with another magic, version or kind, a wrong length or
//! checksum, or a payload that does not decode ([`Error::InvalidValue`], never a
//! panic); [`same_layout`] then compares the decoded object with a freshly built one of
//! the same configuration (every sequence length, map key and enum variant), so that a
//! blob that decodes but does not fit its configuration is refused too.
//!
//! [`Controller`]: crate::adaptive::Controller
//! [`Estimator`]: crate::estimate::Estimator
//! [`MimoController`]: crate::mimo::MimoController
//! [`MimoEstimator`]: crate::mimo::MimoEstimator

use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::{Error, Result};

/// Format version of the frame and payload (2: the estimators carry their data limit).
pub const VERSION: u16 = 2;
const MAGIC: &[u8; 8] = b"LQGLTRS\0";
const HEADER: usize = 8 + 2 + 1 + 8;

/// What a blob holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    Controller = 1,
    Estimator = 2,
    /// [`crate::mimo::MimoController`] (kinds 1 and 2 are unchanged by its addition).
    MimoController = 3,
    /// [`crate::mimo::MimoEstimator`].
    MimoEstimator = 4,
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
    let payload = bincode::serialize(value).map_err(|e| Error::InvalidValue(format!("cannot encode the state: {e}")))?;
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

/// Decode a framed blob of `kind`.
pub fn decode<T: DeserializeOwned>(kind: Kind, blob: &[u8]) -> Result<T> {
    if blob.len() < HEADER + 8 || &blob[..8] != MAGIC {
        return Err(bad("no lqgltr state header (foreign or truncated data)"));
    }
    let version = u16::from_le_bytes([blob[8], blob[9]]);
    if version != VERSION {
        return Err(bad(&format!("state format version {version}, this lqgltr reads version {VERSION}")));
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
    bincode::deserialize(&blob[HEADER..body]).map_err(|e| bad(&format!("the payload does not decode ({e})")))
}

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
        // NaN/inf serialise as null; an Option (a fault-injected θ, a cached normal
        // deviate) may be set in one and not the other
        (V::Null, _) | (_, V::Null) => true,
        (V::Number(_), V::Number(_)) | (V::Bool(_), V::Bool(_)) => true,
        _ => false,
    }
}


/// `serde` for nalgebra's `DMatrix<f64>`, in nalgebra's own encoding `(data, nrows,
/// ncols)` with the data column-major (blobs written before are read unchanged). The core
/// builds nalgebra without its `std` feature, which would hand products of dynamic
/// matrices larger than 5 × 5 to `matrixmultiply`, whose kernel (FMA or not) is chosen by
/// CPU; nalgebra implements `serde` for dynamic storage only with `std`.
pub(crate) mod dmat {
    use nalgebra::DMatrix;
    use serde::de::Error as _;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub(crate) fn serialize<S: Serializer>(m: &DMatrix<f64>, s: S) -> std::result::Result<S::Ok, S::Error> {
        (m.as_slice(), m.nrows(), m.ncols()).serialize(s)
    }

    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<DMatrix<f64>, D::Error> {
        let (data, r, c): (Vec<f64>, usize, usize) = Deserialize::deserialize(d)?;
        if r.checked_mul(c) != Some(data.len()) {
            return Err(D::Error::custom(format!("a {r}x{c} matrix with {} entries", data.len())));
        }
        Ok(DMatrix::from_vec(r, c, data))
    }
}

/// `serde` for `DVector<f64>` as [`dmat`]: nalgebra's `(data, nrows, ())`.
pub(crate) mod dvec {
    use nalgebra::DVector;
    use serde::de::Error as _;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub(crate) fn serialize<S: Serializer>(v: &DVector<f64>, s: S) -> std::result::Result<S::Ok, S::Error> {
        (v.as_slice(), v.nrows(), ()).serialize(s)
    }

    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<DVector<f64>, D::Error> {
        let (data, r, ()): (Vec<f64>, usize, ()) = Deserialize::deserialize(d)?;
        if r != data.len() {
            return Err(D::Error::custom(format!("a vector of {r} with {} entries", data.len())));
        }
        Ok(DVector::from_vec(data))
    }
}

/// `serde` for `Option<DMatrix<f64>>` as [`dmat`].
pub(crate) mod opt_dmat {
    use nalgebra::DMatrix;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize, Deserialize)]
    struct Wrap(#[serde(with = "super::dmat")] DMatrix<f64>);

    pub(crate) fn serialize<S: Serializer>(m: &Option<DMatrix<f64>>, s: S) -> std::result::Result<S::Ok, S::Error> {
        m.as_ref().map(|m| Wrap(m.clone())).serialize(s)
    }

    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<Option<DMatrix<f64>>, D::Error> {
        Ok(Option::<Wrap>::deserialize(d)?.map(|w| w.0))
    }
}

/// `restored` has the layout of `fresh` (built from the same configuration).
pub fn same_layout<T: Serialize>(restored: &T, fresh: &T) -> Result<()> {
    let (Ok(a), Ok(b)) = (serde_json::to_value(restored), serde_json::to_value(fresh)) else {
        return Err(bad("the state cannot be inspected"));
    };
    if same_shape(&a, &b) {
        Ok(())
    } else {
        Err(bad("its sizes do not fit the configuration it was restored with"))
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

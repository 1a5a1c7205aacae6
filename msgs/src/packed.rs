//! Number vectors that travel as one byte string, each number's little-endian bytes, instead
//! of number by number. serde hands a sequence to the codec one element at a time; for the
//! hundreds of numbers of a trajectory or a tick that per-element cost was most of a message's
//! decoding (a trajectory's one-way latency over the bus: BENCHMARKS.md section 2). Use with
//! `#[serde(with = "crate::packed::f64s")]` (or `u32s`, `u16s`); the length is checked to be a
//! multiple of one number's, the numbers themselves by each message's `Validate` (NaN and
//! infinity are errors there). A borrowed message can keep the byte string and read it with
//! [`numbers`] (the plant's tick: HISTORY.md 3.6).

/// A number that travels as its little-endian bytes.
pub(crate) trait LeNumber: bytemuck::Pod {
    const BYTES: usize = std::mem::size_of::<Self>();
    /// `chunk` is exactly [`Self::BYTES`] long.
    fn from_le_chunk(chunk: &[u8]) -> Self;
    fn extend_le(self, out: &mut Vec<u8>);
}

macro_rules! le_number {
    ($($number:ty),*) => {$(
        impl LeNumber for $number {
            fn from_le_chunk(chunk: &[u8]) -> Self {
                let mut bytes = [0u8; std::mem::size_of::<$number>()];
                bytes.copy_from_slice(chunk);
                <$number>::from_le_bytes(bytes)
            }
            fn extend_le(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
        }
    )*};
}
le_number!(f64, u32, u16);

/// The numbers of a byte string of [`LeNumber`]s, or `None` if its length is not a multiple
/// of one number's.
pub(crate) fn numbers<T: LeNumber>(bytes: &[u8]) -> Option<impl ExactSizeIterator<Item = T> + '_> {
    bytes
        .len()
        .is_multiple_of(T::BYTES)
        .then(|| bytes.chunks_exact(T::BYTES).map(T::from_le_chunk))
}

/// The number at `index` of a byte string of [`LeNumber`]s, if there is one.
pub(crate) fn number_at<T: LeNumber>(bytes: &[u8], index: usize) -> Option<T> {
    let start = index.checked_mul(T::BYTES)?;
    bytes.get(start..start + T::BYTES).map(T::from_le_chunk)
}

fn serialize_numbers<T: LeNumber, S: serde::Serializer>(
    values: &[T],
    serializer: S,
) -> Result<S::Ok, S::Error> {
    if cfg!(target_endian = "little") {
        // The numbers' memory is already the wire's bytes.
        serializer.serialize_bytes(bytemuck::cast_slice(values))
    } else {
        let mut bytes = Vec::with_capacity(values.len() * T::BYTES);
        values.iter().for_each(|v| v.extend_le(&mut bytes));
        serializer.serialize_bytes(&bytes)
    }
}

fn deserialize_numbers<'de, T: LeNumber, D: serde::Deserializer<'de>>(
    deserializer: D,
) -> Result<Vec<T>, D::Error> {
    deserializer.deserialize_bytes(PackedVisitor(std::marker::PhantomData))
}

struct PackedVisitor<T>(std::marker::PhantomData<T>);

impl<T: LeNumber> serde::de::Visitor<'_> for PackedVisitor<T> {
    type Value = Vec<T>;

    fn expecting(&self, formatter: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            formatter,
            "a byte string of {}-byte little-endian numbers",
            T::BYTES
        )
    }

    fn visit_bytes<E: serde::de::Error>(self, bytes: &[u8]) -> Result<Vec<T>, E> {
        match numbers(bytes) {
            Some(values) => Ok(values.collect()),
            None => Err(E::invalid_length(bytes.len(), &self)),
        }
    }
}

macro_rules! packed_module {
    ($module:ident, $number:ty) => {
        pub(crate) mod $module {
            pub fn serialize<S: serde::Serializer>(
                values: &[$number],
                serializer: S,
            ) -> Result<S::Ok, S::Error> {
                super::serialize_numbers(values, serializer)
            }

            pub fn deserialize<'de, D: serde::Deserializer<'de>>(
                deserializer: D,
            ) -> Result<Vec<$number>, D::Error> {
                super::deserialize_numbers(deserializer)
            }
        }
    };
}
packed_module!(f64s, f64);
packed_module!(u32s, u32);
packed_module!(u16s, u16);

#[cfg(test)]
mod tests {
    use serde::{Deserialize, Serialize};

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct Numbers {
        #[serde(with = "super::f64s")]
        values: Vec<f64>,
    }

    #[test]
    fn numbers_go_through_as_bytes_and_come_back_exactly() {
        let numbers = Numbers {
            values: vec![0.0, -1.5, 1e-300, f64::MAX, std::f64::consts::PI],
        };
        let config = bincode::config::standard();
        let bytes = bincode::serde::encode_to_vec(&numbers, config).expect("encodes");
        // One length, then 8 bytes a number.
        assert_eq!(bytes.len(), 1 + 8 * numbers.values.len());
        let (back, used): (Numbers, usize) =
            bincode::serde::decode_from_slice(&bytes, config).expect("decodes");
        assert_eq!(used, bytes.len());
        assert_eq!(back, numbers);
    }

    #[test]
    fn a_length_that_is_not_a_multiple_of_eight_is_an_error() {
        let config = bincode::config::standard();
        let bytes =
            bincode::serde::encode_to_vec(serde_bytes_of(&[1, 2, 3]), config).expect("encodes");
        let decoded: Result<(Numbers, usize), _> =
            bincode::serde::decode_from_slice(&bytes, config);
        assert!(decoded.is_err());
    }

    /// A struct of one byte-string field, the shape `Numbers` has on the wire.
    fn serde_bytes_of(bytes: &[u8]) -> impl Serialize + '_ {
        struct Bytes<'a>(&'a [u8]);
        impl Serialize for Bytes<'_> {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_bytes(self.0)
            }
        }
        (Bytes(bytes),)
    }
}

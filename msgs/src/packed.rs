//! `Vec<f64>` fields that travel as one byte string, eight little-endian bytes a number, instead
//! of number by number. serde hands a sequence to the codec one element at a time; for the
//! hundreds of numbers of a trajectory or a tick that per-element cost was most of a message's
//! decoding (a trajectory's one-way latency over the bus: BENCHMARKS.md section 2). Use with
//! `#[serde(with = "crate::packed::f64s")]`; the length is checked to be a multiple of eight,
//! the numbers themselves by each message's `Validate` (NaN and infinity are errors there).

pub(crate) mod f64s {
    use serde::de::{self, Deserializer, Visitor};
    use serde::Serializer;

    const BYTES: usize = std::mem::size_of::<f64>();

    pub fn serialize<S: Serializer>(values: &[f64], serializer: S) -> Result<S::Ok, S::Error> {
        if cfg!(target_endian = "little") {
            // The numbers' memory is already the wire's bytes.
            serializer.serialize_bytes(bytemuck::cast_slice(values))
        } else {
            let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
            serializer.serialize_bytes(&bytes)
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<Vec<f64>, D::Error> {
        deserializer.deserialize_bytes(PackedVisitor)
    }

    struct PackedVisitor;

    impl Visitor<'_> for PackedVisitor {
        type Value = Vec<f64>;

        fn expecting(&self, formatter: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            formatter.write_str("a byte string of little-endian f64 values")
        }

        fn visit_bytes<E: de::Error>(self, bytes: &[u8]) -> Result<Vec<f64>, E> {
            if !bytes.len().is_multiple_of(BYTES) {
                return Err(E::invalid_length(bytes.len(), &self));
            }
            let values = bytes
                .chunks_exact(BYTES)
                .map(|chunk| {
                    let mut number = [0u8; BYTES];
                    number.copy_from_slice(chunk);
                    f64::from_le_bytes(number)
                })
                .collect();
            Ok(values)
        }
    }
}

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

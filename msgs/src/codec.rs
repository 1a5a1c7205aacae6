//! The single codec of the project: bincode (standard config) around a protocol-version header.

use serde::{Deserialize, Serialize};

/// Bumped whenever a message layout changes; travels first in every message.
/// 2: self-triggered controllers (`StepReport::hold_ticks` and `consistency_active`) and
/// ancillary plans.
/// 6: the tick's vessel ids and state ends travel as byte strings too, so agents read the
/// tick in place (`plant_to_agent::PlantTickView`).
/// 7: plug-in kinds (`KindSetup`: a controller's or a model's section as the kind's own
/// bytes), and the agent's setup carries the input bound and the broadcast extension.
/// 8: a plug-in model's setup carries its disturbance dimension.
/// 9: a model setup carries the vessel's own parameters, an agent's
/// its place in the fleet and its neighbours' parameters; the ancillary plan and its summary
/// are generic (a mean input per component).
/// 10: a trajectory carries the instant its sender published it (`Trajectory::published_ns`),
/// a tick its instant (`PlantTick::instant_ns`), an answer when it was sent (`sent_ns`); a
/// real-time tick's timing says when its sleepers were woken; agents and the plant report
/// their CPU time.
/// 11: compute budgets per step: the agent's setup carries its budget
/// (`AgentSetup::step_budget_us`), a step report whether the step missed it
/// (`StepReport::budget_missed`), an agent's totals how many did (`AgentTotals::budget_misses`);
/// a scripted fault names every agent it acts on (`ScriptedFault::agents`: a process fault
/// takes every agent of a grouped process).
pub const PROTOCOL_VERSION: u16 = 11;

/// Upper bound on any decoded allocation, so a hostile length prefix cannot exhaust memory.
const MAX_MESSAGE_BYTES: usize = 64 * 1024 * 1024;

type Config = bincode::config::Configuration<
    bincode::config::LittleEndian,
    bincode::config::Varint,
    bincode::config::Limit<MAX_MESSAGE_BYTES>,
>;

fn config() -> Config {
    bincode::config::standard().with_limit::<MAX_MESSAGE_BYTES>()
}

/// A message whose content can be checked beyond what its type says (finite numbers,
/// consistent lengths). [`decode`] runs it on every message it returns.
pub trait Validate {
    fn validate(&self) -> Result<(), ValidationError>;
}

/// Why a decoded message was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct ValidationError {
    pub field: &'static str,
    pub reason: String,
}

impl ValidationError {
    pub fn new(field: &'static str, reason: impl Into<String>) -> Self {
        Self {
            field,
            reason: reason.into(),
        }
    }
}

/// Every way [`decode`] refuses a payload.
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    #[error("protocol version {found}, expected {expected}")]
    Version { found: u16, expected: u16 },
    #[error("malformed message: {0}")]
    Malformed(String),
    #[error("{0} trailing bytes after the message")]
    TrailingBytes(usize),
    #[error("invalid message: {0}")]
    Invalid(#[from] ValidationError),
}

/// Encodes `message` with the protocol version in front.
pub fn encode<T: Serialize>(message: &T) -> Vec<u8> {
    let mut buffer = Vec::new();
    encode_into(message, &mut buffer);
    buffer
}

/// Encodes into a caller-owned buffer (cleared first), so hot loops reuse one allocation.
pub fn encode_into<T: Serialize>(message: &T, buffer: &mut Vec<u8>) {
    buffer.clear();
    // Serialising plain data into a Vec cannot fail: no I/O, no maps with non-string keys, and
    // every message is far below the size limit. A failure here is a programming error.
    bincode::serde::encode_into_std_write((PROTOCOL_VERSION, message), buffer, config())
        .expect("a message of this crate always encodes into a Vec");
}

/// The encoded size of `message` in bytes, to size shared memory for messages like it.
pub fn encoded_len<T: Serialize>(message: &T) -> usize {
    encode(message).len()
}

/// The message's bytes after its protocol version, which must be this crate's.
fn body_of(bytes: &[u8]) -> Result<&[u8], DecodeError> {
    let (version, used): (u16, usize) = bincode::serde::decode_from_slice(bytes, config())
        .map_err(|e| DecodeError::Malformed(e.to_string()))?;
    if version != PROTOCOL_VERSION {
        return Err(DecodeError::Version {
            found: version,
            expected: PROTOCOL_VERSION,
        });
    }
    Ok(&bytes[used..])
}

/// Decodes one message: version first, then the body, then no trailing bytes, then [`Validate`].
/// A message type that borrows from `bytes` (a view such as
/// [`crate::plant_to_agent::PlantTickView`]) reads it in place.
pub fn decode<'a, T: Deserialize<'a> + Validate>(bytes: &'a [u8]) -> Result<T, DecodeError> {
    let body = body_of(bytes)?;
    // The borrowing decoder hands byte strings (the packed numbers) to the visitor in place;
    // the owning one would first copy each into a `Vec<u8>` of its own.
    let (message, body_used): (T, usize) = bincode::serde::borrow_decode_from_slice(body, config())
        .map_err(|e| DecodeError::Malformed(e.to_string()))?;
    if body_used != body.len() {
        return Err(DecodeError::TrailingBytes(body.len() - body_used));
    }
    message.validate()?;
    Ok(message)
}

/// Reads only the first fields of a message (`T` names them, in order: an address such as
/// [`crate::coordinator_to_all::SetupAddress`]), after checking the version, and ignores the
/// rest. Not a decode: it validates nothing beyond what `T`'s own types check, and says only
/// which message to [`decode`] strictly, so that a process finds its own among many without
/// decoding them all.
pub fn peek<'a, T: Deserialize<'a>>(bytes: &'a [u8]) -> Result<T, DecodeError> {
    bincode::serde::borrow_decode_from_slice(body_of(bytes)?, config())
        .map(|(address, _)| address)
        .map_err(|e| DecodeError::Malformed(e.to_string()))
}

/// Encodes a kind's parameter section for [`crate::coordinator_to_all::KindSetup`]: the same
/// codec as the messages, without a version of its own (the message around it has one).
pub fn encode_section<T: Serialize>(section: &T) -> Vec<u8> {
    // As in `encode_into`: plain data into a Vec cannot fail.
    bincode::serde::encode_to_vec(section, config())
        .expect("a parameter section always encodes into a Vec")
}

/// Decodes a kind's parameter section strictly: the whole of `bytes`, nothing left over. The
/// kind checks the values (its `build` refuses what it cannot run).
pub fn decode_section<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T, DecodeError> {
    let (section, used): (T, usize) = bincode::serde::decode_from_slice(bytes, config())
        .map_err(|e| DecodeError::Malformed(e.to_string()))?;
    if used != bytes.len() {
        return Err(DecodeError::TrailingBytes(bytes.len() - used));
    }
    Ok(section)
}

/// Checks that every value is finite; `field` names the message field in the error.
pub(crate) fn check_finite(
    field: &'static str,
    values: impl IntoIterator<Item = impl std::borrow::Borrow<f64>>,
) -> Result<(), ValidationError> {
    match values.into_iter().position(|v| !v.borrow().is_finite()) {
        None => Ok(()),
        Some(index) => Err(ValidationError::new(
            field,
            format!("element {index} is not finite"),
        )),
    }
}

//! The FMU state (`fmi2FMUstate`) as plain data, and its serialized form.
//!
//! A snapshot holds everything that makes one instance's simulation differ
//! from another's, that is everything that decides its later outputs and
//! log messages: parameters, inputs, the model state with the controller's
//! memory, the clock and the lifecycle state. Never names, callbacks or
//! pointers; the instance's logger and identity stay with the instance it
//! is restored into.
//!
//! # Serialized form (format version 2)
//!
//! All integers and reals little-endian; reals are IEEE 754 binary64.
//!
//! | bytes | field |
//! |---|---|
//! | 8 | magic `PHHSSTAT` |
//! | 2 | format version (u16) = 2 |
//! | 2 | GUID length in bytes (u16) |
//! | n | GUID (ASCII, as in `modelDescription.xml`) |
//! | 4 | payload length in bytes (u32) |
//! | | the payload, in sections: |
//! | 1 | the instance: lifecycle state (u8, [`Lifecycle`] index) |
//! | 8 | current time, ticks of 1 ns (i64) |
//! | 8 | start time, ticks (i64) |
//! | 1 | stop time defined (u8, 0 or 1) |
//! | 8 | stop time, ticks (i64; 0 when undefined) |
//! | | the parameters: every parameter of the variable table in value reference order, by type: |
//! | 4 | an Enumeration (i32; `control.mode`, `control.cycle`) |
//! | 8 | a Real (the 19 Real parameters) |
//! | | the inputs: every input of the table in value reference order |
//! | 8 | each (the 4 Real inputs) |
//! | | the model state: every state output of the table in value reference order |
//! | 8 | each (gas volume, stored energy and the 8 cumulative energies) |
//! | 31 | the controller's memory ([`ControlMemory`], not an FMI variable): its own layout, in [`memory`] |
//! | 8 | checksum: the first 8 bytes of the SHA-256 of all bytes before it |
//!
//! The payload is 329 bytes with the table of this build. The variable table
//! fixes the layout of the three table sections, so a new variable needs no
//! change here: an Integer parameter would take 4 bytes like an
//! Enumeration, a String parameter a u32 length and its UTF-8 bytes (the
//! payload length states the total). State that is not an FMI variable
//! follows as sections of its own, each with a new format version: version
//! 2 added the controller's memory (version 1 ended with the model state).
//!
//! A blob of another version is refused with the reason: a version-1 blob
//! lacks the controller's memory, and a `dpSchedule` run restored from it
//! would not continue as the saved one.
//!
//! The GUID ties a blob to the interface and tables it was written with: a
//! blob from another build (another table, so another layout) is refused
//! rather than misread. The checksum catches what no range check can: a blob
//! altered in storage or transit whose altered values still look plausible.

use sha2::{Digest, Sha256};

use crate::model::{ControlMemory, Energies, Inputs, Params, State};
use crate::variables::{names, state_values, Access, VARIABLES};

use super::clock::{Clock, MAX_TIME_S, TICKS_PER_SECOND};
use super::lifecycle::{Function, Lifecycle};

mod memory;

pub use memory::CONTROL_MEMORY_LEN;

pub const MAGIC: &[u8; 8] = b"PHHSSTAT";
pub const FORMAT_VERSION: u16 = 2;

/// Size of the checksum that ends a serialized state.
pub const CHECKSUM_LEN: usize = 8;

/// Where the payload starts in a blob with a GUID of `guid_len` bytes.
pub fn payload_offset(guid_len: usize) -> usize {
    MAGIC.len() + 2 + 2 + guid_len + 4
}

/// The checksum of `bytes`: the first [`CHECKSUM_LEN`] bytes of their SHA-256.
fn checksum(bytes: &[u8]) -> [u8; CHECKSUM_LEN] {
    let digest = Sha256::digest(bytes);
    let mut out = [0; CHECKSUM_LEN];
    out.copy_from_slice(&digest[..CHECKSUM_LEN]);
    out
}

/// One saved FMU state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Snapshot {
    pub lifecycle: Lifecycle,
    pub clock: Clock,
    pub params: Params,
    pub inputs: Inputs,
    pub model_state: State,
}

/// Writes `snapshot` for an FMU with GUID `guid`.
pub fn encode(snapshot: &Snapshot, guid: &str) -> Vec<u8> {
    let mut payload = Vec::with_capacity(512);
    write_instance(&mut payload, snapshot);
    write_parameters(&mut payload, &snapshot.params);
    write_inputs(&mut payload, &snapshot.inputs);
    write_model_state(&mut payload, &snapshot.model_state);
    memory::write(&mut payload, &snapshot.model_state.control);
    let mut out = Vec::with_capacity(payload_offset(guid.len()) + payload.len() + CHECKSUM_LEN);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    let guid_len = u16::try_from(guid.len()).expect("a GUID is far shorter than 64 KiB");
    out.extend_from_slice(&guid_len.to_le_bytes());
    out.extend_from_slice(guid.as_bytes());
    let payload_len = u32::try_from(payload.len()).expect("a snapshot is far shorter than 4 GiB");
    out.extend_from_slice(&payload_len.to_le_bytes());
    out.extend_from_slice(&payload);
    let sum = checksum(&out);
    out.extend_from_slice(&sum);
    out
}

/// The section of the instance: lifecycle state and clock.
fn write_instance(out: &mut Vec<u8>, snapshot: &Snapshot) {
    let clock = &snapshot.clock;
    out.push(snapshot.lifecycle as u8);
    out.extend_from_slice(&clock.now_ticks.to_le_bytes());
    out.extend_from_slice(&clock.start_ticks.to_le_bytes());
    out.push(u8::from(clock.stop_ticks.is_some()));
    out.extend_from_slice(&clock.stop_ticks.unwrap_or(0).to_le_bytes());
}

/// The section of the parameters, from the variable table.
fn write_parameters(out: &mut Vec<u8>, params: &Params) {
    for v in VARIABLES {
        match v.access {
            Access::EnumParameter(_, _, get, _) => {
                out.extend_from_slice(&get(params).to_le_bytes())
            }
            Access::RealParameter(_, get, _) => out.extend_from_slice(&get(params).to_le_bytes()),
            _ => {}
        }
    }
}

/// The section of the inputs, from the variable table.
fn write_inputs(out: &mut Vec<u8>, inputs: &Inputs) {
    for v in VARIABLES {
        if let Access::RealInput(_, get, _) = v.access {
            out.extend_from_slice(&get(inputs).to_le_bytes());
        }
    }
}

/// The section of the model state: the state outputs of the variable table.
/// (The controller's memory is not among them: it is the next section.)
fn write_model_state(out: &mut Vec<u8>, state: &State) {
    for value in state_values(state) {
        out.extend_from_slice(&value.to_le_bytes());
    }
}

/// Reads fields off a byte slice, checking every length.
struct Reader<'a> {
    bytes: &'a [u8],
    offset: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        let end = self
            .offset
            .checked_add(n)
            .filter(|&e| e <= self.bytes.len());
        let Some(end) = end else {
            return Err(format!(
                "serialized FMU state is truncated: {what} needs {n} bytes at offset {}, but the state has {} bytes",
                self.offset,
                self.bytes.len()
            ));
        };
        let field = &self.bytes[self.offset..end];
        self.offset = end;
        Ok(field)
    }

    fn array<const N: usize>(&mut self, what: &str) -> Result<[u8; N], String> {
        let field = self.take(N, what)?;
        Ok(field.try_into().expect("take returns exactly N bytes"))
    }

    fn u8(&mut self, what: &str) -> Result<u8, String> {
        Ok(self.array::<1>(what)?[0])
    }

    fn u16(&mut self, what: &str) -> Result<u16, String> {
        Ok(u16::from_le_bytes(self.array(what)?))
    }

    fn u32(&mut self, what: &str) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.array(what)?))
    }

    fn i32(&mut self, what: &str) -> Result<i32, String> {
        Ok(i32::from_le_bytes(self.array(what)?))
    }

    fn i64(&mut self, what: &str) -> Result<i64, String> {
        Ok(i64::from_le_bytes(self.array(what)?))
    }

    /// A Real, which must be finite.
    fn real(&mut self, what: &str) -> Result<f64, String> {
        let value = f64::from_le_bytes(self.array(what)?);
        if value.is_finite() {
            Ok(value)
        } else {
            Err(format!("serialized FMU state has a non-finite {what}"))
        }
    }
}

/// Reads a blob written by [`encode`] for the FMU with GUID `guid`, checking
/// its framing and that the values it holds could have come from an instance.
pub fn decode(bytes: &[u8], guid: &str) -> Result<Snapshot, String> {
    let mut r = Reader { bytes, offset: 0 };
    if r.take(MAGIC.len(), "the magic")? != MAGIC {
        return Err("serialized FMU state does not start with the PHHS magic bytes".to_owned());
    }
    let version = r.u16("the format version")?;
    if version == 1 {
        return Err(format!(
            "serialized FMU state has format version 1, written by an earlier build that did not save the \
             controller's memory (the latched dpSchedule decision, the notices raised), so it cannot \
             continue as the saved run; this FMU reads version {FORMAT_VERSION}: save the state again \
             with this build"
        ));
    }
    if version != FORMAT_VERSION {
        return Err(format!(
            "serialized FMU state has format version {version}; this FMU reads version {FORMAT_VERSION}"
        ));
    }
    let guid_len = usize::from(r.u16("the GUID length")?);
    let blob_guid = r.take(guid_len, "the GUID")?;
    if blob_guid != guid.as_bytes() {
        return Err(format!(
            "serialized FMU state was written by an FMU with GUID {}, not {guid}",
            String::from_utf8_lossy(blob_guid)
        ));
    }
    let payload_len = r.u32("the payload length")? as usize;
    let remaining = bytes.len() - r.offset;
    if remaining.checked_sub(CHECKSUM_LEN) != Some(payload_len) {
        return Err(format!(
            "serialized FMU state declares a payload of {payload_len} bytes, but {remaining} bytes of payload and checksum follow; {} expected",
            payload_len.saturating_add(CHECKSUM_LEN)
        ));
    }
    // The payload alone, with offsets still counted from the blob's start.
    let mut payload = Reader {
        bytes: &bytes[..r.offset + payload_len],
        offset: r.offset,
    };
    let snapshot = decode_payload(&mut payload)?;
    let left_over = payload.bytes.len() - payload.offset;
    if left_over != 0 {
        return Err(format!(
            "serialized FMU state has {left_over} bytes after its last section; format version {FORMAT_VERSION} ends there"
        ));
    }
    validate(&snapshot)?;
    // Checked last so that a value out of range is named as such; any other
    // alteration is caught here.
    let (sealed, sum) = bytes.split_at(bytes.len() - CHECKSUM_LEN);
    if sum != checksum(sealed) {
        return Err(
            "serialized FMU state fails its checksum: the bytes were altered after fmi2SerializeFMUstate wrote them"
                .to_owned(),
        );
    }
    Ok(snapshot)
}

fn decode_payload(r: &mut Reader) -> Result<Snapshot, String> {
    let (lifecycle, clock) = read_instance(r)?;
    let params = read_parameters(r)?;
    let inputs = read_inputs(r)?;
    let mut model_state = read_model_state(r)?;
    model_state.control = memory::read(r)?;
    Ok(Snapshot {
        lifecycle,
        clock,
        params,
        inputs,
        model_state,
    })
}

fn read_instance(r: &mut Reader) -> Result<(Lifecycle, Clock), String> {
    let lifecycle_index = r.u8("lifecycle state")?;
    let lifecycle = Lifecycle::from_index(lifecycle_index).ok_or_else(|| {
        format!("serialized FMU state has an unknown lifecycle state {lifecycle_index}")
    })?;
    let now_ticks = r.i64("current time")?;
    let start_ticks = r.i64("start time")?;
    let stop_defined = r.u8("stop time flag")?;
    let stop_ticks = r.i64("stop time")?;
    let stop_ticks = match stop_defined {
        0 if stop_ticks == 0 => None,
        0 => {
            return Err("serialized FMU state has a stop time although none is defined".to_owned())
        }
        1 => Some(stop_ticks),
        other => {
            return Err(format!(
                "serialized FMU state has stop time flag {other}; 0 or 1 expected"
            ))
        }
    };
    let clock = Clock {
        now_ticks,
        start_ticks,
        stop_ticks,
    };
    Ok((lifecycle, clock))
}

/// The parameters in the order [`write_parameters`] wrote them; each is
/// set, so nothing of the defaults they start from is left.
fn read_parameters(r: &mut Reader) -> Result<Params, String> {
    let mut params = Params::default();
    for v in VARIABLES {
        match v.access {
            Access::EnumParameter(_, t, _, set) => {
                let value = r.i32(v.name)?;
                if !set(&mut params, value) {
                    return Err(format!(
                        "serialized FMU state has {} = {value}, not an item of {}",
                        v.name, t.name
                    ));
                }
            }
            Access::RealParameter(_, _, set) => set(&mut params, r.real(v.name)?),
            _ => {}
        }
    }
    Ok(params)
}

fn read_inputs(r: &mut Reader) -> Result<Inputs, String> {
    let mut inputs = Inputs::default();
    for v in VARIABLES {
        if let Access::RealInput(_, _, set) = v.access {
            set(&mut inputs, r.real(v.name)?);
        }
    }
    Ok(inputs)
}

fn read_model_state(r: &mut Reader) -> Result<State, String> {
    let mut state = State {
        gas_volume_m3: 0.0,
        stored_energy_j: 0.0,
        energy: Energies::default(),
        control: ControlMemory::default(),
    };
    for v in VARIABLES {
        if let Access::StateOutput(_, set) = v.access {
            set(&mut state, r.real(v.name)?);
        }
    }
    Ok(state)
}

/// Values a snapshot taken from an instance always satisfies.
fn validate(s: &Snapshot) -> Result<(), String> {
    if !Function::GetFmuState.allowed_in().contains(s.lifecycle) {
        return Err(format!(
            "serialized FMU state is in lifecycle state {}, in which no FMU state can be taken",
            s.lifecycle.name()
        ));
    }
    let max_ticks = (MAX_TIME_S * TICKS_PER_SECOND) as i64;
    let times = [
        Some(s.clock.now_ticks),
        Some(s.clock.start_ticks),
        s.clock.stop_ticks,
    ];
    // `unsigned_abs`: `i64::MIN.abs()` overflows (a panic in debug builds, a
    // negative number that passes the check in release builds).
    if times
        .into_iter()
        .flatten()
        .any(|t| t.unsigned_abs() > max_ticks.unsigned_abs())
    {
        return Err(format!(
            "serialized FMU state has a time beyond +-{MAX_TIME_S} s"
        ));
    }
    let clock = &s.clock;
    let out_of_order = clock.now_ticks < clock.start_ticks
        || clock
            .stop_ticks
            .is_some_and(|stop| stop < clock.start_ticks || clock.now_ticks > stop);
    if out_of_order {
        return Err(
            "serialized FMU state has its current time before its start time or past its stop time"
                .to_owned(),
        );
    }
    s.inputs
        .check_all()
        .map_err(|e| format!("serialized FMU state: {}", names::input_error(&e)))?;
    let stored = s.model_state.stored_energy_j;
    if !stored.is_finite() || stored < 0.0 {
        return Err(format!(
            "serialized FMU state has stored energy {stored} J; it must be finite and >= 0"
        ));
    }
    if s.model_state.gas_volume_m3 <= 0.0 {
        return Err(format!(
            "serialized FMU state has gas volume {} m3; it must be > 0",
            s.model_state.gas_volume_m3
        ));
    }
    // Before initialization the parameters may be mid-way through being set;
    // they are checked when initialization ends.
    if s.lifecycle.is_initialized() {
        s.params.validate().map_err(|e| {
            format!(
                "serialized FMU state has invalid parameters: {}",
                names::param_error(&e)
            )
        })?;
    }
    memory::validate(&s.model_state.control, &s.params)
}

#[cfg(test)]
mod tests;

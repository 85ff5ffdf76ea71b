//! The FMU state (`fmi2FMUstate`) as plain data, and its serialized form.
//!
//! A snapshot holds everything that makes one instance's simulation differ
//! from another's: parameters, inputs, the model state, the clock and the
//! lifecycle state. Never names, callbacks or pointers; the instance's
//! logger and identity stay with the instance it is restored into.
//!
//! # Serialized form (format version 1)
//!
//! All integers and reals little-endian; reals are IEEE 754 binary64.
//!
//! | bytes | field |
//! |---|---|
//! | 8 | magic `PHHSSTAT` |
//! | 2 | format version (u16) = 1 |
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
//! | 8 | checksum: the first 8 bytes of the SHA-256 of all bytes before it |
//!
//! The payload is 298 bytes with the table of this build. The variable table
//! fixes the layout of the three table sections, so a new variable needs no
//! change here: an Integer parameter would take 4 bytes like an
//! Enumeration, a String parameter a u32 length and its UTF-8 bytes (the
//! payload length states the total). State that is not an FMI variable, such
//! as the controller's memory, follows as sections of its own, each with a
//! new format version.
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

pub const MAGIC: &[u8; 8] = b"PHHSSTAT";
pub const FORMAT_VERSION: u16 = 1;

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
/// (The controller's memory is not among them.)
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
    let model_state = read_model_state(r)?;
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
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{ControlMode, Cycle};

    const GUID: &str = "{01234567-89ab-cdef-0123-456789abcdef}";

    fn sample() -> Snapshot {
        let params = Params {
            control_mode: ControlMode::External,
            control_cycle: Cycle::Jp1015,
            vehicle_mass_kg: 4000.5,
            initial_pressure_pa: 12.25e6,
            ..Params::default()
        };
        Snapshot {
            lifecycle: Lifecycle::StepComplete,
            clock: Clock {
                now_ticks: 12_345_678_901,
                start_ticks: -5,
                stop_ticks: Some(99_000_000_000),
            },
            params,
            inputs: Inputs {
                speed_mps: 10.5,
                torque_demand_nm: -2000.25,
                displacement_command_m3_per_rev: 3e-5,
                ratio_command: 5.0,
            },
            model_state: State {
                gas_volume_m3: 0.0187,
                stored_energy_j: 20e3,
                energy: Energies {
                    braking_j: 1.0,
                    recovered_j: 0.5,
                    reused_j: 0.25,
                    friction_j: 0.125,
                    traction_j: 2.0,
                    motor_j: 1.5,
                    losses_j: 0.0625,
                    discharged_j: 0.3,
                },
                control: ControlMemory::default(),
            },
        }
    }

    #[test]
    fn payload_length_matches_the_documented_table() {
        assert_eq!(payload_offset(GUID.len()), 8 + 2 + 2 + 38 + 4);
        assert_eq!(encode(&sample(), GUID).len(), 8 + 2 + 2 + 38 + 4 + 298 + 8);
    }

    #[test]
    fn round_trip() {
        let s = sample();
        let blob = encode(&s, GUID);
        assert_eq!(decode(&blob, GUID), Ok(s));
        let mut no_stop = s;
        no_stop.clock.stop_ticks = None;
        assert_eq!(decode(&encode(&no_stop, GUID), GUID), Ok(no_stop));
    }

    /// Every parameter, input and state output of the variable table
    /// travels in a blob: the layout is the table's.
    #[test]
    fn every_variable_of_the_table_round_trips() {
        let mut s = sample();
        // Parameters are checked only once initialization has ended.
        s.lifecycle = Lifecycle::Instantiated;
        for (vr, v) in VARIABLES.iter().enumerate() {
            let value = vr as f64 + 0.25;
            match v.access {
                Access::RealParameter(_, _, set) => set(&mut s.params, value),
                Access::RealInput(_, _, set) => set(&mut s.inputs, value),
                Access::StateOutput(_, set) => set(&mut s.model_state, value),
                Access::EnumParameter(_, t, _, set) => {
                    assert!(set(&mut s.params, t.items[t.items.len() - 1].1));
                }
                _ => {}
            }
        }
        assert_eq!(decode(&encode(&s, GUID), GUID), Ok(s));
    }

    #[test]
    fn every_truncation_is_rejected() {
        let blob = encode(&sample(), GUID);
        for len in 0..blob.len() {
            assert!(decode(&blob[..len], GUID).is_err(), "length {len}");
        }
        let mut longer = blob.clone();
        longer.push(0);
        assert!(decode(&longer, GUID).is_err());
    }

    #[test]
    fn corrupt_framing_is_rejected() {
        let blob = encode(&sample(), GUID);
        let mut magic = blob.clone();
        magic[0] ^= 0xff;
        assert!(decode(&magic, GUID).unwrap_err().contains("magic"));
        let mut version = blob.clone();
        version[8] = 2;
        assert!(decode(&version, GUID).unwrap_err().contains("version"));
        let mut guid = blob.clone();
        guid[13] ^= 0x01;
        assert!(decode(&guid, GUID).unwrap_err().contains("GUID"));
        let other = "{11111111-89ab-cdef-0123-456789abcdef}";
        assert!(decode(&blob, other).unwrap_err().contains("GUID"));
        let mut guid_len = blob.clone();
        guid_len[10] = 200;
        assert!(decode(&guid_len, GUID).is_err());
        let payload_len_at = 12 + GUID.len();
        let mut payload_len = blob.clone();
        payload_len[payload_len_at] ^= 0x01;
        assert!(decode(&payload_len, GUID).unwrap_err().contains("payload"));
    }

    #[test]
    fn the_most_negative_time_is_rejected() {
        let mut s = sample();
        s.clock.start_ticks = i64::MIN;
        let err = decode(&encode(&s, GUID), GUID).unwrap_err();
        assert!(err.contains("time beyond"), "{err}");
    }

    #[test]
    fn every_bit_flip_is_rejected() {
        let blob = encode(&sample(), GUID);
        for i in 0..blob.len() {
            for bit in 0..8 {
                let mut flipped = blob.clone();
                flipped[i] ^= 1 << bit;
                assert!(decode(&flipped, GUID).is_err(), "byte {i} bit {bit}");
            }
        }
    }

    #[test]
    fn invalid_values_are_rejected() {
        let blob = encode(&sample(), GUID);
        let p = payload_offset(GUID.len());
        let mut lifecycle = blob.clone();
        lifecycle[p] = 42;
        assert!(decode(&lifecycle, GUID).unwrap_err().contains("lifecycle"));
        let mut fatal = blob.clone();
        fatal[p] = Lifecycle::Fatal as u8;
        assert!(decode(&fatal, GUID).unwrap_err().contains("fatal"));
        let mut stop_flag = blob.clone();
        stop_flag[p + 17] = 7;
        assert!(decode(&stop_flag, GUID).unwrap_err().contains("stop"));
        let mut mode = blob.clone();
        mode[p + 26] = 9;
        assert!(decode(&mode, GUID).unwrap_err().contains("control.mode"));
        let mut cycle = blob.clone();
        cycle[p + 30] = 0;
        assert!(decode(&cycle, GUID).unwrap_err().contains("control.cycle"));
        let first_real = p + 34;
        let mut nan = blob.clone();
        nan[first_real..first_real + 8].copy_from_slice(&f64::NAN.to_le_bytes());
        assert!(decode(&nan, GUID).unwrap_err().contains("non-finite"));
    }

    #[test]
    fn inconsistent_parameters_are_rejected_after_initialization_only() {
        let mut s = sample();
        s.params.min_pressure_pa = 1e6;
        let err = decode(&encode(&s, GUID), GUID).unwrap_err();
        assert!(err.contains("accumulator.minPressure"), "{err}");
        s.lifecycle = Lifecycle::Instantiated;
        assert_eq!(decode(&encode(&s, GUID), GUID), Ok(s));
        // The error state after a refused initialization holds such
        // parameters too, and its saved state must read back.
        s.lifecycle = Lifecycle::Error;
        assert_eq!(decode(&encode(&s, GUID), GUID), Ok(s));
    }

    #[test]
    fn negative_speed_and_empty_gas_are_rejected() {
        let mut s = sample();
        s.inputs.speed_mps = -1.0;
        assert!(decode(&encode(&s, GUID), GUID)
            .unwrap_err()
            .contains("vehicle.speed"));
        let mut s = sample();
        s.model_state.gas_volume_m3 = 0.0;
        assert!(decode(&encode(&s, GUID), GUID)
            .unwrap_err()
            .contains("gas volume"));
    }
}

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
//! | 4 | payload length in bytes (u32) = 329 |
//! | 1 | lifecycle state (u8, [`Lifecycle`] index) |
//! | 8 | current time, ticks of 1 ns (i64) |
//! | 8 | start time, ticks (i64) |
//! | 1 | stop time defined (u8, 0 or 1) |
//! | 8 | stop time, ticks (i64; 0 when undefined) |
//! | 4 | `control.mode` (i32) |
//! | 4 | `control.cycle` (i32) |
//! | 19 x 8 | the Real parameters, in the order of [`Params`]' fields |
//! | 4 x 8 | the inputs, in the order of [`Inputs`]' fields |
//! | 8 | accumulator gas volume, m3 |
//! | 8 | energy stored in the accumulator, J |
//! | 8 x 8 | the cumulative energies, in the order of [`Energies`]' fields |
//! | 31 | the controller's memory, [`ControlMemory`] (below) |
//! | 8 | checksum: the first 8 bytes of the SHA-256 of all bytes before it |
//!
//! The controller's memory (new in version 2; version 1 ended the payload
//! with the energies):
//!
//! | bytes | field |
//! |---|---|
//! | 1 | a `dpSchedule` decision is latched (u8, 0 or 1) |
//! | 4 | the latched stage (u32; 0 when none) |
//! | 1 | the latched option (u8, index into the schedule's options; 0 when none) |
//! | 1 | the notices raised so far (u8, bits of [`Notices`]) |
//! | 8 | departure from the cycle: time since the start of the run, s (0 until departed) |
//! | 8 | departure: the vehicle speed, m/s (0 until departed) |
//! | 8 | departure: the cycle's speed, m/s (0 until departed) |
//!
//! A blob of another version is refused with the reason: a version-1 blob
//! lacks the controller's memory, and a `dpSchedule` run restored from it
//! would not continue as the saved one.
//!
//! The GUID ties a blob to the interface and tables it was written with: a
//! blob from another build is refused rather than misread. The checksum
//! catches what no range check can: a blob altered in storage or transit
//! whose altered values still look plausible.

use sha2::{Digest, Sha256};

use crate::model::{ControlMemory, ControlMode, Cycle, Energies, Inputs, Notices, Params, State};

use super::clock::{Clock, MAX_TIME_S, TICKS_PER_SECOND};
use super::lifecycle::{Function, Lifecycle};

pub const MAGIC: &[u8; 8] = b"PHHSSTAT";
pub const FORMAT_VERSION: u16 = 2;

const REAL_PARAMETER_COUNT: usize = 19;
const INPUT_COUNT: usize = 4;
const ENERGY_COUNT: usize = 8;

/// Size of the controller's memory in the payload.
pub const CONTROL_MEMORY_LEN: usize = 1 + 4 + 1 + 1 + 3 * 8;

/// Payload size in bytes (see the table in the module documentation).
pub const PAYLOAD_LEN: usize = 1
    + 8
    + 8
    + 1
    + 8
    + 4
    + 4
    + 8 * (REAL_PARAMETER_COUNT + INPUT_COUNT + 2 + ENERGY_COUNT)
    + CONTROL_MEMORY_LEN;

/// Size of the checksum that ends a serialized state.
pub const CHECKSUM_LEN: usize = 8;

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

/// The serialized size for a GUID of `guid_len` bytes.
pub fn serialized_len(guid_len: usize) -> usize {
    MAGIC.len() + 2 + 2 + guid_len + 4 + PAYLOAD_LEN + CHECKSUM_LEN
}

fn real_params(p: &Params) -> [f64; REAL_PARAMETER_COUNT] {
    // Destructured without `..` so that a new parameter cannot be left out.
    let Params {
        control_mode: _,
        control_cycle: _,
        fixed_displacement_m3_per_rev,
        fixed_ratio,
        ratio_low,
        ratio_high,
        min_speed_mps,
        vehicle_mass_kg,
        tire_radius_m,
        transmission_ratio,
        final_drive_ratio,
        max_displacement_m3_per_rev,
        rated_speed_rad_per_s,
        pump_efficiency,
        leakage_m3_per_s_per_pa,
        precharge_pressure_pa,
        precharge_volume_m3,
        min_pressure_pa,
        max_pressure_pa,
        polytropic_exponent,
        initial_pressure_pa,
    } = *p;
    [
        fixed_displacement_m3_per_rev,
        fixed_ratio,
        ratio_low,
        ratio_high,
        min_speed_mps,
        vehicle_mass_kg,
        tire_radius_m,
        transmission_ratio,
        final_drive_ratio,
        max_displacement_m3_per_rev,
        rated_speed_rad_per_s,
        pump_efficiency,
        leakage_m3_per_s_per_pa,
        precharge_pressure_pa,
        precharge_volume_m3,
        min_pressure_pa,
        max_pressure_pa,
        polytropic_exponent,
        initial_pressure_pa,
    ]
}

fn params_from(
    control_mode: ControlMode,
    control_cycle: Cycle,
    r: [f64; REAL_PARAMETER_COUNT],
) -> Params {
    Params {
        control_mode,
        control_cycle,
        fixed_displacement_m3_per_rev: r[0],
        fixed_ratio: r[1],
        ratio_low: r[2],
        ratio_high: r[3],
        min_speed_mps: r[4],
        vehicle_mass_kg: r[5],
        tire_radius_m: r[6],
        transmission_ratio: r[7],
        final_drive_ratio: r[8],
        max_displacement_m3_per_rev: r[9],
        rated_speed_rad_per_s: r[10],
        pump_efficiency: r[11],
        leakage_m3_per_s_per_pa: r[12],
        precharge_pressure_pa: r[13],
        precharge_volume_m3: r[14],
        min_pressure_pa: r[15],
        max_pressure_pa: r[16],
        polytropic_exponent: r[17],
        initial_pressure_pa: r[18],
    }
}

fn input_values(i: &Inputs) -> [f64; INPUT_COUNT] {
    let Inputs {
        speed_mps,
        torque_demand_nm,
        displacement_command_m3_per_rev,
        ratio_command,
    } = *i;
    [
        speed_mps,
        torque_demand_nm,
        displacement_command_m3_per_rev,
        ratio_command,
    ]
}

fn inputs_from(v: [f64; INPUT_COUNT]) -> Inputs {
    Inputs {
        speed_mps: v[0],
        torque_demand_nm: v[1],
        displacement_command_m3_per_rev: v[2],
        ratio_command: v[3],
    }
}

fn energy_values(e: &Energies) -> [f64; ENERGY_COUNT] {
    let Energies {
        braking_j,
        recovered_j,
        reused_j,
        friction_j,
        traction_j,
        motor_j,
        losses_j,
        discharged_j,
    } = *e;
    [
        braking_j,
        recovered_j,
        reused_j,
        friction_j,
        traction_j,
        motor_j,
        losses_j,
        discharged_j,
    ]
}

fn energies_from(v: [f64; ENERGY_COUNT]) -> Energies {
    Energies {
        braking_j: v[0],
        recovered_j: v[1],
        reused_j: v[2],
        friction_j: v[3],
        traction_j: v[4],
        motor_j: v[5],
        losses_j: v[6],
        discharged_j: v[7],
    }
}

/// Writes `snapshot` for an FMU with GUID `guid`.
pub fn encode(snapshot: &Snapshot, guid: &str) -> Vec<u8> {
    let mut out = Vec::with_capacity(serialized_len(guid.len()));
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    let guid_len = u16::try_from(guid.len()).expect("a GUID is far shorter than 64 KiB");
    out.extend_from_slice(&guid_len.to_le_bytes());
    out.extend_from_slice(guid.as_bytes());
    out.extend_from_slice(&(PAYLOAD_LEN as u32).to_le_bytes());
    let payload_start = out.len();
    let clock = &snapshot.clock;
    out.push(snapshot.lifecycle as u8);
    out.extend_from_slice(&clock.now_ticks.to_le_bytes());
    out.extend_from_slice(&clock.start_ticks.to_le_bytes());
    out.push(u8::from(clock.stop_ticks.is_some()));
    out.extend_from_slice(&clock.stop_ticks.unwrap_or(0).to_le_bytes());
    out.extend_from_slice(&(snapshot.params.control_mode as i32).to_le_bytes());
    out.extend_from_slice(&(snapshot.params.control_cycle as i32).to_le_bytes());
    let reals = real_params(&snapshot.params)
        .into_iter()
        .chain(input_values(&snapshot.inputs))
        .chain([
            snapshot.model_state.gas_volume_m3,
            snapshot.model_state.stored_energy_j,
        ])
        .chain(energy_values(&snapshot.model_state.energy));
    for value in reals {
        out.extend_from_slice(&value.to_le_bytes());
    }
    encode_control_memory(&mut out, &snapshot.model_state.control);
    debug_assert_eq!(out.len() - payload_start, PAYLOAD_LEN);
    let sum = checksum(&out);
    out.extend_from_slice(&sum);
    out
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

    fn reals<const N: usize>(&mut self, what: &str) -> Result<[f64; N], String> {
        let mut values = [0.0; N];
        for value in &mut values {
            *value = f64::from_le_bytes(self.array(what)?);
            if !value.is_finite() {
                return Err(format!("serialized FMU state has a non-finite {what}"));
            }
        }
        Ok(values)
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
    if payload_len != PAYLOAD_LEN {
        return Err(format!(
            "serialized FMU state declares a payload of {payload_len} bytes; format version {FORMAT_VERSION} has {PAYLOAD_LEN}"
        ));
    }
    let remaining = bytes.len() - r.offset;
    if remaining != PAYLOAD_LEN + CHECKSUM_LEN {
        return Err(format!(
            "serialized FMU state has {remaining} bytes of payload and checksum; {} expected",
            PAYLOAD_LEN + CHECKSUM_LEN
        ));
    }
    let snapshot = decode_payload(&mut r)?;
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
    let mode = r.i32("control.mode")?;
    let control_mode = ControlMode::from_index(mode).ok_or_else(|| {
        format!("serialized FMU state has control.mode = {mode}, not an item of ControlMode")
    })?;
    let cycle = r.i32("control.cycle")?;
    let control_cycle = Cycle::from_index(cycle).ok_or_else(|| {
        format!("serialized FMU state has control.cycle = {cycle}, not an item of DriveCycle")
    })?;
    let params = params_from(control_mode, control_cycle, r.reals("parameter")?);
    let inputs = inputs_from(r.reals("input")?);
    let [gas_volume_m3, stored_energy_j] = r.reals("accumulator state")?;
    let energy = energies_from(r.reals("energy")?);
    let control = decode_control_memory(r)?;
    Ok(Snapshot {
        lifecycle,
        clock: Clock {
            now_ticks,
            start_ticks,
            stop_ticks,
        },
        params,
        inputs,
        model_state: State {
            gas_volume_m3,
            stored_energy_j,
            energy,
            control,
        },
    })
}

/// Writes the controller's memory (see the table in the module documentation).
fn encode_control_memory(out: &mut Vec<u8>, memory: &ControlMemory) {
    out.push(u8::from(memory.latched_stage.is_some()));
    out.extend_from_slice(&memory.latched_stage.unwrap_or(0).to_le_bytes());
    out.push(memory.latched_option);
    out.push(memory.raised.bits());
    for value in [
        memory.departure_time_s,
        memory.departure_speed_mps,
        memory.departure_cycle_speed_mps,
    ] {
        out.extend_from_slice(&value.to_le_bytes());
    }
}

/// Reads what [`encode_control_memory`] writes; anything it never writes
/// (a flag other than 0 or 1, a stage or option without a latch, an
/// unknown notice) is refused, so an accepted blob encodes back to itself.
fn decode_control_memory(r: &mut Reader) -> Result<ControlMemory, String> {
    let latched = r.u8("latch flag")?;
    let stage = r.u32("latched stage")?;
    let latched_option = r.u8("latched option")?;
    let latched_stage = match latched {
        0 if stage == 0 && latched_option == 0 => None,
        0 => return Err(
            "serialized FMU state has a latched stage or option although no decision is latched"
                .to_owned(),
        ),
        1 => Some(stage),
        other => {
            return Err(format!(
                "serialized FMU state has latch flag {other}; 0 or 1 expected"
            ))
        }
    };
    let bits = r.u8("notices")?;
    let raised = Notices::from_bits(bits);
    if raised.bits() != bits {
        return Err(format!(
            "serialized FMU state has notice bits {bits:#04x}; only {:#04x} are defined",
            Notices::from_bits(u8::MAX).bits()
        ));
    }
    let [departure_time_s, departure_speed_mps, departure_cycle_speed_mps] =
        r.reals("departure")?;
    Ok(ControlMemory {
        latched_stage,
        latched_option,
        raised,
        departure_time_s,
        departure_speed_mps,
        departure_cycle_speed_mps,
    })
}

/// The controller's memory is one that a run in `params`' control mode can
/// have: a latched decision only in `dpSchedule`, on a stage of its cycle
/// and an option of its schedule; each notice only in a mode that raises
/// it; the departure only once it is noticed.
fn validate_control_memory(memory: &ControlMemory, params: &Params) -> Result<(), String> {
    let mode = params.control_mode;
    let schedule_only = [Notices::DEPARTED_FROM_CYCLE, Notices::PAST_END_OF_CYCLE];
    let dp_mode = matches!(mode, ControlMode::DpSchedule | ControlMode::DpPolicy);
    let raised_elsewhere = memory.raised.iter().find(|&notice| {
        let schedule_notice = schedule_only.contains(&notice);
        !dp_mode || (schedule_notice && mode != ControlMode::DpSchedule)
    });
    if let Some(notice) = raised_elsewhere {
        return Err(format!(
            "serialized FMU state has notice {:#04x} raised, which control.mode = {} never raises",
            notice.bits(),
            mode.name()
        ));
    }
    let departure = [
        memory.departure_time_s,
        memory.departure_speed_mps,
        memory.departure_cycle_speed_mps,
    ];
    let departed = memory.raised.contains(Notices::DEPARTED_FROM_CYCLE);
    if departure
        .iter()
        .any(|&v| v < 0.0 || (!departed && v != 0.0))
    {
        return Err(format!(
            "serialized FMU state has a departure from the cycle (t = {} s, {} m/s, cycle {} m/s) \
             that {}",
            departure[0],
            departure[1],
            departure[2],
            if departed {
                "is negative"
            } else {
                "was never noticed"
            }
        ));
    }
    let Some(stage) = memory.latched_stage else {
        return Ok(());
    };
    if mode != ControlMode::DpSchedule {
        return Err(format!(
            "serialized FMU state has a latched dpSchedule decision, but control.mode = {}",
            mode.name()
        ));
    }
    let cycle = params.control_cycle;
    let (stages, options) = crate::model::tables::baked_schedule_shape(cycle)
        .map_err(|e| format!("serialized FMU state: {e}"))?;
    if stage as usize >= stages || usize::from(memory.latched_option) >= options {
        return Err(format!(
            "serialized FMU state has option {} latched at stage {stage}; the {} schedule has {stages} stages of {options} options",
            memory.latched_option,
            cycle.name(),
        ));
    }
    Ok(())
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
    for (input, value) in [
        ("vehicle.speed", s.inputs.speed_mps),
        ("vehicle.torqueDemand", s.inputs.torque_demand_nm),
        (
            "control.displacementCommand",
            s.inputs.displacement_command_m3_per_rev,
        ),
        ("control.ratioCommand", s.inputs.ratio_command),
    ] {
        Inputs::check(input, value).map_err(|e| format!("serialized FMU state: {e}"))?;
    }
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
        s.params
            .validate()
            .map_err(|e| format!("serialized FMU state has invalid parameters: {e}"))?;
    }
    validate_control_memory(&s.model_state.control, &s.params)
}

#[cfg(test)]
mod tests {
    use super::*;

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

    /// A `dpSchedule` run mid-stage, having departed from its cycle.
    fn scheduled() -> Snapshot {
        let mut s = sample();
        s.params.control_mode = ControlMode::DpSchedule;
        s.model_state.control = ControlMemory {
            latched_stage: Some(200),
            latched_option: 17,
            raised: Notices::DEPARTED_FROM_CYCLE,
            departure_time_s: 150.25,
            departure_speed_mps: 10.5,
            departure_cycle_speed_mps: 9.75,
        };
        s
    }

    /// `blob` in the layout of format version 1: without the controller's
    /// memory, resealed.
    fn as_version_1(blob: &[u8]) -> Vec<u8> {
        let payload_start = payload_offset();
        let memory_start = payload_start + PAYLOAD_LEN - CONTROL_MEMORY_LEN;
        let mut old = blob[..memory_start].to_vec();
        old[8..10].copy_from_slice(&1u16.to_le_bytes());
        let old_len = (PAYLOAD_LEN - CONTROL_MEMORY_LEN) as u32;
        old[payload_start - 4..payload_start].copy_from_slice(&old_len.to_le_bytes());
        let sum = checksum(&old);
        old.extend_from_slice(&sum);
        old
    }

    #[test]
    fn payload_length_matches_the_documented_table() {
        assert_eq!(CONTROL_MEMORY_LEN, 31);
        assert_eq!(PAYLOAD_LEN, 298 + 31);
        assert_eq!(serialized_len(GUID.len()), 8 + 2 + 2 + 38 + 4 + 329 + 8);
    }

    #[test]
    fn the_controller_memory_round_trips() {
        let s = scheduled();
        let blob = encode(&s, GUID);
        assert_eq!(decode(&blob, GUID), Ok(s));
        let memory =
            &blob[payload_offset() + PAYLOAD_LEN - CONTROL_MEMORY_LEN..][..CONTROL_MEMORY_LEN];
        assert_eq!(memory[0], 1);
        assert_eq!(memory[1..5], 200u32.to_le_bytes());
        assert_eq!(memory[5], 17);
        assert_eq!(memory[6], Notices::DEPARTED_FROM_CYCLE.bits());
        assert_eq!(memory[7..15], 150.25f64.to_le_bytes());
        let mut policy = sample();
        policy.params.control_mode = ControlMode::DpPolicy;
        policy.model_state.control.raised = Notices::PARAMETERS_DIFFER;
        assert_eq!(decode(&encode(&policy, GUID), GUID), Ok(policy));
    }

    #[test]
    fn version_1_blobs_are_refused_with_the_reason() {
        for s in [sample(), scheduled()] {
            let old = as_version_1(&encode(&s, GUID));
            let err = decode(&old, GUID).unwrap_err();
            assert!(
                err.starts_with(
                    "serialized FMU state has format version 1, written by an earlier build"
                ) && err.contains("controller's memory")
                    && err.contains("reads version 2"),
                "{err}"
            );
        }
    }

    #[test]
    fn impossible_controller_memories_are_refused() {
        type Change = fn(&mut Snapshot);
        let cases: [(Change, &str); 9] = [
            (
                |s| s.model_state.control.latched_stage = Some(1_000_000),
                "stages",
            ),
            (|s| s.model_state.control.latched_option = 200, "options"),
            (
                |s| s.params.control_mode = ControlMode::Fixed,
                "never raises",
            ),
            (
                |s| {
                    s.params.control_mode = ControlMode::DpPolicy;
                    s.model_state.control.raised = Notices::NONE;
                    s.model_state.control.departure_time_s = 0.0;
                    s.model_state.control.departure_speed_mps = 0.0;
                    s.model_state.control.departure_cycle_speed_mps = 0.0;
                },
                "latched dpSchedule decision",
            ),
            (
                |s| s.model_state.control.raised = Notices::NONE,
                "never noticed",
            ),
            (
                |s| s.model_state.control.departure_speed_mps = -1.0,
                "negative",
            ),
            (
                |s| s.model_state.control.raised = Notices::PAST_END_OF_CYCLE,
                "never noticed",
            ),
            (
                |s| {
                    s.params.control_mode = ControlMode::DpPolicy;
                    s.model_state.control.latched_stage = None;
                    s.model_state.control.latched_option = 0;
                },
                "never raises",
            ),
            (
                |s| s.model_state.control.departure_time_s = f64::INFINITY,
                "non-finite departure",
            ),
        ];
        for (change, reason) in cases {
            let mut s = scheduled();
            change(&mut s);
            let err = decode(&encode(&s, GUID), GUID).unwrap_err();
            assert!(err.contains(reason), "{reason}: {err}");
        }
        // What the encoder never writes.
        let blob = encode(&scheduled(), GUID);
        let memory = payload_offset() + PAYLOAD_LEN - CONTROL_MEMORY_LEN;
        let reseal = |mut bytes: Vec<u8>| {
            let n = bytes.len() - CHECKSUM_LEN;
            let sum = checksum(&bytes[..n]);
            bytes[n..].copy_from_slice(&sum);
            bytes
        };
        let mut flag = blob.clone();
        flag[memory] = 2;
        assert!(decode(&reseal(flag), GUID)
            .unwrap_err()
            .contains("latch flag 2"));
        let mut unlatched = blob.clone();
        unlatched[memory] = 0;
        assert!(decode(&reseal(unlatched), GUID)
            .unwrap_err()
            .contains("no decision is latched"));
        let mut unknown = blob.clone();
        unknown[memory + 6] |= 0x80;
        assert!(decode(&reseal(unknown), GUID)
            .unwrap_err()
            .contains("notice bits 0x81"));
    }

    #[test]
    fn round_trip() {
        let s = sample();
        let blob = encode(&s, GUID);
        assert_eq!(blob.len(), serialized_len(GUID.len()));
        assert_eq!(decode(&blob, GUID), Ok(s));
        let mut no_stop = s;
        no_stop.clock.stop_ticks = None;
        assert_eq!(decode(&encode(&no_stop, GUID), GUID), Ok(no_stop));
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
        version[8] = 3;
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
    fn times_out_of_order_are_rejected() {
        for (now_ticks, start_ticks, stop_ticks) in [
            (-6, -5, None),
            (5, 0, Some(4)),
            (0, 5, Some(4)),
            (0, 0, Some(-1)),
        ] {
            let mut s = sample();
            s.clock = Clock {
                now_ticks,
                start_ticks,
                stop_ticks,
            };
            let err = decode(&encode(&s, GUID), GUID).unwrap_err();
            assert!(err.contains("before its start time"), "{err}");
        }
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

    fn payload_offset() -> usize {
        12 + GUID.len() + 4
    }

    #[test]
    fn invalid_values_are_rejected() {
        let blob = encode(&sample(), GUID);
        let p = payload_offset();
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

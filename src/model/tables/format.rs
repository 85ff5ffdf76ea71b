//! The binary format of the baked DP tables (`data/tables/*.dptab`).
//!
//! Little-endian throughout. A table starts with the magic `PHHSDPT\0`, a
//! format version and a kind, then a header with everything the table was
//! computed with (cycle, objective, stage length, grid, the FMU parameters it
//! depends on, the option set, the EV), then the body:
//!
//! * schedule: the cycle's speed at every stage boundary and the torque
//!   demand of every stage, then the cost-to-go at the start of every stage
//!   with a decision, quantised to 16 bits over its own range
//!   (`J = offset + scale * level`);
//! * policy: the upper edges of its vehicle-speed bins, then per bin a
//!   cost-to-go over the grid that does not depend on time.
//!
//! Strings are a `u32` length and UTF-8 bytes. Decoding checks every length.

use crate::model::drivetrain::Decision;
use crate::model::objective::{ElectricVehicle, Objective};

pub const MAGIC: &[u8; 8] = b"PHHSDPT\0";
pub const VERSION: u32 = 1;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TableKind {
    Schedule = 1,
    Policy = 2,
}

/// What a table was computed with.
#[derive(Clone, Debug, PartialEq)]
pub struct TableHeader {
    pub kind: TableKind,
    /// The cycle of a schedule; the training cycles of a policy, `+`-joined.
    pub cycle: String,
    pub objective: Objective,
    pub stage_s: f64,
    pub grid_points: u32,
    pub full_volume_m3: f64,
    pub empty_volume_m3: f64,
    /// FMU parameters the table depends on, by FMI name.
    pub parameters: Vec<(String, f64)>,
    /// Option 0 is the open clutch.
    pub options: Vec<Decision>,
    pub ev: ElectricVehicle,
}

/// The cost-to-go at the start of one stage, quantised.
#[derive(Clone, Debug, PartialEq)]
pub struct CostBlock {
    pub stage: u32,
    pub offset_j: f64,
    pub scale_j: f64,
    pub levels: Vec<u16>,
}

impl CostBlock {
    /// Quantises `values` to 16 bits over their range.
    pub fn quantise(stage: u32, values: &[f64]) -> CostBlock {
        let low = values.iter().copied().fold(f64::INFINITY, f64::min);
        let high = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let scale = if high > low {
            (high - low) / f64::from(u16::MAX)
        } else {
            0.0
        };
        let levels = values
            .iter()
            .map(|&v| {
                if scale > 0.0 {
                    ((v - low) / scale).round().clamp(0.0, f64::from(u16::MAX)) as u16
                } else {
                    0
                }
            })
            .collect();
        CostBlock {
            stage,
            offset_j: low,
            scale_j: scale,
            levels,
        }
    }

    /// The stored value at grid point `index`.
    pub fn value(&self, index: usize) -> f64 {
        self.offset_j + self.scale_j * f64::from(self.levels[index])
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct ScheduleTable {
    pub header: TableHeader,
    /// The cycle's speed at the start of every stage and at its end.
    pub boundary_speed_mps: Vec<f32>,
    pub stage_torque_nm: Vec<f32>,
    /// In stage order.
    pub blocks: Vec<CostBlock>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct PolicyTable {
    pub header: TableHeader,
    /// Upper edges of the speed bins, ascending; the last bin is open above.
    pub speed_edges_mps: Vec<f64>,
    /// Per speed bin (`speed_edges_mps.len() + 1` of them), the cost-to-go
    /// per grid point.
    pub value_j: Vec<Vec<f64>>,
}

struct Writer(Vec<u8>);

impl Writer {
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn u16(&mut self, v: u16) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f32(&mut self, v: f32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn len(&mut self, n: usize) {
        self.u32(u32::try_from(n).expect("table section fits in u32"));
    }
    fn str(&mut self, s: &str) {
        self.len(s.len());
        self.0.extend_from_slice(s.as_bytes());
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&e| e <= self.bytes.len())
            .ok_or_else(|| format!("table truncated at byte {}", self.at))?;
        let slice = &self.bytes[self.at..end];
        self.at = end;
        Ok(slice)
    }
    fn array<const N: usize>(&mut self) -> Result<[u8; N], String> {
        let mut out = [0u8; N];
        out.copy_from_slice(self.take(N)?);
        Ok(out)
    }
    fn u8(&mut self) -> Result<u8, String> {
        Ok(self.array::<1>()?[0])
    }
    fn u16(&mut self) -> Result<u16, String> {
        Ok(u16::from_le_bytes(self.array()?))
    }
    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.array()?))
    }
    fn f32(&mut self) -> Result<f32, String> {
        Ok(f32::from_le_bytes(self.array()?))
    }
    fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_le_bytes(self.array()?))
    }
    /// A count of items of at least `item_bytes` each, checked against what is left.
    fn count(&mut self, item_bytes: usize) -> Result<usize, String> {
        let n = self.u32()? as usize;
        if n.saturating_mul(item_bytes) > self.bytes.len() - self.at {
            return Err(format!("table count {n} exceeds its data"));
        }
        Ok(n)
    }
    fn str(&mut self) -> Result<String, String> {
        let n = self.count(1)?;
        String::from_utf8(self.take(n)?.to_vec()).map_err(|e| format!("table string: {e}"))
    }
    fn finish(&self) -> Result<(), String> {
        if self.at == self.bytes.len() {
            Ok(())
        } else {
            Err(format!(
                "{} bytes left after the table",
                self.bytes.len() - self.at
            ))
        }
    }
}

fn write_header(w: &mut Writer, h: &TableHeader) {
    w.0.extend_from_slice(MAGIC);
    w.u32(VERSION);
    w.u32(h.kind as u32);
    w.str(&h.cycle);
    w.u32(h.objective as u32);
    w.f64(h.stage_s);
    w.u32(h.grid_points);
    w.f64(h.full_volume_m3);
    w.f64(h.empty_volume_m3);
    w.len(h.parameters.len());
    for (name, value) in &h.parameters {
        w.str(name);
        w.f64(*value);
    }
    w.len(h.options.len());
    for d in &h.options {
        w.u8(u8::from(d.engage));
        w.f64(d.displacement_m3_per_rev);
        w.f64(d.ratio);
    }
    w.f64(h.ev.motor_efficiency);
    w.f64(h.ev.regen_torque_limit_nm);
}

fn read_header(r: &mut Reader, kind: TableKind) -> Result<TableHeader, String> {
    if r.take(MAGIC.len())? != MAGIC {
        return Err("not a PHHS DP table (bad magic)".to_string());
    }
    let version = r.u32()?;
    if version != VERSION {
        return Err(format!(
            "table format version {version}, expected {VERSION}"
        ));
    }
    let found = r.u32()?;
    if found != kind as u32 {
        return Err(format!("table kind {found}, expected {}", kind as u32));
    }
    let cycle = r.str()?;
    let objective_index = r.u32()?;
    let objective = Objective::from_index(objective_index)
        .ok_or_else(|| format!("unknown objective {objective_index}"))?;
    let stage_s = r.f64()?;
    let grid_points = r.u32()?;
    let full_volume_m3 = r.f64()?;
    let empty_volume_m3 = r.f64()?;
    let mut parameters = Vec::new();
    for _ in 0..r.count(12)? {
        parameters.push((r.str()?, r.f64()?));
    }
    let mut options = Vec::new();
    for _ in 0..r.count(17)? {
        options.push(Decision {
            engage: r.u8()? != 0,
            displacement_m3_per_rev: r.f64()?,
            ratio: r.f64()?,
        });
    }
    let ev = ElectricVehicle {
        motor_efficiency: r.f64()?,
        regen_torque_limit_nm: r.f64()?,
    };
    let sane = stage_s.is_finite()
        && stage_s > 0.0
        && grid_points >= 2
        && full_volume_m3 > 0.0
        && empty_volume_m3 > full_volume_m3
        && !options.is_empty()
        && options.len() <= usize::from(u8::MAX) + 1;
    if !sane {
        return Err("table header out of range".to_string());
    }
    Ok(TableHeader {
        kind,
        cycle,
        objective,
        stage_s,
        grid_points,
        full_volume_m3,
        empty_volume_m3,
        parameters,
        options,
        ev,
    })
}

impl ScheduleTable {
    pub fn encode(&self) -> Vec<u8> {
        let mut w = Writer(Vec::new());
        write_header(&mut w, &self.header);
        w.len(self.stage_torque_nm.len());
        for &torque in &self.stage_torque_nm {
            w.f32(torque);
        }
        for &speed in &self.boundary_speed_mps {
            w.f32(speed);
        }
        w.len(self.blocks.len());
        for b in &self.blocks {
            w.u32(b.stage);
            w.f64(b.offset_j);
            w.f64(b.scale_j);
            for &level in &b.levels {
                w.u16(level);
            }
        }
        w.0
    }

    /// The header and the number of stages of an encoded schedule, read
    /// without decoding the rest: enough to check a decision saved against
    /// it, at a fraction of the cost of [`ScheduleTable::decode`].
    pub fn decode_outline(bytes: &[u8]) -> Result<(TableHeader, usize), String> {
        let mut r = Reader { bytes, at: 0 };
        let header = read_header(&mut r, TableKind::Schedule)?;
        Ok((header, r.count(8)?))
    }

    pub fn decode(bytes: &[u8]) -> Result<ScheduleTable, String> {
        let mut r = Reader { bytes, at: 0 };
        let header = read_header(&mut r, TableKind::Schedule)?;
        let stages = r.count(8)?;
        let stage_torque_nm = (0..stages).map(|_| r.f32()).collect::<Result<_, _>>()?;
        let boundary_speed_mps = (0..=stages).map(|_| r.f32()).collect::<Result<_, _>>()?;
        let points = header.grid_points as usize;
        let block_bytes = 20 + 2 * points;
        let mut blocks: Vec<CostBlock> = Vec::new();
        for _ in 0..r.count(block_bytes)? {
            let stage = r.u32()?;
            let in_order = blocks.last().is_none_or(|b| b.stage < stage);
            if stage as usize >= stages || !in_order {
                return Err(format!("cost-to-go block for stage {stage} out of order"));
            }
            let offset_j = r.f64()?;
            let scale_j = r.f64()?;
            let levels = (0..points).map(|_| r.u16()).collect::<Result<_, _>>()?;
            blocks.push(CostBlock {
                stage,
                offset_j,
                scale_j,
                levels,
            });
        }
        r.finish()?;
        Ok(ScheduleTable {
            header,
            boundary_speed_mps,
            stage_torque_nm,
            blocks,
        })
    }
}

impl PolicyTable {
    pub fn encode(&self) -> Vec<u8> {
        let mut w = Writer(Vec::new());
        write_header(&mut w, &self.header);
        w.len(self.speed_edges_mps.len());
        for &edge in &self.speed_edges_mps {
            w.f64(edge);
        }
        for bin in &self.value_j {
            for &v in bin {
                w.f64(v);
            }
        }
        w.0
    }

    pub fn decode(bytes: &[u8]) -> Result<PolicyTable, String> {
        let mut r = Reader { bytes, at: 0 };
        let header = read_header(&mut r, TableKind::Policy)?;
        let edges = r.count(8)?;
        let speed_edges_mps: Vec<f64> = (0..edges).map(|_| r.f64()).collect::<Result<_, _>>()?;
        let ascending = |w: &[f64]| w[0].partial_cmp(&w[1]) == Some(std::cmp::Ordering::Less);
        if !speed_edges_mps.windows(2).all(ascending) {
            return Err("policy speed bins out of order".to_string());
        }
        let points = header.grid_points as usize;
        let mut value_j = Vec::with_capacity(edges + 1);
        for _ in 0..=edges {
            value_j.push((0..points).map(|_| r.f64()).collect::<Result<_, _>>()?);
        }
        r.finish()?;
        Ok(PolicyTable {
            header,
            speed_edges_mps,
            value_j,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(kind: TableKind) -> TableHeader {
        TableHeader {
            kind,
            cycle: "udds".to_string(),
            objective: Objective::Reused,
            stage_s: 1.0,
            grid_points: 3,
            full_volume_m3: 0.007,
            empty_volume_m3: 0.023,
            parameters: vec![("pump.efficiency".to_string(), 0.95)],
            options: vec![Decision::CLUTCH_OPEN],
            ev: ElectricVehicle {
                motor_efficiency: 0.92,
                regen_torque_limit_nm: 1271.0,
            },
        }
    }

    #[test]
    fn schedule_round_trips_and_rejects_damage() {
        let table = ScheduleTable {
            header: header(TableKind::Schedule),
            boundary_speed_mps: vec![0.0, 3.5, 3.0],
            stage_torque_nm: vec![0.0, -200.0],
            blocks: vec![CostBlock::quantise(1, &[5.0, 1.0, 3.0])],
        };
        let bytes = table.encode();
        assert_eq!(ScheduleTable::decode(&bytes).unwrap(), table);
        assert!(ScheduleTable::decode(&bytes[..bytes.len() - 1]).is_err());
        let mut extra = bytes.clone();
        extra.push(0);
        assert!(ScheduleTable::decode(&extra).is_err());
        let mut bad = bytes.clone();
        bad[0] = b'X';
        assert!(ScheduleTable::decode(&bad).is_err());
        assert!(PolicyTable::decode(&bytes).is_err(), "kind is checked");
    }

    #[test]
    fn quantisation_keeps_the_range() {
        let b = CostBlock::quantise(0, &[10.0, 20.0, 15.0]);
        assert_eq!(b.value(0), 10.0);
        assert!((b.value(1) - 20.0).abs() < 1e-9);
        assert!((b.value(2) - 15.0).abs() <= b.scale_j);
        let flat = CostBlock::quantise(0, &[4.0, 4.0]);
        assert_eq!(flat.value(1), 4.0);
    }

    #[test]
    fn policy_round_trips() {
        let table = PolicyTable {
            header: header(TableKind::Policy),
            speed_edges_mps: vec![5.0],
            value_j: vec![vec![3.0, 2.0, 0.0], vec![4.0, 2.5, 0.0]],
        };
        assert_eq!(PolicyTable::decode(&table.encode()).unwrap(), table);
    }
}

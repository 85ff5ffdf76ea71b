//! `modelDescription.xml`, generated from the variable table, and the GUID.
//!
//! The GUID is a SHA-256 hash of the interface (the XML with the GUID left
//! out) and of the baked DP tables, so an FMU whose variables or tables change
//! no longer matches an old description.

use std::fmt::Write;
use std::sync::OnceLock;

use sha2::{Digest, Sha256};

use crate::model::tables;
use crate::model::Inputs;
use crate::model::Params;
use crate::variables::{Access, BaseType, Causality, EnumType, VARIABLES};

pub const MODEL_IDENTIFIER: &str = "phhs";
pub const MODEL_NAME: &str = "PHHS";
pub const FMI_VERSION: &str = "2.0";

/// The log categories the FMU declares; `fmi2SetDebugLogging` selects among them.
pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    ("logEvents", "Mode changes and located events inside a step"),
    (
        "logWarning",
        "Warnings: departures from the baked cycle or its parameters, saturated commands",
    ),
    (
        "logError",
        "Errors: bad arguments, illegal call sequences, invalid parameters",
    ),
    ("logStatusFatal", "Fatal errors, such as a caught panic"),
    ("logCalls", "Every FMI function call"),
];

/// Units: `(name, base-unit exponents and factor, display units (name, factor))`.
struct UnitDef {
    name: &'static str,
    base: &'static str,
    display: &'static [(&'static str, f64)],
}

const UNITS: &[UnitDef] = &[
    UnitDef {
        name: "1",
        base: "",
        display: &[],
    },
    UnitDef {
        name: "Pa",
        base: r#"kg="1" m="-1" s="-2""#,
        display: &[("MPa", 1e-6), ("bar", 1e-5)],
    },
    UnitDef {
        name: "m3",
        base: r#"m="3""#,
        display: &[("L", 1e3)],
    },
    UnitDef {
        name: "m3/rev",
        base: r#"m="3" rad="-1" factor="0.15915494309189535""#,
        display: &[("L/rev", 1e3)],
    },
    UnitDef {
        name: "m3/s",
        base: r#"m="3" s="-1""#,
        display: &[("L/min", 6e4)],
    },
    UnitDef {
        name: "m3/(s.Pa)",
        base: r#"kg="-1" m="4" s="1""#,
        display: &[("L/(min.MPa)", 6e10)],
    },
    UnitDef {
        name: "rad/s",
        base: r#"s="-1" rad="1""#,
        display: &[("rpm", 9.549296585513721)],
    },
    UnitDef {
        name: "m/s",
        base: r#"m="1" s="-1""#,
        display: &[("km/h", 3.6)],
    },
    UnitDef {
        name: "N.m",
        base: r#"kg="1" m="2" s="-2""#,
        display: &[],
    },
    UnitDef {
        name: "J",
        base: r#"kg="1" m="2" s="-2""#,
        display: &[("kJ", 1e-3)],
    },
    UnitDef {
        name: "kg",
        base: r#"kg="1""#,
        display: &[],
    },
    UnitDef {
        name: "m",
        base: r#"m="1""#,
        display: &[],
    },
];

/// The factor from `unit` to its display unit `display_unit`, as declared in
/// `<UnitDefinitions>` (display value = factor * value).
pub fn display_unit_factor(unit: &str, display_unit: &str) -> Option<f64> {
    UNITS
        .iter()
        .find(|u| u.name == unit)?
        .display
        .iter()
        .find(|(name, _)| *name == display_unit)
        .map(|(_, factor)| *factor)
}

const GUID_PLACEHOLDER: &str = "@GUID@";

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Shortest text that parses back to the same `f64`.
fn real(value: f64) -> String {
    format!("{value:?}")
}

fn write_units(xml: &mut String) {
    xml.push_str("  <UnitDefinitions>\n");
    for unit in UNITS {
        let _ = write!(xml, "    <Unit name=\"{}\">", escape(unit.name));
        let _ = write!(xml, "<BaseUnit {}/>", unit.base);
        for (name, factor) in unit.display {
            let _ = write!(
                xml,
                "<DisplayUnit name=\"{}\" factor=\"{}\"/>",
                escape(name),
                real(*factor)
            );
        }
        xml.push_str("</Unit>\n");
    }
    xml.push_str("  </UnitDefinitions>\n");
}

fn write_enum_type(xml: &mut String, t: &EnumType) {
    let _ = writeln!(xml, "    <SimpleType name=\"{}\">", t.name);
    xml.push_str("      <Enumeration>\n");
    for (name, value, description) in t.items {
        let _ = writeln!(
            xml,
            "        <Item name=\"{name}\" value=\"{value}\" description=\"{}\"/>",
            escape(description)
        );
    }
    xml.push_str("      </Enumeration>\n    </SimpleType>\n");
}

fn write_variable(xml: &mut String, vr: usize, params: &Params, inputs: &Inputs) {
    let v = &VARIABLES[vr];
    let (causality, variability, initial) = match (v.causality(), v.base_type()) {
        (Causality::Parameter, _) => ("parameter", "fixed", None),
        (Causality::Input, _) => ("input", "continuous", None),
        (Causality::Output, BaseType::Real) => ("output", "continuous", Some("calculated")),
        (Causality::Output, _) => ("output", "discrete", Some("calculated")),
    };
    let _ = write!(
        xml,
        "    <!-- {} --><ScalarVariable name=\"{}\" valueReference=\"{vr}\" description=\"{}\" causality=\"{causality}\" variability=\"{variability}\"",
        vr + 1,
        v.name,
        escape(v.description)
    );
    if let Some(initial) = initial {
        let _ = write!(xml, " initial=\"{initial}\"");
    }
    xml.push_str(">\n      ");
    let mut attrs = String::new();
    if let Some(unit) = v.unit {
        let _ = write!(attrs, " unit=\"{}\"", escape(unit));
    }
    if let Some(display) = v.display_unit {
        let _ = write!(attrs, " displayUnit=\"{}\"", escape(display));
    }
    if let Some(min) = v.min {
        match v.base_type() {
            BaseType::Real => {
                let _ = write!(attrs, " min=\"{}\"", real(min));
            }
            _ => {
                let _ = write!(attrs, " min=\"{}\"", min as i64);
            }
        }
    }
    if let Some(max) = v.max {
        match v.base_type() {
            BaseType::Real => {
                let _ = write!(attrs, " max=\"{}\"", real(max));
            }
            _ => {
                let _ = write!(attrs, " max=\"{}\"", max as i64);
            }
        }
    }
    match v.access {
        Access::RealParameter(_, get, _) => {
            let _ = write!(xml, "<Real{attrs} start=\"{}\"/>", real(get(params)));
        }
        Access::RealInput(_, get, _) => {
            let _ = write!(xml, "<Real{attrs} start=\"{}\"/>", real(get(inputs)));
        }
        Access::RealOutput(_) | Access::StateOutput(..) => {
            let _ = write!(xml, "<Real{attrs}/>");
        }
        Access::EnumParameter(_, t, get, _) => {
            let _ = write!(
                xml,
                "<Enumeration declaredType=\"{}\"{attrs} start=\"{}\"/>",
                t.name,
                get(params)
            );
        }
        Access::IntegerOutput(_) => {
            let _ = write!(xml, "<Integer{attrs}/>");
        }
        Access::BooleanOutput(_) => xml.push_str("<Boolean/>"),
    }
    xml.push_str("\n    </ScalarVariable>\n");
}

fn write_model_structure(xml: &mut String) {
    let index = |name: &str| VARIABLES.iter().position(|v| v.name == name).unwrap() + 1;
    let inputs: Vec<String> = VARIABLES
        .iter()
        .filter(|v| v.causality() == Causality::Input)
        .map(|v| index(v.name).to_string())
        .collect();
    let feedthrough = inputs.join(" ");
    let kinds = vec!["dependent"; inputs.len()].join(" ");
    xml.push_str("  <ModelStructure>\n    <Outputs>\n");
    for (i, v) in VARIABLES.iter().enumerate() {
        if v.causality() != Causality::Output {
            continue;
        }
        if v.feedthrough {
            let _ = writeln!(
                xml,
                "      <Unknown index=\"{}\" dependencies=\"{feedthrough}\" dependenciesKind=\"{kinds}\"/>",
                i + 1
            );
        } else {
            let _ = writeln!(
                xml,
                "      <Unknown index=\"{}\" dependencies=\"\"/>",
                i + 1
            );
        }
    }
    xml.push_str("    </Outputs>\n    <InitialUnknowns>\n");
    for (i, v) in VARIABLES.iter().enumerate() {
        if v.causality() == Causality::Output {
            let _ = writeln!(xml, "      <Unknown index=\"{}\"/>", i + 1);
        }
    }
    xml.push_str("    </InitialUnknowns>\n  </ModelStructure>\n");
}

/// The description with `guid` in place of the GUID.
fn render(guid: &str) -> String {
    let params = Params::default();
    let inputs = Inputs::default();
    let mut xml = String::new();
    xml.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    xml.push_str("<!-- Generated from the variable table in src/variables.rs by `cargo xtask fmu`; do not edit. -->\n");
    let _ = writeln!(
        xml,
        "<fmiModelDescription fmiVersion=\"{FMI_VERSION}\" modelName=\"{MODEL_NAME}\" guid=\"{guid}\" \
description=\"Parallel hydraulic hybrid system: pump/motor, gas accumulator, two-ratio torque coupler and clutch, with DP-optimal control tables\" \
author=\"phhs-fmu\" version=\"{}\" generationTool=\"phhs fmu-build\" variableNamingConvention=\"structured\" numberOfEventIndicators=\"0\">",
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(
        xml,
        "  <CoSimulation modelIdentifier=\"{MODEL_IDENTIFIER}\" needsExecutionTool=\"false\" canHandleVariableCommunicationStepSize=\"true\" \
canInterpolateInputs=\"false\" maxOutputDerivativeOrder=\"0\" canRunAsynchronuously=\"false\" canBeInstantiatedOnlyOncePerProcess=\"false\" \
canNotUseMemoryManagementFunctions=\"true\" canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"true\" providesDirectionalDerivative=\"false\"/>"
    );
    write_units(&mut xml);
    xml.push_str("  <TypeDefinitions>\n");
    write_enum_type(&mut xml, &crate::variables::CONTROL_MODE_TYPE);
    write_enum_type(&mut xml, &crate::variables::CYCLE_TYPE);
    xml.push_str("  </TypeDefinitions>\n  <LogCategories>\n");
    for (name, description) in LOG_CATEGORIES {
        let _ = writeln!(
            xml,
            "    <Category name=\"{name}\" description=\"{}\"/>",
            escape(description)
        );
    }
    xml.push_str("  </LogCategories>\n");
    xml.push_str(
        "  <DefaultExperiment startTime=\"0.0\" stopTime=\"1369.0\" stepSize=\"0.01\"/>\n",
    );
    xml.push_str("  <ModelVariables>\n");
    for vr in 0..VARIABLES.len() {
        write_variable(&mut xml, vr, &params, &inputs);
    }
    xml.push_str("  </ModelVariables>\n");
    write_model_structure(&mut xml);
    xml.push_str("</fmiModelDescription>\n");
    xml
}

/// The GUID: a hash of the interface and of the baked tables, as `{8-4-4-4-12}`.
pub fn guid() -> &'static str {
    // Held inline, not on the heap: an importer that loads and unloads the
    // library repeatedly must not lose a block each time.
    static GUID: OnceLock<[u8; GUID_LEN]> = OnceLock::new();
    let bytes = GUID.get_or_init(|| {
        let mut hasher = Sha256::new();
        hasher.update(render(GUID_PLACEHOLDER).as_bytes());
        for table in tables::baked_tables() {
            hasher.update(table);
        }
        format_guid(&hasher.finalize()[..16])
    });
    std::str::from_utf8(bytes).expect("a GUID is ASCII")
}

/// Length of `{8-4-4-4-12}`.
const GUID_LEN: usize = 38;

/// `{8-4-4-4-12}` lowercase hex of 16 bytes, without allocating.
fn format_guid(hash: &[u8]) -> [u8; GUID_LEN] {
    const HEX: &[u8; 16] = b"0123456789abcdef";
    let mut out = [b'-'; GUID_LEN];
    out[0] = b'{';
    out[GUID_LEN - 1] = b'}';
    let mut pos = 1;
    for (i, byte) in hash.iter().enumerate() {
        if matches!(i, 4 | 6 | 8 | 10) {
            pos += 1; // leave the dash
        }
        out[pos] = HEX[usize::from(byte >> 4)];
        out[pos + 1] = HEX[usize::from(byte & 0x0f)];
        pos += 2;
    }
    out
}

/// The complete `modelDescription.xml`.
pub fn model_description_xml() -> String {
    render(guid())
}

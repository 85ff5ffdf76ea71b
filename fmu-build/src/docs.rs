//! `documentation/index.html` of the FMU, and the Markdown variable table of
//! the README, generated from the variable table so they cannot drift.
//!
//! The prose lives in `templates/index.html`; the tables and figures that
//! come from the code are filled into its `{{placeholders}}`.

use std::fmt::Write;

use phhs::description::{self, LOG_CATEGORIES};
use phhs::model::control;
use phhs::model::{ControlMode, Drivetrain, Inputs, Mode, Params};
use phhs::variables::{names, Access, BaseType, Causality, EnumType, Variable, VARIABLES};

const TEMPLATE: &str = include_str!("../templates/index.html");
pub const FMPY_EXAMPLE: &str = include_str!("../templates/fmpy_example.py");

/// What each `phhs.mode` value means.
const MODES: [(Mode, &str, &str); 6] = [
    (
        Mode::Idle,
        "idle",
        "clutch open: no torque demand, at or below control.minSpeed, or the controller keeps it open",
    ),
    (Mode::Regenerating, "regenerating", "pumping: braking the vehicle and charging the accumulator"),
    (Mode::Motoring, "motoring", "driving the vehicle from the accumulator"),
    (Mode::Full, "full", "braking demanded but the accumulator is at accumulator.maxPressure: clutch open"),
    (
        Mode::Depleted,
        "depleted",
        "traction demanded but the accumulator is at accumulator.minPressure: clutch open",
    ),
    (
        Mode::OverSpeed,
        "over-speed",
        "the pump would turn faster than pump.ratedSpeed at this speed and ratio: clutch open",
    ),
];

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A number for people: up to six decimals, trailing zeros dropped.
fn readable(value: f64) -> String {
    if value == 0.0 {
        return "0".into();
    }
    let text = if value.abs() >= 1e-3 {
        format!("{value:.6}")
    } else {
        format!("{value:e}")
    };
    if text.contains('.') && !text.contains('e') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

fn causality_name(v: &Variable) -> &'static str {
    match v.causality() {
        Causality::Parameter => "parameter",
        Causality::Input => "input",
        Causality::Output => "output",
    }
}

fn variability_name(v: &Variable) -> &'static str {
    match (v.causality(), v.base_type()) {
        (Causality::Parameter, _) => "fixed",
        (Causality::Input, _) | (Causality::Output, BaseType::Real) => "continuous",
        (Causality::Output, _) => "discrete",
    }
}

fn type_name(v: &Variable) -> String {
    match v.enum_type() {
        Some(t) => format!("Enumeration ({})", t.name),
        None => v.base_type().name().to_string(),
    }
}

fn unit_text(v: &Variable) -> String {
    match (v.unit, v.display_unit) {
        (Some(unit), Some(display)) => format!("{unit} [{display}]"),
        (Some(unit), None) => unit.to_string(),
        _ => String::new(),
    }
}

/// A Real value in its unit, with the display-unit value when there is one.
fn quantity(v: &Variable, value: f64) -> String {
    let mut text = format!("{value:?}");
    if let Some(unit) = v.unit.filter(|u| *u != "1") {
        let _ = write!(text, " {unit}");
    }
    if let (Some(unit), Some(display)) = (v.unit, v.display_unit) {
        if let Some(factor) = description::display_unit_factor(unit, display) {
            let _ = write!(text, " ({} {display})", readable(value * factor));
        }
    }
    text
}

fn enum_item_name(t: &EnumType, value: i32) -> String {
    t.items
        .iter()
        .find(|(_, v, _)| *v == value)
        .map(|(name, v, _)| format!("{name} ({v})"))
        .unwrap_or_else(|| value.to_string())
}

/// The start value of a variable; `None` for calculated outputs.
fn start_text(v: &Variable) -> Option<String> {
    let params = Params::default();
    let inputs = Inputs::default();
    match v.access {
        Access::RealParameter(_, get, _) => Some(quantity(v, get(&params))),
        Access::RealInput(_, get, _) => Some(quantity(v, get(&inputs))),
        Access::EnumParameter(_, t, get, _) => Some(enum_item_name(t, get(&params))),
        Access::RealOutput(_)
        | Access::StateOutput(..)
        | Access::IntegerOutput(_)
        | Access::BooleanOutput(_) => None,
    }
}

fn range_text(v: &Variable) -> String {
    let bound = |b: f64| match v.base_type() {
        BaseType::Real => format!("{b:?}"),
        _ => format!("{}", b as i64),
    };
    match (v.min, v.max) {
        (Some(min), Some(max)) => format!("{} .. {}", bound(min), bound(max)),
        (Some(min), None) => format!(">= {}", bound(min)),
        (None, Some(max)) => format!("<= {}", bound(max)),
        (None, None) => String::new(),
    }
}

const GROUPS: [(Causality, &str); 3] = [
    (Causality::Input, "Inputs"),
    (Causality::Output, "Outputs"),
    (Causality::Parameter, "Parameters"),
];

fn variable_table_html() -> String {
    let mut html = String::from(
        "<table>\n<tr><th>name</th><th>vr</th><th>causality / variability</th><th>type</th>\
         <th>unit [display]</th><th>start</th><th>range</th><th>meaning</th></tr>\n",
    );
    for (causality, title) in GROUPS {
        let _ = writeln!(
            html,
            "<tr class=\"group\"><th colspan=\"8\">{title}</th></tr>"
        );
        for (vr, v) in VARIABLES.iter().enumerate() {
            if v.causality() != causality {
                continue;
            }
            let _ = writeln!(
                html,
                "<tr><td><code>{}</code></td><td class=\"num\">{vr}</td><td>{} / {}</td><td>{}</td>\
                 <td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                escape(v.name),
                causality_name(v),
                variability_name(v),
                escape(&type_name(v)),
                escape(&unit_text(v)),
                escape(&start_text(v).unwrap_or_else(|| "calculated".into())),
                escape(&range_text(v)),
                escape(v.description)
            );
        }
    }
    html.push_str("</table>\n");
    html
}

fn enum_type_html(t: &EnumType, used_by: &str) -> String {
    let mut html = format!(
        "<h3><code>{}</code> (type of <code>{used_by}</code>)</h3>\n<table>\n\
         <tr><th>item</th><th>value</th><th>meaning</th></tr>\n",
        t.name
    );
    for (name, value, meaning) in t.items {
        let _ = writeln!(
            html,
            "<tr><td><code>{name}</code></td><td class=\"num\">{value}</td><td>{}</td></tr>",
            escape(meaning)
        );
    }
    html.push_str("</table>\n");
    html
}

fn enumerations_html() -> String {
    let mut html = String::new();
    for v in VARIABLES {
        if let Some(t) = v.enum_type() {
            html.push_str(&enum_type_html(t, v.name));
        }
    }
    html.push_str(
        "<h3><code>phhs.mode</code> (Integer output)</h3>\n<table>\n\
         <tr><th>value</th><th>mode</th><th>meaning</th></tr>\n",
    );
    for (mode, name, meaning) in MODES {
        let _ = writeln!(
            html,
            "<tr><td class=\"num\">{}</td><td>{name}</td><td>{}</td></tr>",
            mode as i32,
            escape(meaning)
        );
    }
    html.push_str("</table>\n<p><code>clutch.engaged</code> is true exactly in the modes regenerating and motoring.</p>\n");
    html
}

/// Figures that follow from the default parameters.
fn derived_figures_html() -> String {
    let params = Params::default();
    let acc = Drivetrain::new(&params).accumulator;
    let litre = |v: f64| format!("{:.2} L", v * 1e3);
    let mut rows = vec![
        ("gas volume when empty (p_min)", litre(acc.empty_volume_m3)),
        ("gas volume when full (p_max)", litre(acc.full_volume_m3)),
        (
            "usable oil volume",
            litre(acc.empty_volume_m3 - acc.full_volume_m3),
        ),
        (
            "energy capacity E(V_full)",
            format!("{:.1} kJ", acc.capacity_j / 1e3),
        ),
    ];
    for ratio in [params.ratio_low, params.ratio_high] {
        let top_speed_mps =
            params.rated_speed_rad_per_s / params.pump_speed_per_vehicle_speed(ratio);
        let gear = ratio * params.transmission_ratio * params.final_drive_ratio;
        let max_braking_nm = params.max_pressure_pa * params.max_displacement_m3_per_rev * gear
            / (std::f64::consts::TAU * params.pump_efficiency);
        rows.push((
            if ratio == params.ratio_low {
                "ratio low: highest engaging speed, most braking torque"
            } else {
                "ratio high: highest engaging speed, most braking torque"
            },
            format!(
                "i = {}: {:.1} km/h, {:.0} N.m at the wheels (p_max, q_max)",
                readable(ratio),
                top_speed_mps * 3.6,
                max_braking_nm
            ),
        ));
    }
    let mut html = String::from("<table>\n<tr><th>figure</th><th>value</th></tr>\n");
    for (label, value) in rows {
        let _ = writeln!(
            html,
            "<tr><td>{}</td><td>{}</td></tr>",
            escape(label),
            escape(&value)
        );
    }
    html.push_str("</table>\n");
    html
}

fn log_categories_html() -> String {
    let mut html = String::from("<table>\n<tr><th>category</th><th>what it reports</th></tr>\n");
    for (name, meaning) in LOG_CATEGORIES {
        let _ = writeln!(
            html,
            "<tr><td><code>{name}</code></td><td>{}</td></tr>",
            escape(meaning)
        );
    }
    html.push_str("</table>\n");
    html
}

fn dp_tables_note() -> String {
    match control::check_available(ControlMode::DpSchedule) {
        Ok(()) => "The DP tables for dpSchedule and dpPolicy are baked into this build; the GUID is a hash \
                   of the interface and of these tables."
            .to_string(),
        Err(message) => format!(
            "This build contains no DP tables: selecting dpSchedule or dpPolicy is refused with the \
             message \u{201c}{}\u{201d}.",
            escape(&names::tables_error(&message))
        ),
    }
}

/// The complete `documentation/index.html`.
pub fn index_html() -> String {
    let fills = [
        ("{{version}}", escape(env!("CARGO_PKG_VERSION"))),
        ("{{guid}}", escape(description::guid())),
        ("{{variable_count}}", VARIABLES.len().to_string()),
        ("{{variable_table}}", variable_table_html()),
        ("{{enumerations}}", enumerations_html()),
        ("{{derived_figures}}", derived_figures_html()),
        ("{{fmpy_example}}", escape(FMPY_EXAMPLE)),
        ("{{log_categories}}", log_categories_html()),
        ("{{dp_tables_note}}", dp_tables_note()),
    ];
    let mut html = TEMPLATE.to_string();
    for (placeholder, text) in fills {
        assert!(html.contains(placeholder), "template lacks {placeholder}");
        html = html.replace(placeholder, &text);
    }
    html
}

fn markdown_cell(text: &str) -> String {
    text.replace('|', "\\|")
}

/// The variable table in Markdown, as README.md carries it.
pub fn readme_table() -> String {
    let mut md = String::from(
        "| name | causality | type | unit | start | meaning |\n|---|---|---|---|---|---|\n",
    );
    for (causality, _) in GROUPS {
        for v in VARIABLES.iter().filter(|v| v.causality() == causality) {
            let _ = writeln!(
                md,
                "| `{}` | {} | {} | {} | {} | {} |",
                v.name,
                causality_name(v),
                markdown_cell(&type_name(v)),
                markdown_cell(&unit_text(v)),
                markdown_cell(&start_text(v).unwrap_or_default()),
                markdown_cell(v.description)
            );
        }
    }
    md
}

pub fn print_readme_table(args: &[String]) -> Result<(), String> {
    if let Some(arg) = args.first() {
        return Err(format!("readme-table: unknown option `{arg}`"));
    }
    print!("{}", readme_table());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_variable_is_documented_with_its_start_value() {
        let html = index_html();
        assert!(!html.contains("{{"), "unfilled placeholder");
        for v in VARIABLES {
            assert!(
                html.contains(&format!("<code>{}</code>", v.name)),
                "{}",
                v.name
            );
        }
        assert!(html.contains("5600000.0 Pa (5.6 MPa)"));
        assert!(html.contains("fixed (1)"));
        assert!(html.contains(description::guid()));
    }

    #[test]
    fn the_page_is_self_contained() {
        let html = index_html();
        for external in ["src=", "http://", "https://", "<link", "@import"] {
            assert!(!html.contains(external), "external reference `{external}`");
        }
        assert_eq!(html, index_html(), "generation is deterministic");
    }

    #[test]
    fn numbers_read_well() {
        assert_eq!(readable(4000.000000001), "4000");
        assert_eq!(readable(0.035), "0.035");
        assert_eq!(readable(0.0), "0");
        assert_eq!(readable(1.8), "1.8");
    }

    #[test]
    fn readme_carries_the_current_table_and_example() {
        let path = crate::workspace::root().join("README.md");
        let readme = std::fs::read_to_string(&path).unwrap();
        let table = readme
            .split_once("<!-- variable-table:start -->\n")
            .and_then(|(_, rest)| rest.split_once("<!-- variable-table:end -->"))
            .map(|(table, _)| table)
            .expect("README.md has the variable-table markers");
        assert!(
            table == readme_table(),
            "README.md's variable table is out of date: paste the output of `cargo xtask readme-table`"
        );
        assert!(
            readme.contains(FMPY_EXAMPLE),
            "README.md's fmpy example differs from fmu-build/templates/fmpy_example.py"
        );
    }

    #[test]
    fn readme_table_has_a_row_per_variable() {
        let table = readme_table();
        assert_eq!(table.lines().count(), VARIABLES.len() + 2);
        assert!(table.contains("| `accumulator.initialPressure` | parameter | Real | Pa [MPa] | 5600000.0 Pa (5.6 MPa) |"));
    }
}

//! The unit of each numeric scenario key (docs/scenarios.md), for axis titles of figures drawn
//! against a key (a study's grid axis). One table: a key's unit is written here once.
//!
//! Keys are dotted paths as in `--set` and study files; an array index (`controllers[0]`) is
//! matched by `[]`. Keys not listed (strings, matrices, tables) have no unit here.

/// What a key is measured in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KeyUnit {
    /// A physical unit, as written in axis titles (`m/s`, `kg m²`).
    Unit(&'static str),
    /// A pure number (a gain, a count, a direction's component).
    Dimensionless,
}

/// `(key, unit)`, with `[]` for any array index.
const KEY_UNITS: &[(&str, KeyUnit)] = {
    use KeyUnit::{Dimensionless as D, Unit as U};
    &[
        ("vehicle.mass", U("kg")),
        ("vehicle.ixx", U("kg m²")),
        ("vehicle.iyy", U("kg m²")),
        ("vehicle.izz", U("kg m²")),
        ("vehicle.g", U("m/s²")),
        ("vehicle.rotor_positions", U("m")),
        ("vehicle.k_thrust", U("N/(rad/s)²")),
        ("vehicle.k_torque", U("N m/(rad/s)²")),
        ("vehicle.motor_time_constant", U("s")),
        ("vehicle.rotor_speed_min", U("rad/s")),
        ("vehicle.rotor_speed_max", U("rad/s")),
        ("vehicle.drag_coefficients", U("N/(m/s)²")),
        ("vehicle.rotor_drag", U("N/((rad/s)(m/s))")),
        ("simulation.dt", U("s")),
        ("simulation.control_period", U("s")),
        ("simulation.duration", U("s")),
        ("simulation.log_stride", U("steps")),
        ("simulation.singularity_guard_deg", U("deg")),
        ("simulation.seed", D),
        ("envelope.max_tilt_deg", U("deg")),
        ("envelope.ground_z", U("m")),
        ("envelope.max_position_error", U("m")),
        ("initial.position", U("m")),
        ("initial.attitude", U("rad")),
        ("initial.velocity", U("m/s")),
        ("initial.euler_rates", U("rad/s")),
        ("initial.rotor_speeds", U("rad/s")),
        ("sensors.position_noise", U("m")),
        ("sensors.velocity_noise", U("m/s")),
        ("sensors.attitude_noise", U("rad")),
        ("sensors.rate_noise", U("rad/s")),
        ("sensors.position_bias", U("m")),
        ("sensors.velocity_bias", U("m/s")),
        ("sensors.attitude_bias", U("rad")),
        ("sensors.rate_bias", U("rad/s")),
        ("sensors.delay_periods", U("control periods")),
        ("reference.x.initial", U("m")),
        ("reference.y.initial", U("m")),
        ("reference.z.initial", U("m")),
        ("reference.psi.initial", U("rad")),
        ("reference.theta.initial", U("rad")),
        ("reference.phi.initial", U("rad")),
        ("reference.center", U("m")),
        ("reference.radius", U("m")),
        ("reference.period", U("s")),
        ("reference.phase", U("rad")),
        ("reference.altitude", U("m")),
        ("reference.ramp_time", U("s")),
        ("reference.position", U("m")),
        ("reference.yaw", U("rad")),
        ("wind.velocity", U("m/s")),
        ("wind.onset", U("s")),
        ("wind.rise_time", U("s")),
        ("wind.hold_time", U("s")),
        ("wind.fall_time", U("s")),
        ("wind.peak", U("m/s")),
        ("wind.direction", D),
        ("wind.mean", U("m/s")),
        ("wind.sigma", U("m/s")),
        ("wind.length_scale", U("m")),
        ("wind.airspeed", U("m/s")),
        ("wind.sample_time", U("s")),
        ("aero.rho", U("kg/m³")),
        ("aero.cd_a", U("m²")),
        ("aero.coefficient", U("N s/m")),
        ("controllers[].k_e", D),
    ]
};

/// The unit of a scenario key (`wind.peak`, `controllers[0].k_e`, `initial.position[2]`),
/// `None` when the key has none in the table.
pub fn key_unit(key: &str) -> Option<KeyUnit> {
    // `a[3].b[0]` → `a[].b[]`; a trailing index (one component of a vector key) is dropped.
    let mut norm = String::with_capacity(key.len());
    let mut in_index = false;
    for c in key.trim().chars() {
        match c {
            '[' => {
                in_index = true;
                norm.push('[');
            }
            ']' => {
                in_index = false;
                norm.push(']');
            }
            _ if in_index => {}
            _ => norm.push(c),
        }
    }
    let norm = norm.strip_suffix("[]").unwrap_or(&norm);
    KEY_UNITS
        .iter()
        .find(|(k, _)| *k == norm)
        .map(|&(_, unit)| unit)
}

/// An axis title for a key: `wind.peak (m/s)`, `controllers[0].k_e (dimensionless)`, the key
/// alone when its unit is unknown.
pub fn axis_title(key: &str) -> String {
    axis_title_noted(key, None)
}

/// [`axis_title`] with a note on the axis in the same parentheses (`wind.peak (m/s, log
/// scale)`).
pub fn axis_title_noted(key: &str, note: Option<&str>) -> String {
    let unit = match key_unit(key) {
        Some(KeyUnit::Unit(u)) => Some(u),
        Some(KeyUnit::Dimensionless) => Some("dimensionless"),
        None => None,
    };
    match (unit, note) {
        (Some(u), Some(n)) => format!("{key} ({u}, {n})"),
        (Some(u), None) => format!("{key} ({u})"),
        (None, Some(n)) => format!("{key} ({n})"),
        (None, None) => key.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_get_their_units() {
        assert_eq!(axis_title("wind.peak"), "wind.peak (m/s)");
        assert_eq!(axis_title("vehicle.mass"), "vehicle.mass (kg)");
        assert_eq!(
            axis_title("controllers[0].k_e"),
            "controllers[0].k_e (dimensionless)"
        );
        assert_eq!(
            axis_title("controllers[12].k_e"),
            "controllers[12].k_e (dimensionless)"
        );
        assert_eq!(axis_title("initial.position[2]"), "initial.position[2] (m)");
        assert_eq!(axis_title("vehicle.thrust_model"), "vehicle.thrust_model");
    }

    #[test]
    fn every_unit_named_in_the_table_is_in_the_scenario_docs() {
        // The table and docs/scenarios.md must agree on each key's unit (the docs list the
        // leaf key with its unit in the same table row or parenthesis).
        let docs = include_str!("../../docs/scenarios.md");
        for (key, unit) in KEY_UNITS {
            let leaf = key.rsplit('.').next().unwrap_or(key);
            assert!(
                docs.contains(&format!("`{leaf}`")) || docs.contains(&format!("`{leaf} = ")),
                "{key} is not in docs/scenarios.md"
            );
            if let KeyUnit::Unit(u) = unit {
                assert!(
                    docs.contains(u),
                    "{key}: unit {u} is not in docs/scenarios.md"
                );
            }
        }
    }
}

//! Input schedules for `gearbox_twin run --inputs FILE`: the input speed and load torque
//! targets an offline run applies, each after a given sample, exactly as the node applies the
//! targets it has received at the start of a chunk. A node's input history replayed this way
//! gives the node's samples (tests/interop/test_node_replay.py).
//!
//! The file is CSV with the header `after_sample,input_speed_rad_s,load_torque_n_m`: the new
//! targets take effect after sample `after_sample` (0 = from the start), in non-decreasing
//! order; the engine then slews to them at its configured limits.

use gearbox_twin_core::simulation::Inputs;

/// One change of the input targets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputChange {
    /// The targets take effect after this sample (its index, 0 = before the first).
    pub after_sample: u64,
    /// The new targets.
    pub inputs: Inputs,
}

/// The header a schedule file has.
pub const HEADER: [&str; 3] = ["after_sample", "input_speed_rad_s", "load_torque_n_m"];

/// Parses a schedule. Errors name the line and the rule: a wrong header, a field that is not a
/// number, a non-finite value, or a sample index that goes back.
pub fn parse_schedule(text: &str) -> Result<Vec<InputChange>, String> {
    let mut r = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let header = r.headers().map_err(|e| format!("header: {e}"))?;
    if header.iter().collect::<Vec<_>>() != HEADER {
        return Err(format!(
            "header must be `{}`, got `{}`",
            HEADER.join(","),
            header.iter().collect::<Vec<_>>().join(",")
        ));
    }
    let mut out: Vec<InputChange> = Vec::new();
    for (i, rec) in r.records().enumerate() {
        let line = i + 2;
        let rec = rec.map_err(|e| format!("line {line}: {e}"))?;
        let field = |k: usize| rec.get(k).unwrap_or("");
        let after_sample: u64 = field(0).parse().map_err(|_| {
            format!(
                "line {line}: after_sample `{}` is not a sample index (an integer >= 0)",
                field(0)
            )
        })?;
        let num = |k: usize| -> Result<f64, String> {
            let v: f64 = field(k).parse().map_err(|_| {
                format!("line {line}: {} `{}` is not a number", HEADER[k], field(k))
            })?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(format!("line {line}: {} = {v} must be finite", HEADER[k]))
            }
        };
        let inputs = Inputs {
            input_speed_rad_s: num(1)?,
            load_torque_n_m: num(2)?,
        };
        if let Some(prev) = out.last()
            && after_sample < prev.after_sample
        {
            return Err(format!(
                "line {line}: after_sample {after_sample} goes back (the previous row has {})",
                prev.after_sample
            ));
        }
        out.push(InputChange {
            after_sample,
            inputs,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedules_parse_in_order_and_bad_rows_are_named() {
        let s = parse_schedule(
            "after_sample,input_speed_rad_s,load_torque_n_m\n0, 900, 9840\n5120,800.5,6000\n",
        )
        .unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(s[1].after_sample, 5120);
        assert_eq!(s[1].inputs.input_speed_rad_s, 800.5);
        assert_eq!(s[1].inputs.load_torque_n_m, 6000.0);
        let e = parse_schedule("t,speed,torque\n").unwrap_err();
        assert!(e.contains("header must be"), "{e}");
        let e =
            parse_schedule("after_sample,input_speed_rad_s,load_torque_n_m\n-1,1,1\n").unwrap_err();
        assert!(e.contains("line 2") && e.contains("sample index"), "{e}");
        let e = parse_schedule("after_sample,input_speed_rad_s,load_torque_n_m\n5,NaN,1\n")
            .unwrap_err();
        assert!(e.contains("must be finite"), "{e}");
        let e = parse_schedule("after_sample,input_speed_rad_s,load_torque_n_m\n9,1,1\n3,1,1\n")
            .unwrap_err();
        assert!(e.contains("line 3") && e.contains("goes back"), "{e}");
    }
}

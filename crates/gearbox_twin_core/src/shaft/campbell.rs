//! Campbell diagram over a list of spin speeds and critical speeds where a mode branch
//! crosses an excitation order line `f = k Ω / 2π`.
//!
//! **Branches.** At each speed the modes of one `(kind, whirl)` family are ranked by
//! frequency; branch `b` of a family is its `b`-th lowest mode. This tracks modes correctly
//! unless two branches of the same family cross or veer between two listed speeds (refine
//! the speed list there). A crossing is found where `g(Ω) = f_b(Ω) − kΩ/2π` changes sign
//! between consecutive speeds and is located by linear interpolation of `g`.

use serde::Serialize;

use super::ShaftError;
use super::modal::{ModeKind, RotorModalModel, RotorMode, Whirl};

/// A critical speed: a mode branch meets the excitation line of `order`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CriticalSpeed {
    /// Excitation order `k` (1 = synchronous) [-].
    pub order: f64,
    /// Partition of the branch.
    pub kind: ModeKind,
    /// Whirl of the branch.
    pub whirl: Whirl,
    /// Rank of the branch within its `(kind, whirl)` family, 0 = lowest.
    pub branch: usize,
    /// Critical spin speed [rad/s].
    pub speed_rad_s: f64,
    /// Frequency at the crossing, `k Ω / 2π` [Hz].
    pub frequency_hz: f64,
}

/// Modes at each speed plus the critical speeds.
#[derive(Debug, Clone)]
pub struct CampbellDiagram {
    /// Spin speeds [rad/s], strictly increasing.
    pub speeds_rad_s: Vec<f64>,
    /// Modes at each speed, sorted by frequency.
    pub modes: Vec<Vec<RotorMode>>,
    /// Critical speeds, sorted by speed.
    pub critical_speeds: Vec<CriticalSpeed>,
}

/// Campbell diagram of `model` over strictly increasing `speeds_rad_s` [rad/s] with
/// critical speeds for each excitation order in `orders` (finite, > 0).
pub fn campbell(
    model: &RotorModalModel,
    speeds_rad_s: &[f64],
    orders: &[f64],
) -> Result<CampbellDiagram, ShaftError> {
    for (i, w) in speeds_rad_s.iter().enumerate() {
        let ok = w.is_finite() && (i == 0 || *w > speeds_rad_s[i - 1]);
        if !ok {
            return Err(ShaftError::InvalidField {
                field: format!("speeds_rad_s[{i}]"),
                value: w.to_string(),
                rule: "speeds must be finite and strictly increasing",
            });
        }
    }
    for (i, k) in orders.iter().enumerate() {
        if !(k.is_finite() && *k > 0.0) {
            return Err(ShaftError::InvalidField {
                field: format!("orders[{i}]"),
                value: k.to_string(),
                rule: "must be finite and > 0",
            });
        }
    }
    let modes = speeds_rad_s
        .iter()
        .map(|&w| model.modes_at(w))
        .collect::<Result<Vec<_>, _>>()?;
    let two_pi = 2.0 * std::f64::consts::PI;
    let families = [
        (ModeKind::Lateral, Whirl::Forward),
        (ModeKind::Lateral, Whirl::Backward),
        (ModeKind::Lateral, Whirl::None),
        (ModeKind::Axial, Whirl::None),
        (ModeKind::Torsional, Whirl::None),
    ];
    let branch_freq = |i: usize, kind: ModeKind, whirl: Whirl, b: usize| -> Option<f64> {
        modes[i]
            .iter()
            .filter(|m| m.kind == kind && m.whirl == whirl)
            .nth(b)
            .map(|m| m.frequency_hz)
    };
    let mut critical = Vec::new();
    for &k in orders {
        for &(kind, whirl) in &families {
            let n_branches = modes
                .iter()
                .map(|ms| {
                    ms.iter()
                        .filter(|m| m.kind == kind && m.whirl == whirl)
                        .count()
                })
                .max()
                .unwrap_or(0);
            for b in 0..n_branches {
                for i in 0..speeds_rad_s.len().saturating_sub(1) {
                    let (w0, w1) = (speeds_rad_s[i], speeds_rad_s[i + 1]);
                    let (Some(f0), Some(f1)) = (
                        branch_freq(i, kind, whirl, b),
                        branch_freq(i + 1, kind, whirl, b),
                    ) else {
                        continue;
                    };
                    let g0 = f0 - k * w0 / two_pi;
                    let g1 = f1 - k * w1 / two_pi;
                    if g0 == 0.0 || g0 * g1 < 0.0 {
                        let t = g0 / (g0 - g1);
                        let w = w0 + t * (w1 - w0);
                        critical.push(CriticalSpeed {
                            order: k,
                            kind,
                            whirl,
                            branch: b,
                            speed_rad_s: w,
                            frequency_hz: k * w / two_pi,
                        });
                    }
                }
            }
        }
    }
    critical.sort_by(|a, b| a.speed_rad_s.total_cmp(&b.speed_rad_s));
    Ok(CampbellDiagram {
        speeds_rad_s: speeds_rad_s.to_vec(),
        modes,
        critical_speeds: critical,
    })
}

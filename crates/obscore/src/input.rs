//! Inputs u(t) applied to every lane of a batch (DESIGN.md, "The system description").

use crate::error::{check_finite, Error, Result};

/// How a sampled signal is read between its samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Hold {
    /// Zero-order hold: u(t) = u_k on [t_k, t_{k+1}).
    Zero,
    /// Linear interpolation; constant beyond the ends.
    Linear,
}

impl Hold {
    /// The name of the hold, as the Python layer spells it (`obsrs.Signal(hold=...)`).
    pub fn name(self) -> &'static str {
        match self {
            Hold::Zero => "zoh",
            Hold::Linear => "linear",
        }
    }
}

/// The kinds of input, named once for the bindings (`obsrs._obscore.INPUT_KINDS`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputKind {
    /// [`Input::None`]
    None,
    /// [`Input::Constant`]
    Constant,
    /// [`Input::Sampled`] with the given hold
    Sampled(Hold),
    /// [`Input::Callback`]
    Callback,
}

impl InputKind {
    /// Every kind, in the order of [`InputKind::names`].
    pub const ALL: [InputKind; 5] = [
        InputKind::None,
        InputKind::Constant,
        InputKind::Sampled(Hold::Zero),
        InputKind::Sampled(Hold::Linear),
        InputKind::Callback,
    ];

    /// The name of the kind: "none", "constant", a hold name ("zoh", "linear") or "callback".
    pub fn name(self) -> &'static str {
        match self {
            InputKind::None => "none",
            InputKind::Constant => "constant",
            InputKind::Sampled(h) => h.name(),
            InputKind::Callback => "callback",
        }
    }

    /// The names of every kind.
    pub fn names() -> Vec<&'static str> {
        InputKind::ALL.iter().map(|k| k.name()).collect()
    }

    /// The kind called `name`.
    ///
    /// # Example
    /// ```
    /// use obscore::input::{Hold, InputKind};
    /// assert_eq!(InputKind::from_name("zoh").unwrap(), InputKind::Sampled(Hold::Zero));
    /// assert!(InputKind::from_name("spline").is_err());
    /// ```
    pub fn from_name(name: &str) -> Result<InputKind> {
        InputKind::ALL
            .iter()
            .copied()
            .find(|k| k.name() == name)
            .ok_or_else(|| {
                Error::value(
                    "u",
                    format!(
                        "unknown input kind {name:?}; choose one of {}",
                        InputKind::names().join(", ")
                    ),
                )
            })
    }
}

/// A state-dependent input evaluated for the whole batch at once: `(t, x, lanes, u)` with `x`
/// state-major `n × lanes` and `u` to be filled `m × lanes`. This is the slow path for Python
/// callables; laws known symbolically compile into the tape instead.
pub type Callback<'a> = Box<dyn FnMut(f64, &[f64], usize, &mut [f64]) -> Result<()> + Send + 'a>;

/// The input applied during a simulation.
pub enum Input<'a> {
    /// u = 0 (or no inputs).
    None,
    /// u(t) = c.
    Constant(Vec<f64>),
    /// Samples `values` (`times.len() × m`, row-major) at increasing `times`.
    Sampled {
        times: Vec<f64>,
        values: Vec<f64>,
        hold: Hold,
    },
    /// State-dependent feedback, called once per stage for the whole batch.
    Callback(Callback<'a>),
}

impl<'a> Input<'a> {
    /// A sampled input, validated: increasing finite times, finite values, `m` columns.
    pub fn sampled(times: Vec<f64>, values: Vec<f64>, m: usize, hold: Hold) -> Result<Input<'a>> {
        if times.is_empty() {
            return Err(Error::value(
                "u times",
                "a sampled input needs at least one sample",
            ));
        }
        if values.len() != times.len() * m {
            return Err(Error::shape(
                "u values",
                format!("({}, {m})", times.len()),
                format!("{} entries", values.len()),
            ));
        }
        check_finite("u times", &times)?;
        check_finite("u values", &values)?;
        if let Some(k) = times.windows(2).position(|w| w[1] <= w[0]) {
            return Err(Error::value(
                "u times",
                format!(
                    "times must increase strictly; t[{}] = {} follows t[{k}] = {}",
                    k + 1,
                    times[k + 1],
                    times[k]
                ),
            ));
        }
        Ok(Input::Sampled {
            times,
            values,
            hold,
        })
    }

    /// A copy of a lane-independent input (None, Constant, Sampled); `None` for a callback,
    /// which cannot be copied.
    pub fn try_clone<'b>(&self) -> Option<Input<'b>> {
        Some(match self {
            Input::None => Input::None,
            Input::Constant(c) => Input::Constant(c.clone()),
            Input::Sampled {
                times,
                values,
                hold,
            } => Input::Sampled {
                times: times.clone(),
                values: values.clone(),
                hold: *hold,
            },
            Input::Callback(_) => return None,
        })
    }

    /// The kind of this input.
    pub fn kind(&self) -> InputKind {
        match self {
            Input::None => InputKind::None,
            Input::Constant(_) => InputKind::Constant,
            Input::Sampled { hold, .. } => InputKind::Sampled(*hold),
            Input::Callback(_) => InputKind::Callback,
        }
    }

    /// True when u depends on the lane (feedback through a callback).
    pub fn is_state_dependent(&self) -> bool {
        matches!(self, Input::Callback(_))
    }

    /// Checks the input against the model's number of inputs.
    pub fn check(&self, m: usize) -> Result<()> {
        match self {
            Input::Constant(c) => {
                crate::error::check_len("u", c.len(), m)?;
                check_finite("u", c)
            }
            Input::Sampled { times, values, .. } => {
                if values.len() != times.len() * m {
                    return Err(Error::shape(
                        "u values",
                        format!("({}, {m})", times.len()),
                        format!("{} entries", values.len()),
                    ));
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }

    /// The times in (t0, t1) at which the input may jump or kink: the sample times of a
    /// sampled input (none for the other kinds). Dormand–Prince steps to them exactly.
    ///
    /// # Example
    /// ```
    /// use obscore::input::{Hold, Input};
    /// let u = Input::sampled(vec![0.0, 0.5, 1.0, 1.5], vec![0.0; 4], 1, Hold::Zero).unwrap();
    /// assert_eq!(u.breakpoints(0.0, 1.5), vec![0.5, 1.0]);
    /// ```
    pub fn breakpoints(&self, t0: f64, t1: f64) -> Vec<f64> {
        match self {
            Input::Sampled { times, .. } => times
                .iter()
                .copied()
                .filter(|&s| s > t0 && s < t1)
                .collect(),
            _ => Vec::new(),
        }
    }

    /// Writes the lane-independent u(t) into `out` (length m). With `left` the left limit is
    /// taken at a sample time, so that a zero-order hold is the value held over the interior of
    /// a step ending there.
    pub fn shared_at(&self, t: f64, left: bool, out: &mut [f64]) {
        let m = out.len();
        match self {
            Input::None | Input::Callback(_) => out.fill(0.0),
            Input::Constant(c) => out.copy_from_slice(c),
            Input::Sampled {
                times,
                values,
                hold,
            } => {
                // index of the last sample at or before t (strictly before with `left`)
                let k = if left {
                    times.partition_point(|&s| s < t)
                } else {
                    times.partition_point(|&s| s <= t)
                };
                if k == 0 {
                    out.copy_from_slice(&values[..m]);
                    return;
                }
                let k = k - 1;
                if *hold == Hold::Zero || k + 1 == times.len() {
                    out.copy_from_slice(&values[k * m..(k + 1) * m]);
                } else {
                    let w = (t - times[k]) / (times[k + 1] - times[k]);
                    for (j, o) in out.iter_mut().enumerate() {
                        *o = (1.0 - w) * values[k * m + j] + w * values[(k + 1) * m + j];
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_order_hold_and_linear() {
        let zoh = Input::sampled(vec![0.0, 1.0, 2.0], vec![1.0, 2.0, 4.0], 1, Hold::Zero).unwrap();
        let mut u = [0.0];
        zoh.shared_at(0.5, false, &mut u);
        assert_eq!(u[0], 1.0);
        zoh.shared_at(1.0, false, &mut u);
        assert_eq!(u[0], 2.0);
        zoh.shared_at(1.0, true, &mut u);
        assert_eq!(u[0], 1.0);
        zoh.shared_at(7.0, false, &mut u);
        assert_eq!(u[0], 4.0);
        let lin =
            Input::sampled(vec![0.0, 1.0, 2.0], vec![1.0, 2.0, 4.0], 1, Hold::Linear).unwrap();
        lin.shared_at(1.5, false, &mut u);
        assert_eq!(u[0], 3.0);
        lin.shared_at(-1.0, false, &mut u);
        assert_eq!(u[0], 1.0);
    }

    #[test]
    fn rejects_unsorted_times() {
        let err = Input::sampled(vec![0.0, 1.0, 1.0], vec![0.0; 3], 1, Hold::Zero)
            .err()
            .unwrap();
        assert!(err.to_string().contains("increase"));
    }
}
